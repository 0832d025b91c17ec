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

// scale_round(num, den, resolution_mm) in doubles, for integer-valued num,
// den and resolution_mm with |num| < 2^50, 0 < den < 2^19 and resolution_mm
// < 2^16 (every control point and weight of the Curve coding): every step
// stays an integer below 2^53, so it is exact on any FPU, fused or not; the
// quotients come from inv_den = 1.0 / den and are corrected by one step.
double scale_round_exact(double num, double den, double inv_den, double resolution_mm);

}  // namespace i2x::payload::curve
