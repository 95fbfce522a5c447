coharvest_require_reporting()  # OpenCV for reading and checking images
coharvest_require_apps()       # nlohmann_json
coharvest_add_test(apple_graph_test SOURCES apple_graph_test.cpp DEPS coharvest::planning)
coharvest_add_test(apple_graph_io_test SOURCES apple_graph_io_test.cpp DEPS coharvest::planning)
coharvest_add_test(planning_cli_test SOURCES planning_cli_test.cpp DEPS nlohmann_json::nlohmann_json opencv_imgcodecs)
target_compile_definitions(planning_cli_test PRIVATE COHARVEST_CLI="$<TARGET_FILE:coharvest>")
add_dependencies(planning_cli_test coharvest)
coharvest_add_test(in_image_rrt_connect_test SOURCES in_image_rrt_connect_test.cpp
  DEPS coharvest::planning coharvest::reporting nlohmann_json::nlohmann_json)
coharvest_add_test(joint_space_planner_test SOURCES joint_space_planner_test.cpp DEPS coharvest::planning yaml-cpp)
coharvest_add_test(heuristic_positioning_test SOURCES heuristic_positioning_test.cpp DEPS coharvest::planning)
coharvest_add_test(occupancy_map_test SOURCES occupancy_map_test.cpp DEPS coharvest::planning)
coharvest_add_test(plan_joints_cli_test SOURCES plan_joints_cli_test.cpp DEPS nlohmann_json::nlohmann_json)
target_compile_definitions(plan_joints_cli_test PRIVATE COHARVEST_CLI="$<TARGET_FILE:coharvest>")
add_dependencies(plan_joints_cli_test coharvest)
