coharvest_add_test(sim_lighting_test SOURCES lighting_test.cpp DEPS coharvest::sim_scene)
coharvest_add_test(sim_scene_test SOURCES scene_test.cpp DEPS coharvest::sim_scene coharvest::core)
coharvest_add_test(sim_tree_generator_test SOURCES tree_generator_test.cpp DEPS coharvest::sim_scene coharvest::core)
coharvest_add_test(sim_wood_compliance_test SOURCES wood_compliance_test.cpp DEPS coharvest::sim_scene)
coharvest_add_test(sim_rgbd_renderer_test SOURCES rgbd_renderer_test.cpp DEPS coharvest::sim_render)
coharvest_add_test(sim_sim_world_test SOURCES sim_world_test.cpp DEPS coharvest::sim_world)
coharvest_add_test(sim_render_geometry_test SOURCES render_geometry_test.cpp DEPS coharvest::sim_render)
coharvest_add_test(sim_orchard_geometry_test SOURCES orchard_geometry_test.cpp DEPS coharvest::sim_dataset coharvest::sim_render)
coharvest_add_test(sim_dataset_test SOURCES dataset_test.cpp DEPS coharvest::sim_dataset nlohmann_json::nlohmann_json)
coharvest_add_test(sim_coharvest_sim_app_test SOURCES coharvest_sim_app_test.cpp)
target_compile_definitions(sim_coharvest_sim_app_test PRIVATE COHARVEST_SIM_BINARY="$<TARGET_FILE:coharvest_sim>")
add_dependencies(sim_coharvest_sim_app_test coharvest_sim)
coharvest_add_test(sim_random_test SOURCES random_test.cpp DEPS coharvest::sim_scene)
coharvest_add_test(sim_control_test SOURCES sim_control_test.cpp DEPS coharvest::sim_control coharvest::core)
coharvest_add_test(sim_bin_test SOURCES bin_test.cpp DEPS coharvest::sim_world coharvest::core)
# Camera faults (dropped frames, depth holes); the last test runs the perception localizer on a
# holed render to show the fault does what the scenarios need.
coharvest_add_test(sim_fault_injection_test SOURCES fault_injection_test.cpp
  DEPS coharvest::sim_control coharvest::sim_render coharvest::perception opencv_core)
