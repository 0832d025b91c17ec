# Benchmarks (Google Benchmark). Performance is measured here, never asserted in tests.
if(NOT I2X_BUILD_BENCH)
  return()
endif()
find_package(benchmark REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
i2x_test_paths_library()

add_executable(matmul_ceiling_bench matmul_ceiling_bench.cc)
target_link_libraries(matmul_ceiling_bench PRIVATE benchmark::benchmark Eigen3::Eigen i2x_kernels)
i2x_warnings(matmul_ceiling_bench)
# The int8 GEMM ceiling (q_gemm_simd at the fixed-point model's shapes), issue 15.
add_executable(qgemm_ceiling_bench qgemm_ceiling_bench.cc)
target_link_libraries(qgemm_ceiling_bench PRIVATE benchmark::benchmark i2x_kernels)
# oneDNN's int8 matmul as a peer in the ceiling where it is installed (libdnnl-dev, host only).
# (Found by hand: Debian's dnnl-config.cmake also wants the OpenCL headers.)
find_library(I2X_DNNL_LIBRARY dnnl)
find_path(I2X_DNNL_INCLUDE dnnl.hpp)
if(I2X_DNNL_LIBRARY AND I2X_DNNL_INCLUDE AND NOT CMAKE_CROSSCOMPILING)
  target_include_directories(qgemm_ceiling_bench SYSTEM PRIVATE "${I2X_DNNL_INCLUDE}")
  target_link_libraries(qgemm_ceiling_bench PRIVATE "${I2X_DNNL_LIBRARY}")
  target_compile_definitions(qgemm_ceiling_bench PRIVATE I2X_BENCH_DNNL=1)
endif()
i2x_warnings(qgemm_ceiling_bench)

# The dense bench scenes (bench/dense_scene.py: a peak-demand SUMO window, as many agents as each
# size holds) in the build tree, where i2xtraj_scene.h looks. Not in ALL (SUMO + the model's
# Python preprocessing, ~15 s): `cmake --build --preset P --target bench_dense_scenes`; the
# benchmarks run the sparse golden scene only until it is made.
set(I2X_DENSE_SCENES_DIR "${CMAKE_BINARY_DIR}/bench/dense_scenes")
set(dense_outputs "")
foreach(n ${I2X_MODEL_SIZES})
  list(APPEND dense_outputs "${I2X_DENSE_SCENES_DIR}/dense_${n}/inputs.json")
endforeach()
add_custom_command(
  OUTPUT ${dense_outputs}
  COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/dense_scene.py" --out "${I2X_DENSE_SCENES_DIR}"
          --sizes ${I2X_MODEL_SIZES}
  DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/dense_scene.py" "${CMAKE_SOURCE_DIR}/models/i2xtraj-rt/i2xtraj_rt.pt"
  WORKING_DIRECTORY "${CMAKE_SOURCE_DIR}"
  COMMENT "bench/dense_scene.py: the dense bench scenes"
  VERBATIM)
add_custom_target(bench_dense_scenes DEPENDS ${dense_outputs})

# The committed model at every size the board profile builds (models/).
if(TARGET i2xtraj_rt_sizes)
  add_executable(i2xtraj_rt_bench i2xtraj_rt_bench.cc)
  target_link_libraries(i2xtraj_rt_bench PRIVATE benchmark::benchmark i2x_golden_tensors
                        i2xtraj_rt_sizes)
  target_link_libraries(i2xtraj_rt_bench PRIVATE i2x_test_paths)
  target_compile_definitions(i2xtraj_rt_bench PRIVATE I2X_DENSE_SCENES_DIR="${I2X_DENSE_SCENES_DIR}")
  i2x_warnings(i2xtraj_rt_bench)
  # The fixed-point model at the same sizes, beside the float one (issue 19).
  if(TARGET i2xtraj_rt_fixed_sizes)
    target_link_libraries(i2xtraj_rt_bench PRIVATE i2xtraj_rt_fixed_sizes)
    target_compile_definitions(i2xtraj_rt_bench PRIVATE I2X_BENCH_FIXED=1)
  endif()

  # The N = 256 source built once more, with the per-op timing hook.
  set(gen "${CMAKE_BINARY_DIR}/models/i2xtraj_rt_generated")
  add_executable(i2xtraj_rt_profile i2xtraj_rt_profile.cc "${gen}/i2xtraj_rt.cc")
  target_include_directories(i2xtraj_rt_profile PRIVATE "${gen}" "${CMAKE_CURRENT_SOURCE_DIR}")
  target_compile_options(i2xtraj_rt_profile PRIVATE
                         -include "${CMAKE_CURRENT_SOURCE_DIR}/op_profile.h")
  target_link_libraries(i2xtraj_rt_profile PRIVATE i2x_kernels i2x_golden_tensors)
  target_link_libraries(i2xtraj_rt_profile PRIVATE i2x_test_paths)
  target_compile_definitions(i2xtraj_rt_profile PRIVATE I2X_DENSE_SCENES_DIR="${I2X_DENSE_SCENES_DIR}")
  add_dependencies(i2xtraj_rt_profile i2xtraj_rt)
  i2x_warnings(i2xtraj_rt_profile)

  # The same for the fixed-point model at N = 256.
  if(TARGET i2xtraj_rt_fixed)
    set(fgen "${CMAKE_BINARY_DIR}/models/i2xtraj_rt_fixed_generated")
    add_executable(i2xtraj_rt_fixed_profile i2xtraj_rt_profile.cc "${fgen}/i2xtraj_rt_fixed.cc")
    target_include_directories(i2xtraj_rt_fixed_profile PRIVATE "${fgen}" "${gen}"
                               "${CMAKE_CURRENT_SOURCE_DIR}")
    target_compile_options(i2xtraj_rt_fixed_profile PRIVATE
                           -include "${CMAKE_CURRENT_SOURCE_DIR}/op_profile.h")
    target_link_libraries(i2xtraj_rt_fixed_profile PRIVATE i2x_kernels i2x_golden_tensors)
    target_compile_definitions(i2xtraj_rt_fixed_profile PRIVATE
                               I2X_SOURCE_DIR="${CMAKE_SOURCE_DIR}" I2X_PROFILE_FIXED=1
                               I2X_DENSE_SCENES_DIR="${I2X_DENSE_SCENES_DIR}")
    add_dependencies(i2xtraj_rt_fixed_profile i2xtraj_rt_fixed i2xtraj_rt)
    i2x_warnings(i2xtraj_rt_fixed_profile)
  endif()
endif()

# The runtime's cycle stage by stage (track ingest, scene build, model, encode).
if(TARGET i2xtraj_rt_sizes)
  add_executable(cycle_stages_bench cycle_stages_bench.cc)
  target_link_libraries(cycle_stages_bench PRIVATE benchmark::benchmark i2x_runtime i2xtraj_rt_sizes)
  target_link_libraries(cycle_stages_bench PRIVATE i2x_test_paths)
  i2x_warnings(cycle_stages_bench)
endif()

# run() of the foreign-export family (codegen/tests/foreign); bench/foreign_peers.py
# times it beside ONNX Runtime.
if(TARGET i2x_foreign_family)
  add_executable(foreign_family_bench foreign_family_bench.cc)
  target_link_libraries(foreign_family_bench PRIVATE benchmark::benchmark i2x_foreign_family)
  target_compile_definitions(foreign_family_bench PRIVATE
                             I2X_FOREIGN_FAMILY="${CMAKE_BINARY_DIR}/codegen/tests/foreign/family")
  i2x_warnings(foreign_family_bench)
endif()

# Payload encode + fragment of 256 agents (the golden model outputs tiled) per
# coding and budget, and one Curve agent stream per detail level.
find_package(nlohmann_json REQUIRED)
add_executable(payload_encode_bench payload_encode_bench.cc)
target_link_libraries(payload_encode_bench PRIVATE benchmark::benchmark i2x_payload_golden
                      i2x_test_paths)
i2x_warnings(payload_encode_bench)

# One /snapshot of i2x-rsu --http rendered at 16, 64 and 256 agents.
add_executable(http_snapshot_bench http_snapshot_bench.cc ${CMAKE_SOURCE_DIR}/runtime/app/http_view.cc
               ${CMAKE_SOURCE_DIR}/runtime/app/input_counts.cc
               ${CMAKE_SOURCE_DIR}/runtime/app/http_endpoint_none.cc)
target_include_directories(http_snapshot_bench PRIVATE ${CMAKE_SOURCE_DIR}/runtime/app)
target_link_libraries(http_snapshot_bench PRIVATE benchmark::benchmark i2x_runtime
                      nlohmann_json::nlohmann_json)
i2x_warnings(http_snapshot_bench)
