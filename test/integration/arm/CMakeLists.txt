# coharvest_arm as a process (label: integration), inside run_isolated.sh (private network
# namespace and /dev/shm): its command line and config refusals, then the arm driving the
# simulator over real Fast DDS.
set(_isolated ${PROJECT_SOURCE_DIR}/test/integration/transport/run_isolated.sh)

add_test(NAME arm_cli
  COMMAND ${_isolated} ${CMAKE_CURRENT_SOURCE_DIR}/arm_cli_test.sh $<TARGET_FILE:coharvest_arm> ${PROJECT_SOURCE_DIR})
set_tests_properties(arm_cli PROPERTIES LABELS integration TIMEOUT 120)

add_executable(arm_sim_test arm_sim_test.cpp)
target_include_directories(arm_sim_test PRIVATE ${PROJECT_SOURCE_DIR}/test/integration/transport)
target_link_libraries(arm_sim_test PRIVATE coharvest::transport GTest::gtest_main)
target_compile_definitions(arm_sim_test PRIVATE
  COHARVEST_SIM_BINARY="$<TARGET_FILE:coharvest_sim>" COHARVEST_ARM_BINARY="$<TARGET_FILE:coharvest_arm>"
  COHARVEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(arm_sim_test coharvest_sim coharvest_arm)
coharvest_apply_warnings(arm_sim_test)
add_test(NAME arm_sim COMMAND ${_isolated} $<TARGET_FILE:arm_sim_test>)
set_tests_properties(arm_sim PROPERTIES
  LABELS integration
  TIMEOUT 2400
  ENVIRONMENT "COHARVEST_DDS_PROFILE=${PROJECT_SOURCE_DIR}/third_party_configs/fastdds/localhost.xml")
