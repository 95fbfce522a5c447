coharvest_require_planning()

coharvest_add_library(planning
  LAYER planning
  SOURCES
    apple_graph.cpp
    apple_graph_io.cpp
    depth_image.cpp
    in_image_rrt_connect.cpp
    heuristic_positioning.cpp
    joint_space_planner.cpp
    occupancy_map.cpp
  PUBLIC_DEPS coharvest::core Eigen3::Eigen
  PRIVATE_DEPS coharvest_ompl fcl)
