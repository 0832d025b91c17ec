# Benchmarks (Google Benchmark). Performance is measured here, never asserted in tests.
if(NOT I2X_BUILD_BENCH)
  return()
endif()
find_package(benchmark REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)

add_executable(matmul_ceiling_bench matmul_ceiling_bench.cc)
target_link_libraries(matmul_ceiling_bench PRIVATE benchmark::benchmark Eigen3::Eigen)
i2x_warnings(matmul_ceiling_bench)
