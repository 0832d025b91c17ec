// For kernel tests that CMakeLists.txt builds more than once on x86 (plain,
// -mavx2, AVX-512 flags): each build names its suites by its ISA
// (-DI2X_ISA_NAME=Avx2, one ctest name each) and skips on a CPU without it.
#pragma once

#include <gtest/gtest.h>

// The build's ISA must be the CPU's, or the test skips.
#define I2X_SKIP_WITHOUT_BUILD_ISA()                                                \
  do {                                                                              \
    if (!i2x_cpu_has_build_isa()) GTEST_SKIP() << "this CPU lacks the build's ISA"; \
  } while (0)
#define I2X_CAT2(a, b) a##b
#define I2X_CAT(a, b) I2X_CAT2(a, b)
#ifdef I2X_ISA_NAME
#define I2X_SUITE(name) I2X_CAT(name, I2X_ISA_NAME)
#else
#define I2X_SUITE(name) name
#endif

inline bool i2x_cpu_has_build_isa() {
#if defined(__AVX512BW__)
  return __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
#elif defined(__AVX2__)
  return __builtin_cpu_supports("avx2");
#else
  return true;
#endif
}
