// Built with -ffp-contract=off (CMakeLists.txt). The operations are those the
// encoder before this file compiled to on x86-64-v3 (GCC 12, -O3, its default
// contraction), step by step:
// - target: p * 1000 - origin in one fused step, then / resolution_mm;
// - fit: c = sum over j of pinv[j] * target[j] from 0.0, in j order, each
//   product rounded before the add, except the last product of an odd n,
//   which is fused (GCC vectorised the products and kept the adds in order;
//   its scalar tail fused);
// - estimated residual: curve = fma(c1, w1, 0.0), then fma(ci, wi, curve),
//   residual = floor(fma(-1/den, curve, target) + 0.5);
// - exact residual: floor(target - curve_mm / resolution_mm + 0.5).
// The work is reordered only where that cannot change a bit: all six
// (degree, control point) fits of both axes in one pass over the points (each
// sum still in j order), and the estimated residuals only summed (the exact
// ones replace them for the chosen degree).
#include "curve_fit.h"

#include <algorithm>
#include <cmath>

namespace i2x::payload::curve {
namespace {

// a * b + c in one rounding where the target has FMA (as GCC's default
// contraction fused it), else in two (no FMA: the compiler could not fuse).
inline double mul_add(double a, double b, double c) {
#if defined(__FMA__) || defined(__ARM_FEATURE_FMA) || defined(__FP_FAST_FMA)
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}

constexpr int kMaxRiceK = 6;
constexpr int kControlK = 2;
// Where a degree's control points start among the fits, ordered (degree,
// control point): (1,1) (2,1) (2,2) (3,1) (3,2) (3,3), as Basis::pinv_by_point.
constexpr std::array<int, kMaxDegree + 1> kFirstChain{0, 0, 1, 3};

uint64_t zigzag(int64_t v) {
  return (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63);
}
int bit_length(uint64_t v) { return v == 0 ? 0 : 64 - __builtin_clzll(v); }
int eg_bits(uint64_t v, int k) { return 2 * bit_length((v >> k) + 1) - 1 + k; }

using Targets = std::array<std::array<double, kMaxFutureSteps>, 2>;
using Fits = std::array<std::array<double, 8>, 2>;  // [axis][chain], 2 spare

// Every degree's least-squares control points of both axes, unrounded: per
// point one row of the point-major pseudo-inverse times the point's target.
Fits fit_all(const Targets& t, const Basis& basis) {
  const int n = basis.n;
  Fits c{};
  const int rounded = n - (n % 2);  // the products rounded before their add
  for (int j = 0; j < rounded; ++j) {
    const auto& row = basis.pinv_by_point[static_cast<size_t>(j)];
    const double tx = t[0][static_cast<size_t>(j)], ty = t[1][static_cast<size_t>(j)];
    for (size_t k = 0; k < row.size(); ++k) {
      const double x = row[k] * tx;
      const double y = row[k] * ty;
      c[0][k] = c[0][k] + x;
      c[1][k] = c[1][k] + y;
    }
  }
  if (rounded < n) {
    const auto& row = basis.pinv_by_point[static_cast<size_t>(n - 1)];
    for (size_t k = 0; k < row.size(); ++k) {
      c[0][k] = mul_add(row[k], t[0][static_cast<size_t>(n - 1)], c[0][k]);
      c[1][k] = mul_add(row[k], t[1][static_cast<size_t>(n - 1)], c[1][k]);
    }
  }
  return c;
}

struct Degree {
  std::array<std::array<int64_t, kMaxDegree + 1>, 2> control{};
  int bits = 0;
  bool ok = false;
};

// The estimated residuals' zigzag sum at degree D (a template: the loop
// body is straight-line); false when one is beyond kMaxResidual - 2 or not
// finite. The zigzag values z = |2r + 0.5| - 0.5 (2r, or -2r - 1 below 0)
// are integers below 2^34 when in range, and their sum below 2^41, so
// summing them as doubles in four lanes is exact in any order; one out of
// range is above 2 (kMaxResidual - 2), a NaN makes the sum NaN.
template <int D>
bool residual_sum(std::span<const double> target, const Basis& basis,
                  const std::array<double, kMaxDegree>& cw, double inv_den, uint64_t* sum) {
  constexpr double kZigzagLimit = 2.0 * (static_cast<double>(kMaxResidual) - 2.0);
  const auto& w = basis.weight_d[static_cast<size_t>(D)];
  const double *w0 = w[0].data(), *w1 = w[1].data(), *w2 = w[2].data(), *t = target.data();
  const double c0 = cw[0], c1 = cw[1], c2 = cw[2];
  const size_t n = target.size();
  std::array<double, kMaxFutureSteps + 3> z;  // n used, then zeros to a multiple of 4
  double* zp = z.data();
  for (size_t j = 0; j < n; ++j) {
    double curve = 0.0;
    if constexpr (D >= 1) curve = mul_add(c0, w0[j], 0.0);
    if constexpr (D >= 2) curve = mul_add(c1, w1[j], curve);
    if constexpr (D >= 3) curve = mul_add(c2, w2[j], curve);
    const double r = std::floor(mul_add(-inv_den, curve, t[j]) + 0.5);
    zp[j] = std::fabs(r + r + 0.5) - 0.5;
  }
  std::fill_n(z.begin() + static_cast<std::ptrdiff_t>(n), 3, 0.0);
  std::array<double, 4> lanes{}, largest{};
  for (size_t j = 0; j < n; j += 4) {
    for (size_t l = 0; l < 4; ++l) {
      lanes[l] += z[j + l];
      largest[l] = largest[l] < z[j + l] ? z[j + l] : largest[l];
    }
  }
  const double total = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
  const double top = std::max(std::max(largest[0], largest[1]), std::max(largest[2], largest[3]));
  if (!(top <= kZigzagLimit) || !(total == total)) return false;
  *sum = static_cast<uint64_t>(total);
  return true;
}

// One axis at `degree`: rounds the controls and adds their bits and the
// estimated residual bits to `bits`; false when a value is out of the limits.
bool estimate_axis(std::span<const double> target, const Basis& basis, int degree,
                   const double* fit, std::array<int64_t, kMaxDegree + 1>& control, int* bits) {
  const int n = basis.n;
  for (int i = 1; i <= degree; ++i) {
    const double v = std::floor(fit[i - 1] + 0.5);
    if (!(std::fabs(v) <= static_cast<double>(kMaxControl))) return false;
    control[static_cast<size_t>(i)] = static_cast<int64_t>(v);
    *bits += eg_bits(zigzag(control[static_cast<size_t>(i)] - control[static_cast<size_t>(i - 1)]),
                     kControlK);
  }
  const double inv_den = 1.0 / static_cast<double>(basis.den[static_cast<size_t>(degree)]);
  std::array<double, kMaxDegree> cw{};
  for (int i = 1; i <= degree; ++i) {
    cw[static_cast<size_t>(i - 1)] = static_cast<double>(control[static_cast<size_t>(i)]);
  }
  uint64_t sum = 0;
  const bool in_range = degree == 0   ? residual_sum<0>(target, basis, cw, inv_den, &sum)
                        : degree == 1 ? residual_sum<1>(target, basis, cw, inv_den, &sum)
                        : degree == 2 ? residual_sum<2>(target, basis, cw, inv_den, &sum)
                                      : residual_sum<3>(target, basis, cw, inv_den, &sum);
  if (!in_range) return false;
  if (sum == 0) return true;  // a few bits in the range coder
  // Rice bits at k = log2 of the mean, from the sum alone: n (1 + k) plus
  // about sum / 2^k for the unary parts. An estimate for the degree choice.
  const int k = std::min(kMaxRiceK, bit_length(sum / static_cast<uint64_t>(n)));
  *bits += static_cast<int>(static_cast<uint64_t>(n) * static_cast<uint64_t>(1 + k) + (sum >> k));
  return true;
}

// scale_round_exact (curve_fit.h), inlined into the loop below: every value
// is an integer below 2^53, so each step is exact (fused or not) and the
// corrections are selects.
inline double scale_round_in_doubles(double num, double den, double inv_den, double res) {
  double q = std::floor(num * inv_den);  // within one of floor(num / den)
  q -= q * den > num ? 1.0 : 0.0;
  q += (q + 1.0) * den <= num ? 1.0 : 0.0;
  const double a = 2.0 * (num - q * den) * res + den, b = 2.0 * den;
  double t = std::floor(a * (0.5 * inv_den));  // div_round(rest * res, den)
  t -= t * b > a ? 1.0 : 0.0;
  t += (t + 1.0) * b <= a ? 1.0 : 0.0;
  return q * res + t;
}

// The residuals the receiver adds to the integer curve (bezier_mm): each
// point's input minus the curve, in units, rounded: within half a unit.
bool exact_residuals(std::span<const double> target, const Basis& basis, int degree,
                     int resolution_mm, const std::array<int64_t, kMaxDegree + 1>& control,
                     std::span<int64_t, kMaxFutureSteps> residual) {
  const auto du = static_cast<size_t>(degree);
  const int64_t den = basis.den[du];
  const double inv_den = 1.0 / static_cast<double>(den);
  const double res = resolution_mm;
  const auto n = static_cast<size_t>(basis.n);
  // The integer curve and the residuals in doubles (exact: scale_round_exact),
  // which vectorises. |num| <= kMaxControl * den < 2^50: the weights of one
  // point sum to at most den = n^d < 2^19.
  std::array<double, kMaxFutureSteps> curve_mm, r;  // n used
  if (degree == 0) std::fill_n(curve_mm.begin(), n, 0.0);
  const auto& w = basis.weight_d[du];
  const double c1 = static_cast<double>(control[1]), c2 = static_cast<double>(control[2]),
               c3 = static_cast<double>(control[3]), den_d = static_cast<double>(den);
  for (size_t j = 0; j < n && degree > 0; ++j) {
    double num = c1 * w[0][j];
    if (degree >= 2) num += c2 * w[1][j];
    if (degree >= 3) num += c3 * w[2][j];
    curve_mm[j] = scale_round_in_doubles(num, den_d, inv_den, res);
  }
  for (size_t j = 0; j < n; ++j) r[j] = std::floor(target[j] - curve_mm[j] / res + 0.5);
  for (size_t j = 0; j < n; ++j) {
    if (!(std::fabs(r[j]) <= static_cast<double>(kMaxResidual))) return false;
    residual[j] = static_cast<int64_t>(r[j]);
  }
  return true;
}

}  // namespace

double scale_round_exact(double num, double den, double inv_den, double resolution_mm) {
  return scale_round_in_doubles(num, den, inv_den, resolution_mm);
}

bool fit_mode(const AgentInput& in, const ModeInput& mode, const Basis& basis, ModeCode* out) {
  const int n = basis.n;
  Targets t;
  const double ox = static_cast<double>(in.origin_x_mm), oy = static_cast<double>(in.origin_y_mm);
  const double res = in.resolution_mm;
  std::array<std::array<float, kMaxFutureSteps>, 2> xy;  // gathered, so the loop below vectorises
  for (int j = 0; j < n; ++j) {
    const Point& p = mode.points[static_cast<size_t>(j * mode.point_stride)];
    xy[0][static_cast<size_t>(j)] = p.x;
    xy[1][static_cast<size_t>(j)] = p.y;
  }
  for (size_t j = 0; j < static_cast<size_t>(n); ++j) {
    t[0][j] = mul_add(double{xy[0][j]}, 1000.0, -ox) / res;
    t[1][j] = mul_add(double{xy[1][j]}, 1000.0, -oy) / res;
  }
  const Fits fits = fit_all(t, basis);
  // The degree that costs the fewest bits for both axes together (the lowest
  // of equal ones).
  Degree best;
  int best_degree = -1;
  for (int d = 0; d <= kMaxDegree; ++d) {
    if (!basis.ok[static_cast<size_t>(d)]) continue;
    Degree c;
    const size_t first = static_cast<size_t>(kFirstChain[static_cast<size_t>(d)]);
    int bits_x = 0, bits_y = 0;
    if (!estimate_axis({t[0].data(), static_cast<size_t>(n)}, basis, d, &fits[0][first],
                       c.control[0], &bits_x) ||
        !estimate_axis({t[1].data(), static_cast<size_t>(n)}, basis, d, &fits[1][first],
                       c.control[1], &bits_y)) {
      continue;
    }
    c.bits = bits_x + bits_y;
    if (best_degree < 0 || c.bits < best.bits) {
      best_degree = d;
      best = c;
    }
  }
  if (best_degree < 0) return false;
  out->degree = best_degree;
  out->control = best.control;
  for (size_t axis = 0; axis < 2; ++axis) {
    if (!exact_residuals({t[axis].data(), static_cast<size_t>(n)}, basis, best_degree,
                         in.resolution_mm, best.control[axis], out->residual[axis])) {
      return false;
    }
  }
  return true;
}

}  // namespace i2x::payload::curve
