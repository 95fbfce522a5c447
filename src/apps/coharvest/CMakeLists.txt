coharvest_add_executable(coharvest
  SOURCES
    main.cpp
    cli_values.cpp
    kinematics_commands.cpp
    perception_commands.cpp
    planning_commands.cpp
    topic_commands.cpp
  DEPS coharvest::core coharvest::transport coharvest::planning coharvest::reporting CLI11::CLI11 nlohmann_json::nlohmann_json
    coharvest::perception coharvest::control opencv_imgcodecs opencv_imgproc yaml-cpp)
