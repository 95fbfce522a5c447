# coharvest_coordinator against fake arm peers over real Fast DDS (label: integration), inside
# run_isolated.sh: the seed paper's two-apple case, and a SIGKILL + restart on the journal.
add_executable(fake_arms fake_arms.cpp)
target_link_libraries(fake_arms PRIVATE coharvest::transport Eigen3::Eigen)
coharvest_apply_warnings(fake_arms)

add_executable(coordinator_fake_arms_test coordinator_fake_arms_test.cpp)
target_link_libraries(coordinator_fake_arms_test PRIVATE GTest::gtest_main)
target_compile_definitions(coordinator_fake_arms_test PRIVATE
  COHARVEST_FAKE_ARMS="$<TARGET_FILE:fake_arms>" COHARVEST_COORDINATOR="$<TARGET_FILE:coharvest_coordinator>")
add_dependencies(coordinator_fake_arms_test fake_arms coharvest_coordinator)
coharvest_apply_warnings(coordinator_fake_arms_test)
add_test(NAME coordinator_fake_arms
  COMMAND ${PROJECT_SOURCE_DIR}/test/integration/transport/run_isolated.sh $<TARGET_FILE:coordinator_fake_arms_test>
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(coordinator_fake_arms PROPERTIES LABELS integration TIMEOUT 600)
