# coharvest_launch: starts and supervises the simulator, both arms and the coordinator, and
# writes the run report. Plan, supervision and report are a library so tests reach them.
coharvest_add_library(launcher
  LAYER apps
  SOURCES launch_plan.cpp supervisor.cpp run_report.cpp
  PUBLIC_DEPS coharvest::transport coharvest::core nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(coharvest_launcher PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

coharvest_add_executable(coharvest_launch
  SOURCES main.cpp
  DEPS coharvest::launcher coharvest::sim_scene coharvest::core coharvest::transport CLI11::CLI11)
