# Float kernels the generated models call. Reference math is header-only
# (include/i2x/kernels/*.h); only the Eigen GEMM is compiled here.
find_package(Eigen3 REQUIRED NO_MODULE)

i2x_library(i2x_kernels SOURCES src/matmul.cc PUBLIC_DEPS Eigen3::Eigen)
# The kernels are templates compiled into whoever calls them (the generated
# models, the generator's constant folding, the kernel tests), all of which
# get -fno-trapping-math: GCC may then if-convert and vectorise a select one
# side of which is a multiply (LeakyReLU's unary(): 5.5 -> 0.09 ms per 1M
# floats on this host, bit-identical); it changes no value, only whether
# floating-point exception flags may be raised speculatively, and nothing in
# the project reads them. -fno-math-errno likewise: std::sqrt then compiles
# to the (correctly rounded) vector square root instead of a call that may set
# errno, which nothing reads (Sqrt's unary() vectorises; same bits).
target_compile_options(i2x_kernels PUBLIC -fno-trapping-math -fno-math-errno)

foreach(kernel binary copy elementwise f32_gemm gather gatv2 layer_norm reduce simd softmax topk)
  i2x_test(kernel_${kernel}_test SOURCES src/${kernel}_test.cc DEPS i2x_kernels LABELS unit)
endforeach()
i2x_test(kernel_sdpa_test SOURCES src/sdpa_test.cc DEPS i2x_kernels LABELS unit)
i2x_test(kernel_matmul_test SOURCES src/matmul_test.cc DEPS i2x_kernels i2x_allocation_counter
         LABELS unit)

# The integer kernels of the fixed-point path (README.md): header-only scalar
# references, each tested bit for bit against an independent reference.
foreach(kernel q_fixedpoint q_requantize q_leaky_relu q_gemm q_softmax q_layer_norm q_sincos
               q_elementwise q_gatv2 q_fixedpoint_lanes q_gatv2_attention_vec q_elementwise_vec
               q_layer_norm_vec q_softmax_vec)
  i2x_test(kernel_${kernel}_test SOURCES src/${kernel}_test.cc DEPS i2x_kernels LABELS unit)
endforeach()
# The SIMD integer GEMMs on the packed layout (q_gemm_packed.h): the scalar one
# and q_gemm_simd (this build's variant) everywhere; each x86 variant in a test
# compiled with its ISA flags that skips where the CPU lacks them (this host
# has both), the NEON ones on aarch64 (the dot product under qemu -cpu max).
i2x_test(kernel_q_gemm_packed_test SOURCES src/q_gemm_packed_test.cc DEPS i2x_kernels LABELS unit)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  i2x_test(kernel_qs8_qc8w_gemm_2x16c4_avx2_test SOURCES src/qs8_qc8w_gemm_2x16c4_avx2_test.cc
           DEPS i2x_kernels LABELS unit COMPILE_OPTIONS -mavx2 -DI2X_ISA_NAME=Avx2)
  i2x_test(kernel_qs8_qc8w_gemm_4x64c4_avx512vnni_test
           SOURCES src/qs8_qc8w_gemm_4x64c4_avx512vnni_test.cc DEPS i2x_kernels LABELS unit
           COMPILE_OPTIONS -mavx2 -mavx512f -mavx512bw -mavx512vnni)
endif()
# The lane helpers (q_vec_load's VPMOVSX / VPMOVZX), the GATv2 attention and its softmax
# on each x86 ISA's path (VPGATHERDD, VPMADDWD), whatever this build's flags; skipped on
# CPUs without it.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  foreach(kernel q_fixedpoint_lanes q_gatv2_attention_vec q_softmax_vec)
    i2x_test(kernel_${kernel}_avx2_test SOURCES src/${kernel}_test.cc DEPS i2x_kernels
             LABELS unit COMPILE_OPTIONS -mavx2 -DI2X_ISA_NAME=Avx2)
    i2x_test(kernel_${kernel}_avx512_test SOURCES src/${kernel}_test.cc DEPS i2x_kernels
             LABELS unit
             COMPILE_OPTIONS -mavx2 -mavx512f -mavx512bw -mavx512vl -DI2X_ISA_NAME=Avx512)
  endforeach()
endif()
if(CMAKE_SYSTEM_PROCESSOR MATCHES "aarch64")
  i2x_test(kernel_qs8_qc8w_gemm_2x16c4_neon_test SOURCES src/qs8_qc8w_gemm_2x16c4_neon_test.cc
           DEPS i2x_kernels LABELS unit)
  # Run on qemu's -cpu max (SDOT); the target takes its emulator from this
  # variable when it is made, and gtest discovery reads it from the target then.
  set(i2x_saved_emulator "${CMAKE_CROSSCOMPILING_EMULATOR}")
  if(CMAKE_CROSSCOMPILING_EMULATOR)
    list(APPEND CMAKE_CROSSCOMPILING_EMULATOR -cpu max)
  endif()
  i2x_test(kernel_qs8_qc8w_gemm_4x16c4_neondot_test
           SOURCES src/qs8_qc8w_gemm_4x16c4_neondot_test.cc DEPS i2x_kernels LABELS unit
           COMPILE_OPTIONS -march=armv8.2-a+dotprod)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${i2x_saved_emulator}")
endif()
# Every test of this folder is also labelled by the component: ctest -L kernels.
set_property(DIRECTORY APPEND PROPERTY LABELS kernels)
# The kernels' golden bits, the same on the host and under qemu-aarch64 / qemu-arm.
i2x_test(kernel_q_golden_test SOURCES src/q_golden_test.cc DEPS i2x_kernels LABELS golden)
