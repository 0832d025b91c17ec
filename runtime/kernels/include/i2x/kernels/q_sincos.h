// sin and cos by table for the light-time encoding, the scalar reference of
// the fixed-point path. The angle is a phase in Q0.16 turns (65536 = one
// turn, so it wraps by itself): q_phase maps an int8 / int16 / int32 input x
// of scale s (radians, times any constant the graph multiplies it by) to
// round_half_up(x * s * 65536 / (2 pi)) mod 2^16 by an int64 product; the
// sine of a phase is read from a 257-entry quarter-wave table with linear
// interpolation over the phase's low 6 bits. Output int16, scale 1 / 32767.
#pragma once

#include <cmath>
#include <cstdint>

#include "i2x/kernels/q_fixedpoint.h"

namespace i2x::kernels {

// kQSinQuarter[i] = round(32767 * sin(i * pi / 512)), i in [0, 256],
// correctly rounded (computed with 50 digits; the test checks each).
inline constexpr int16_t kQSinQuarter[257] = {
    0,     201,   402,   603,   804,   1005,  1206,  1407,  1608,  1809,  2009,  2210,  2410,
    2611,  2811,  3012,  3212,  3412,  3612,  3811,  4011,  4210,  4410,  4609,  4808,  5007,
    5205,  5404,  5602,  5800,  5998,  6195,  6393,  6590,  6786,  6983,  7179,  7375,  7571,
    7767,  7962,  8157,  8351,  8545,  8739,  8933,  9126,  9319,  9512,  9704,  9896,  10087,
    10278, 10469, 10659, 10849, 11039, 11228, 11417, 11605, 11793, 11980, 12167, 12353, 12539,
    12725, 12910, 13094, 13279, 13462, 13645, 13828, 14010, 14191, 14372, 14553, 14732, 14912,
    15090, 15269, 15446, 15623, 15800, 15976, 16151, 16325, 16499, 16673, 16846, 17018, 17189,
    17360, 17530, 17700, 17869, 18037, 18204, 18371, 18537, 18703, 18868, 19032, 19195, 19357,
    19519, 19680, 19841, 20000, 20159, 20317, 20475, 20631, 20787, 20942, 21096, 21250, 21403,
    21554, 21705, 21856, 22005, 22154, 22301, 22448, 22594, 22739, 22884, 23027, 23170, 23311,
    23452, 23592, 23731, 23870, 24007, 24143, 24279, 24413, 24547, 24680, 24811, 24942, 25072,
    25201, 25329, 25456, 25582, 25708, 25832, 25955, 26077, 26198, 26319, 26438, 26556, 26674,
    26790, 26905, 27019, 27133, 27245, 27356, 27466, 27575, 27683, 27790, 27896, 28001, 28105,
    28208, 28310, 28411, 28510, 28609, 28706, 28803, 28898, 28992, 29085, 29177, 29268, 29358,
    29447, 29534, 29621, 29706, 29791, 29874, 29956, 30037, 30117, 30195, 30273, 30349, 30424,
    30498, 30571, 30643, 30714, 30783, 30852, 30919, 30985, 31050, 31113, 31176, 31237, 31297,
    31356, 31414, 31470, 31526, 31580, 31633, 31685, 31736, 31785, 31833, 31880, 31926, 31971,
    32014, 32057, 32098, 32137, 32176, 32213, 32250, 32285, 32318, 32351, 32382, 32412, 32441,
    32469, 32495, 32521, 32545, 32567, 32589, 32609, 32628, 32646, 32663, 32678, 32692, 32705,
    32717, 32728, 32737, 32745, 32752, 32757, 32761, 32765, 32766, 32767,
};

// sin(2 pi p / 65536) * 32767 for a quarter phase p in [0, 16384]:
// T[i] + round_half_up((T[i + 1] - T[i]) * f / 64), i = p >> 6, f = p & 63
// (the table rises over the quarter, so the step is >= 0).
inline int32_t q_sin_quarter(int32_t p) {
  const int32_t i = p >> 6;
  const int32_t f = p & 63;
  if (f == 0) return kQSinQuarter[i];
  return kQSinQuarter[i] + (((kQSinQuarter[i + 1] - kQSinQuarter[i]) * f + 32) >> 6);
}

// 32767 * sin(2 pi phase / 65536) for the phase's low 16 bits, by the
// quarter-wave symmetries sin(pi - a) = sin(a), sin(-a) = -sin(a): within
// 1 unit of the correctly rounded value (tested over every phase).
inline int16_t q_sin_turns(uint32_t phase) {
  const int32_t quadrant = static_cast<int32_t>((phase >> 14) & 3);
  const int32_t p = static_cast<int32_t>(phase & 16383);
  const int32_t v = q_sin_quarter((quadrant & 1) != 0 ? 16384 - p : p);
  return static_cast<int16_t>(quadrant >= 2 ? -v : v);
}

// cos = sin a quarter turn later.
inline int16_t q_cos_turns(uint32_t phase) { return q_sin_turns(phase + 16384); }

// x to a Q0.16 phase: round_half_up(x * multiplier / 2^shift) mod 2^16, with
// multiplier * 2^-shift = s * 65536 / (2 pi), multiplier in [2^30, 2^31),
// shift in [1, 62]; |x * multiplier| < 2^62, so nothing overflows.
struct QPhase {
  int32_t multiplier = 0;
  int32_t shift = 1;
};

// GENERATION TIME ONLY: the phase map of an input of scale `scale_x` radians
// (times the graph's constant factor, folded into it). {0, 1} (every phase
// 0) for a scale that is 0, not finite, or beyond the representable range.
inline QPhase q_phase_params(double scale_x) {
  const double real = scale_x * 65536.0 / (2.0 * 3.14159265358979323846);
  if (!(real > 0.0) || !std::isfinite(real)) return {};
  int e = 0;
  const double q = std::frexp(real, &e);
  int64_t m = std::llround(q * 2147483648.0);
  if (m == (int64_t{1} << 31)) {
    m /= 2;
    ++e;
  }
  const int shift = 31 - e;
  if (shift < 1 || shift > 62) return {};
  return {static_cast<int32_t>(m), shift};
}

inline uint32_t q_phase(int32_t x, const QPhase& p) {
  const int64_t product = int64_t{x} * p.multiplier;  // |.| < 2^62
  const int32_t s = p.shift < 1 ? 1 : (p.shift > 62 ? 62 : p.shift);
  const int64_t rounded = (product >> s) + ((product >> (s - 1)) & 1);
  return static_cast<uint32_t>(static_cast<uint64_t>(rounded) & 0xFFFFu);
}

// y[o, c] = sin (or cos) of x[o, c] through phase[c * phase_stride], x and
// y viewed as [outer, channels]: phase_stride 1 for one constant per channel
// (the encoding's per-colour periods), 0 for one per tensor.
template <class T>
void q_sincos(int64_t outer, int64_t channels, const T* x, const QPhase* phase,
              int64_t phase_stride, bool cosine, int16_t* y) {
  for (int64_t o = 0; o < outer; ++o) {
    for (int64_t c = 0; c < channels; ++c) {
      const int64_t i = o * channels + c;
      const uint32_t ph = q_phase(int32_t{x[i]}, phase[c * phase_stride]);
      y[i] = cosine ? q_cos_turns(ph) : q_sin_turns(ph);
    }
  }
}

}  // namespace i2x::kernels
