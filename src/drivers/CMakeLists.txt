coharvest_require_transport()

# Arm drivers behind control::ArmDriver that talk to something outside the process: `sim` (the
# simulator over Fast DDS) now; a UR5 RTDE + RealSense driver later.
coharvest_add_library(drivers
  LAYER drivers
  SOURCES sim_arm_driver.cpp
  PUBLIC_DEPS coharvest::control coharvest::transport
  PRIVATE_DEPS Threads::Threads)
