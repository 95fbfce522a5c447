# coharvest_arm: one process per arm (Grasp or Search) over an ArmDriver (sim: coharvest_sim over DDS).
coharvest_add_executable(coharvest_arm
  SOURCES main.cpp arm_node.cpp
  DEPS coharvest::control coharvest::drivers coharvest::transport coharvest::perception coharvest::core
    CLI11::CLI11 Threads::Threads opencv_imgcodecs)
