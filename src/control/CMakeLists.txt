coharvest_require_control()

# The arm process's testable core: the ArmDriver interface, the arm config, perception on
# frames and the command executors (skills). Pure: plain values in and out, no middleware.
coharvest_add_library(control
  LAYER control
  SOURCES
    arm_config.cpp
    arm_skills.cpp
    frame_perception.cpp
    in_image_picture.cpp
    wood_map.cpp
  PUBLIC_DEPS coharvest::core coharvest::perception coharvest::planning Eigen3::Eigen opencv_core
  PRIVATE_DEPS yaml-cpp opencv_imgproc Threads::Threads)
