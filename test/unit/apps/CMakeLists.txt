coharvest_add_test(apps_coharvest_cli_test
  SOURCES coharvest_cli_test.cpp
  DEPS coharvest::core nlohmann_json::nlohmann_json)
target_compile_definitions(apps_coharvest_cli_test PRIVATE COHARVEST_CLI="$<TARGET_FILE:coharvest>")
add_dependencies(apps_coharvest_cli_test coharvest)

# The coordinator process's message translation and wrapper logic, without DDS.
coharvest_add_test(apps_coordinator_node_test
  SOURCES coordinator_node_test.cpp
  DEPS coharvest::coordinator_node coharvest::transport)

# coharvest_launch's plan of children and run report, without processes or DDS.
coharvest_add_test(apps_launch_test
  SOURCES launch_test.cpp
  DEPS coharvest::launcher coharvest::core opencv_core opencv_imgcodecs)
