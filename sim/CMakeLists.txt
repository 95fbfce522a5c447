# The simulator (issue 4): scenes and a seeded tree generator, a CPU RGB-D renderer that sees as
# a D435 does, the ODE world with two UR5 arms, and the coharvest_sim app. Not a core layer: it
# may use ODE, OpenCV and (in its streaming node only) the transport layer.
coharvest_require_sim()

# Scenes, lighting presets and the seeded tree generator.
coharvest_add_library(sim_scene
  LAYER sim
  SOURCES
    src/lighting.cpp
    src/scene.cpp
    src/tree_generator.cpp
    src/wood_compliance.cpp
  PUBLIC_DEPS coharvest::core Eigen3::Eigen
  PRIVATE_DEPS yaml-cpp)
target_include_directories(coharvest_sim_scene PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# The RGB-D renderer and the conversion of a scene into its shapes.
coharvest_add_library(sim_render
  LAYER sim
  SOURCES
    src/render_geometry.cpp
    src/rgbd_renderer.cpp
    src/orchard_geometry.cpp
  PUBLIC_DEPS coharvest::sim_scene coharvest::core)
target_include_directories(coharvest_sim_render PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# Training-set writer for the detector (PNG via OpenCV, cameras.json via nlohmann-json).
coharvest_add_library(sim_dataset
  LAYER sim
  SOURCES src/dataset.cpp
  PUBLIC_DEPS coharvest::sim_render coharvest::core
  PRIVATE_DEPS opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
target_include_directories(coharvest_sim_dataset PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# The renderer's inner loops run per pixel; unoptimised they are ~50x slower, which would make
# the rendering tests of a Debug build crawl. Keep them optimised in every configuration.
target_compile_options(coharvest_sim_render PRIVATE $<$<CONFIG:Debug>:-O2>)

# The ODE world: two UR5 arms, apples on breakable stems, vacuum cups, rendering on demand.
coharvest_add_library(sim_world
  LAYER sim
  SOURCES src/sim_world.cpp
  PUBLIC_DEPS coharvest::sim_render coharvest::sim_scene coharvest::core
  PRIVATE_DEPS PkgConfig::ODE)
target_include_directories(coharvest_sim_world PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
# Same for the per-step code of the world: the 60 s hanging test runs 60 000 steps.
target_compile_options(coharvest_sim_world PRIVATE $<$<CONFIG:Debug>:-O2>)

# The pure parts of the streaming loop: trajectory following, publication schedules, pacing,
# camera fault injection (dropped frames, depth holes).
coharvest_add_library(sim_control
  LAYER sim
  SOURCES src/sim_control.cpp src/fault_injection.cpp
  PUBLIC_DEPS coharvest::core Eigen3::Eigen)
target_include_directories(coharvest_sim_control PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# Streaming mode: the world over Fast DDS. The only sim library that links middleware.
coharvest_require_transport()
coharvest_add_library(sim_node
  LAYER sim
  SOURCES src/sim_node.cpp
  PUBLIC_DEPS coharvest::sim_world coharvest::sim_scene coharvest::core
  PRIVATE_DEPS coharvest::sim_control coharvest::transport Threads::Threads)
target_include_directories(coharvest_sim_node PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

coharvest_require_apps()
coharvest_add_executable(coharvest_sim
  SOURCES apps/coharvest_sim/main.cpp
  DEPS coharvest::sim_node coharvest::sim_dataset coharvest::sim_render coharvest::core coharvest::transport
       opencv_core opencv_imgcodecs CLI11::CLI11)
