// The integer softmax written out from q_softmax.h's definition with the
// int64 floor-division reference (shared by the softmax and GATv2 tests).
#pragma once

#include <cstdint>
#include <vector>

#include "i2x/kernels/q_softmax.h"
#include "q_reference_for_test.h"

namespace i2x::kernels::qref {

inline int32_t reference_exp(int64_t t) {
  if (t >= 65536) return 0;
  if (t < 0) t = 0;
  const int64_t product = int64_t{kQExpHigh[t / 256]} * kQExpLow[t % 256];
  return static_cast<int32_t>(floor_div(product + pow2(30), pow2(31)));
}

// The softmax of one row written out from the header's definition.
template <class T>
std::vector<int16_t> reference_row(const std::vector<T>& x, const std::vector<uint8_t>& keep,
                                   const QSoftmax& p) {
  const size_t n = x.size();
  if (n == 0) return {};
  bool any = false;
  int64_t max = -pow2(40);
  for (size_t i = 0; i < n; ++i) {
    if (keep.empty() || keep[i] != 0) {
      any = true;
      max = std::max<int64_t>(max, x[i]);
    }
  }
  std::vector<int64_t> e(n);
  int64_t sum = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!any) {
      e[i] = reference_exp(0);
    } else if (!keep.empty() && keep[i] == 0) {
      e[i] = 0;
    } else {
      e[i] = reference_exp(
          mbqm(static_cast<int32_t>(max - x[i]), p.to_arg.multiplier, p.to_arg.shift));
    }
    sum += e[i];
  }
  int bits = 0;
  while (pow2(bits) <= sum) ++bits;
  const int k = bits > 31 ? bits - 31 : 0;
  const int64_t s32 = floor_div(sum, pow2(k));
  const int64_t r = floor_div(32767 * pow2(46), s32);
  std::vector<int16_t> y(n);
  for (size_t i = 0; i < n; ++i) {
    const int32_t high = srdhm(static_cast<int32_t>(e[i]), static_cast<int32_t>(r));
    y[i] = static_cast<int16_t>(sat(rdbpot(high, 15 + k), 32767));
  }
  return y;
}

}  // namespace i2x::kernels::qref
