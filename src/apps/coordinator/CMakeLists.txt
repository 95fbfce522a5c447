# coharvest_coordinator: the HarvestCoordinator over DDS. The message <-> pure-layer translation
# is a library of its own so that unit tests drive it with plain messages.
coharvest_add_library(coordinator_node
  LAYER apps
  SOURCES coordinator_node.cpp
  PUBLIC_DEPS coharvest::coordination coharvest::planning coharvest::transport)
target_include_directories(coharvest_coordinator_node PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

coharvest_add_executable(coharvest_coordinator
  SOURCES main.cpp
  DEPS coharvest::coordinator_node coharvest::reporting coharvest::sim_scene coharvest::core CLI11::CLI11
    nlohmann_json::nlohmann_json)
