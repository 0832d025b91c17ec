# Benchmarks (Google Benchmark). Performance is measured here, never asserted in tests.
if(NOT I2X_BUILD_BENCH)
  return()
endif()
find_package(benchmark REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)

add_executable(matmul_ceiling_bench matmul_ceiling_bench.cc)
target_link_libraries(matmul_ceiling_bench PRIVATE benchmark::benchmark Eigen3::Eigen)
i2x_warnings(matmul_ceiling_bench)

# The committed model's generated float code, one cycle at N_max.
if(TARGET i2xtraj_rt)
  add_executable(i2xtraj_rt_bench i2xtraj_rt_bench.cc)
  target_link_libraries(i2xtraj_rt_bench PRIVATE benchmark::benchmark i2xtraj_rt i2x_golden_tensors)
  target_compile_definitions(i2xtraj_rt_bench PRIVATE I2X_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  i2x_warnings(i2xtraj_rt_bench)
endif()

# The runtime's cycle stage by stage (track ingest, scene build, model, encode).
if(TARGET i2xtraj_rt)
  add_executable(cycle_stages_bench cycle_stages_bench.cc)
  target_link_libraries(cycle_stages_bench PRIVATE benchmark::benchmark i2x_runtime i2xtraj_rt)
  target_compile_definitions(cycle_stages_bench PRIVATE I2X_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  i2x_warnings(cycle_stages_bench)
endif()
