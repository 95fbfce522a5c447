# Google Benchmark programs: they print figures, they are not tests (run them by hand, see README).
coharvest_add_benchmark(bench_kinematics SOURCES bench_kinematics.cpp DEPS coharvest::core)
target_compile_definitions(bench_kinematics PRIVATE COHARVEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
coharvest_add_benchmark(bench_planning SOURCES bench_planning.cpp DEPS coharvest::planning coharvest::reporting)
target_compile_definitions(bench_planning PRIVATE COHARVEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
coharvest_add_benchmark(bench_transport SOURCES bench_transport.cpp DEPS coharvest::transport coharvest::core)
coharvest_add_benchmark(bench_perception SOURCES bench_perception.cpp DEPS coharvest::perception opencv_imgcodecs opencv_imgproc)
coharvest_add_benchmark(bench_render SOURCES bench_render.cpp DEPS coharvest::sim_world coharvest::sim_render coharvest::core)
target_compile_definitions(bench_render PRIVATE COHARVEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
