// The Curve encoder's per-mode fit (curve_coding.h): for one mode, every
// degree's least-squares control points from the basis' pseudo-inverse, the
// degree with the fewest estimated bits, and the exact residuals the receiver
// adds to the integer curve. Its own translation unit, built with
// -ffp-contract=off: every rounding step is written out (a fused multiply-add
// only where std::fma says so), so the compiler cannot fuse or split any and
// the chosen degrees, controls and residuals are the same bits on every build
// with hardware FMA, and those of the encoder before this file existed on
// x86-64-v3 (GCC 12: see curve_fit.cc).
#pragma once

#include <array>
#include <cstdint>

#include "curve_coding.h"

namespace i2x::payload::curve {

// One mode as coded: degree, control points c1..cd per axis (c0 = 0), and
// each point's residual from the integer curve, in units.
struct ModeCode {
  int degree = -1;
  std::array<std::array<int64_t, kMaxDegree + 1>, 2> control{};
  std::array<std::array<int64_t, kMaxFutureSteps>, 2> residual{};
};

// Fits `mode` of `in` (basis.n points); false when no degree can code it (a
// value beyond kMaxControl / kMaxResidual, or not finite).
bool fit_mode(const AgentInput& in, const ModeInput& mode, const Basis& basis, ModeCode* out);

// scale_round(num, den, resolution_mm) without an integer division: the
// quotients from doubles (inv_den = 1.0 / den), each corrected by one step,
// which is exact while |num / den| < 2^46 and den < 2^21 (scale_round's domain).
int64_t scale_round_fast(int64_t num, int64_t den, double inv_den, int64_t resolution_mm);

}  // namespace i2x::payload::curve
