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
# Every test of this folder is also labelled by the component: ctest -L kernels.
set_property(DIRECTORY APPEND PROPERTY LABELS kernels)
# The kernels' golden bits, the same on the host and under qemu-aarch64 / qemu-arm.
i2x_test(kernel_q_golden_test SOURCES src/q_golden_test.cc DEPS i2x_kernels LABELS golden)
