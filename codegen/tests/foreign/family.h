// The foreign-export test family (export_family.py), generated at build time:
// each member by name, run as an integrator runs it (init() once, then run()
// on a caller-owned workspace). Every member takes x, optionally a mask, and
// writes y.
#pragma once

#include <cstddef>
#include <vector>

namespace i2x::foreign {

struct Member {
  const char* name;
  std::size_t x_elements;
  std::size_t mask_elements;  // 0: the member takes no mask
  std::size_t y_elements;
  // One cycle: run() of the generated model (its init() ran at first use).
  void (*run)(const float* x, const float* mask, float* y);
};

const std::vector<Member>& family();

}  // namespace i2x::foreign
