# coharvest_launch as a process with stand-in children (label: integration): bad input, a
# refused configuration, Ctrl-C and crashes end with no child left. Inside run_isolated.sh
# because the launcher opens a DDS participant.
add_executable(launch_supervision_test launch_supervision_test.cpp)
target_link_libraries(launch_supervision_test PRIVATE GTest::gtest_main)
target_compile_definitions(launch_supervision_test PRIVATE
  COHARVEST_LAUNCH="$<TARGET_FILE:coharvest_launch>" COHARVEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(launch_supervision_test coharvest_launch)
coharvest_apply_warnings(launch_supervision_test)
add_test(NAME launch_supervision
  COMMAND ${PROJECT_SOURCE_DIR}/test/integration/transport/run_isolated.sh $<TARGET_FILE:launch_supervision_test>
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(launch_supervision PROPERTIES LABELS integration TIMEOUT 600)
