# coharvest_sim's streaming mode over real Fast DDS (label: integration): a gtest program acts
# as the arm processes' peer, inside run_isolated.sh (private network namespace and /dev/shm).
set(_isolated ${PROJECT_SOURCE_DIR}/test/integration/transport/run_isolated.sh)

add_executable(sim_stream_test sim_stream_test.cpp)
target_include_directories(sim_stream_test PRIVATE
  ${PROJECT_SOURCE_DIR}/test/integration/transport ${PROJECT_SOURCE_DIR}/test/support)
target_link_libraries(sim_stream_test PRIVATE coharvest::transport coharvest::core coharvest::sim_control
  GTest::gtest_main GTest::gmock)
target_compile_definitions(sim_stream_test PRIVATE
  COHARVEST_SIM_BINARY="$<TARGET_FILE:coharvest_sim>" COHARVEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(sim_stream_test coharvest_sim)
coharvest_apply_warnings(sim_stream_test)
add_test(NAME sim_stream COMMAND ${_isolated} $<TARGET_FILE:sim_stream_test>)
set_tests_properties(sim_stream PROPERTIES
  LABELS integration
  TIMEOUT 300
  ENVIRONMENT "COHARVEST_DDS_PROFILE=${PROJECT_SOURCE_DIR}/third_party_configs/fastdds/localhost.xml")
