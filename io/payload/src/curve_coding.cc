#include "curve_coding.h"

#include <cmath>
#include <limits>

namespace i2x::payload::curve {
namespace {

// Rice quotients of kRiceEscape or more continue as Exp-Golomb (order 0), so
// one wild residual costs tens of bits, not millions.
constexpr uint64_t kRiceEscape = 16;
constexpr int kMaxRiceK = 6;
constexpr int kAllZero = 7;       // residual parameter: every residual of the axis is 0
constexpr int kControlK = 2;      // Exp-Golomb order of the control-point steps
constexpr int kMaxEgPrefix = 40;  // longer prefixes are malformed

constexpr std::array<std::array<int64_t, 4>, 4> kBinomial{
    {{1, 0, 0, 0}, {1, 1, 0, 0}, {1, 2, 1, 0}, {1, 3, 3, 1}}};

uint64_t zigzag(int64_t v) {
  return (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63);
}
int64_t unzigzag(uint64_t z) { return static_cast<int64_t>(z >> 1) ^ -static_cast<int64_t>(z & 1); }

int bit_length(uint64_t v) { return v == 0 ? 0 : 64 - __builtin_clzll(v); }

// Bits of Exp-Golomb order k of v.
int eg_bits(uint64_t v, int k) { return 2 * bit_length((v >> k) + 1) - 1 + k; }
int rice_bits(uint64_t z, int k) {
  const uint64_t q = z >> k;
  if (q < kRiceEscape) return static_cast<int>(q) + 1 + k;
  return static_cast<int>(kRiceEscape) + eg_bits(q - kRiceEscape, 0) + k;
}

class BitWriter {
 public:
  explicit BitWriter(std::span<uint8_t> out) : out_(out) {}
  void put(uint64_t v, int n) {
    for (int i = n - 1; i >= 0; --i) bit(((v >> i) & 1) != 0);
  }
  void eg(uint64_t v, int k) {
    const uint64_t w = (v >> k) + 1;
    const int len = bit_length(w);
    put(0, len - 1);
    put(w, len);
    put(v, k);
  }
  void rice(uint64_t z, int k) {
    const uint64_t q = z >> k;
    const uint64_t ones = q < kRiceEscape ? q : kRiceEscape;
    for (uint64_t i = 0; i < ones; ++i) bit(true);
    if (q < kRiceEscape) {
      bit(false);
    } else {
      eg(q - kRiceEscape, 0);
    }
    put(z, k);
  }
  bool overflow() const { return overflow_; }
  size_t bytes() const { return (bits_ + 7) / 8; }

 private:
  void bit(bool b) {
    const size_t byte = bits_ / 8;
    if (byte >= out_.size()) {
      overflow_ = true;
      return;
    }
    if (bits_ % 8 == 0) out_[byte] = 0;
    if (b) out_[byte] = static_cast<uint8_t>(out_[byte] | (0x80u >> (bits_ % 8)));
    ++bits_;
  }
  std::span<uint8_t> out_;
  size_t bits_ = 0;
  bool overflow_ = false;
};

// Every read checks the end; a failed read poisons the reader.
class BitReader {
 public:
  explicit BitReader(std::span<const uint8_t> in) : in_(in) {}
  bool get(int n, uint64_t* v) {
    uint64_t r = 0;
    for (int i = 0; i < n; ++i) {
      bool b = false;
      if (!bit(&b)) return false;
      r = (r << 1) | (b ? 1 : 0);
    }
    *v = r;
    return true;
  }
  bool eg(int k, uint64_t* v) {
    int zeros = 0;
    bool b = false;
    for (;;) {
      if (!bit(&b)) return false;
      if (b) break;
      if (++zeros > kMaxEgPrefix) return ok_ = false;
    }
    uint64_t rest = 0, low = 0;
    if (!get(zeros, &rest) || !get(k, &low)) return false;
    *v = ((((uint64_t{1} << zeros) | rest) - 1) << k) | low;
    return true;
  }
  bool rice(int k, uint64_t* z) {
    uint64_t q = 0;
    bool b = true;
    while (q < kRiceEscape) {
      if (!bit(&b)) return false;
      if (!b) break;
      ++q;
    }
    if (q == kRiceEscape) {
      uint64_t extra = 0;
      if (!eg(0, &extra)) return false;
      q += extra;
    }
    uint64_t low = 0;
    if (!get(k, &low)) return false;
    *z = (q << k) | low;
    return true;
  }
  // The stream ends within the last byte, and its padding is zero.
  bool at_end() const {
    if (!ok_ || in_.size() != (pos_ + 7) / 8) return false;
    return pos_ % 8 == 0 || (in_[pos_ / 8] & (0xFFu >> (pos_ % 8))) == 0;
  }

 private:
  bool bit(bool* b) {
    if (!ok_ || pos_ / 8 >= in_.size()) return ok_ = false;
    *b = ((in_[pos_ / 8] >> (7 - pos_ % 8)) & 1) != 0;
    ++pos_;
    return true;
  }
  std::span<const uint8_t> in_;
  size_t pos_ = 0;
  bool ok_ = true;
};

int64_t ipow(int64_t b, int e) {
  int64_t r = 1;
  for (int i = 0; i < e; ++i) r *= b;
  return r;
}

// One axis of one mode at one degree: control points, residuals, their cost.
struct AxisCode {
  std::array<int64_t, kMaxDegree + 1> control{};  // control[0] = 0: the agent's position
  std::array<int64_t, kMaxFutureSteps> residual{};
  int k = 0;
  int bits = 0;
  bool ok = false;
};

// Least squares control points 1..degree on the target units (control 0 is
// fixed at 0), by Gaussian elimination on the normal equations.
bool fit(std::span<const double> target, int n, int degree, std::array<double, kMaxDegree>* c) {
  if (degree == 0) return true;
  if (n < degree) return false;
  std::array<std::array<double, kMaxDegree + 1>, kMaxDegree> a{};
  for (int j = 1; j <= n; ++j) {
    const double t = static_cast<double>(j) / n;
    std::array<double, kMaxDegree> b{};
    for (int i = 1; i <= degree; ++i) {
      b[static_cast<size_t>(i - 1)] =
          static_cast<double>(kBinomial[static_cast<size_t>(degree)][static_cast<size_t>(i)]) *
          std::pow(t, i) * std::pow(1.0 - t, degree - i);
    }
    for (int r = 0; r < degree; ++r) {
      for (int s = 0; s < degree; ++s)
        a[static_cast<size_t>(r)][static_cast<size_t>(s)] +=
            b[static_cast<size_t>(r)] * b[static_cast<size_t>(s)];
      a[static_cast<size_t>(r)][static_cast<size_t>(degree)] +=
          b[static_cast<size_t>(r)] * target[static_cast<size_t>(j - 1)];
    }
  }
  for (int col = 0; col < degree; ++col) {
    int pivot = col;
    for (int r = col + 1; r < degree; ++r) {
      if (std::fabs(a[static_cast<size_t>(r)][static_cast<size_t>(col)]) >
          std::fabs(a[static_cast<size_t>(pivot)][static_cast<size_t>(col)]))
        pivot = r;
    }
    if (std::fabs(a[static_cast<size_t>(pivot)][static_cast<size_t>(col)]) < 1e-12) return false;
    std::swap(a[static_cast<size_t>(col)], a[static_cast<size_t>(pivot)]);
    for (int r = 0; r < degree; ++r) {
      if (r == col) continue;
      const double f = a[static_cast<size_t>(r)][static_cast<size_t>(col)] /
                       a[static_cast<size_t>(col)][static_cast<size_t>(col)];
      for (int s = col; s <= degree; ++s)
        a[static_cast<size_t>(r)][static_cast<size_t>(s)] -=
            f * a[static_cast<size_t>(col)][static_cast<size_t>(s)];
    }
  }
  for (int r = 0; r < degree; ++r) {
    (*c)[static_cast<size_t>(r)] = a[static_cast<size_t>(r)][static_cast<size_t>(degree)] /
                                   a[static_cast<size_t>(r)][static_cast<size_t>(r)];
  }
  return true;
}

AxisCode code_axis(std::span<const double> target, int n, int degree) {
  AxisCode out;
  std::array<double, kMaxDegree> c{};
  if (!fit(target, n, degree, &c)) return out;
  out.bits = 0;
  for (int i = 1; i <= degree; ++i) {
    const double v = std::round(c[static_cast<size_t>(i - 1)]);
    if (!(std::fabs(v) <= static_cast<double>(kMaxControl))) return out;
    out.control[static_cast<size_t>(i)] = static_cast<int64_t>(v);
    out.bits += eg_bits(
        zigzag(out.control[static_cast<size_t>(i)] - out.control[static_cast<size_t>(i - 1)]),
        kControlK);
  }
  bool all_zero = true;
  for (int j = 1; j <= n; ++j) {
    const double r = std::round(target[static_cast<size_t>(j - 1)] -
                                static_cast<double>(bezier_at(out.control, degree, j, n)));
    if (!(std::fabs(r) <= static_cast<double>(kMaxResidual))) return out;
    out.residual[static_cast<size_t>(j - 1)] = static_cast<int64_t>(r);
    all_zero = all_zero && r == 0.0;
  }
  out.ok = true;
  out.bits += 3;
  if (all_zero) {
    out.k = kAllZero;
    return out;
  }
  int best = std::numeric_limits<int>::max();
  for (int k = 0; k <= kMaxRiceK; ++k) {
    int bits = 0;
    for (int j = 0; j < n; ++j) bits += rice_bits(zigzag(out.residual[static_cast<size_t>(j)]), k);
    if (bits < best) {
      best = bits;
      out.k = k;
    }
  }
  out.bits += best;
  return out;
}

void write_axis(BitWriter& w, const AxisCode& a, int degree, int n) {
  for (int i = 1; i <= degree; ++i) {
    w.eg(zigzag(a.control[static_cast<size_t>(i)] - a.control[static_cast<size_t>(i - 1)]),
         kControlK);
  }
  w.put(static_cast<uint64_t>(a.k), 3);
  if (a.k == kAllZero) return;
  for (int j = 0; j < n; ++j) w.rice(zigzag(a.residual[static_cast<size_t>(j)]), a.k);
}

// Reads one axis into units (curve + residual) per point; false when malformed.
bool read_axis(BitReader& r, int degree, int n, std::span<int64_t> units) {
  std::array<int64_t, kMaxDegree + 1> control{};
  for (int i = 1; i <= degree; ++i) {
    uint64_t z = 0;
    if (!r.eg(kControlK, &z)) return false;
    const int64_t step = unzigzag(z);
    const int64_t prev = control[static_cast<size_t>(i - 1)];
    // Both within kMaxControl, so the sum cannot overflow.
    if (step > 2 * kMaxControl || step < -2 * kMaxControl) return false;
    const int64_t c = prev + step;
    if (c > kMaxControl || c < -kMaxControl) return false;
    control[static_cast<size_t>(i)] = c;
  }
  uint64_t k = 0;
  if (!r.get(3, &k)) return false;
  if (k != kAllZero && k > kMaxRiceK) return false;
  for (int j = 1; j <= n; ++j) {
    int64_t res = 0;
    if (k != kAllZero) {
      uint64_t z = 0;
      if (!r.rice(static_cast<int>(k), &z)) return false;
      if (z > 2 * static_cast<uint64_t>(kMaxResidual)) return false;
      res = unzigzag(z);
    }
    units[static_cast<size_t>(j - 1)] = bezier_at(control, degree, j, n) + res;
  }
  return true;
}

}  // namespace

int64_t div_round(int64_t num, int64_t den) {
  const int64_t a = 2 * num + den, b = 2 * den;
  const int64_t q = a / b;
  return (a % b != 0 && a < 0) ? q - 1 : q;  // floor
}

int64_t bezier_at(std::span<const int64_t> control, int degree, int j, int n) {
  if (degree == 0) return 0;
  int64_t num = 0;
  for (int i = 1; i <= degree; ++i) {
    num += kBinomial[static_cast<size_t>(degree)][static_cast<size_t>(i)] *
           control[static_cast<size_t>(i)] * ipow(j, i) * ipow(n - j, degree - i);
  }
  return div_round(num, ipow(n, degree));
}

size_t encode_agent(const AgentInput& in, std::span<uint8_t, kMaxBytes> out) {
  if (in.n_modes < 1 || in.n_modes > kMaxModes || in.n_points < 1 ||
      in.n_points > kMaxFutureSteps || in.stride < 1 || in.stride > 255 || in.resolution_mm < 1) {
    return 0;
  }
  BitWriter w(out);
  w.put(static_cast<uint64_t>(in.n_modes - 1), 3);
  w.put(static_cast<uint64_t>(in.stride), 8);
  w.put(static_cast<uint64_t>(in.n_points), 8);
  const auto n = in.n_points;
  for (int m = 0; m < in.n_modes; ++m) {
    const ModeInput& mode = in.modes[static_cast<size_t>(m)];
    std::array<std::array<double, kMaxFutureSteps>, 2> target{};
    for (int j = 0; j < n; ++j) {
      const Point& p = mode.points[static_cast<size_t>(j * mode.point_stride)];
      target[0][static_cast<size_t>(j)] =
          (double{p.x} * 1000.0 - static_cast<double>(in.origin_x_mm)) / in.resolution_mm;
      target[1][static_cast<size_t>(j)] =
          (double{p.y} * 1000.0 - static_cast<double>(in.origin_y_mm)) / in.resolution_mm;
    }
    // The degree that costs the fewest bits for both axes together.
    int best_degree = -1;
    std::array<AxisCode, 2> best{};
    for (int d = 0; d <= kMaxDegree; ++d) {
      const std::array<AxisCode, 2> c{code_axis({target[0].data(), static_cast<size_t>(n)}, n, d),
                                      code_axis({target[1].data(), static_cast<size_t>(n)}, n, d)};
      if (!c[0].ok || !c[1].ok) continue;
      if (best_degree < 0 || c[0].bits + c[1].bits < best[0].bits + best[1].bits) {
        best_degree = d;
        best = c;
      }
    }
    if (best_degree < 0) return 0;
    w.put(static_cast<uint64_t>(mode.scene), 3);
    w.put(mode.probability, 8);
    w.put(static_cast<uint64_t>(best_degree), 2);
    write_axis(w, best[0], best_degree, n);
    write_axis(w, best[1], best_degree, n);
  }
  return w.overflow() ? 0 : w.bytes();
}

bool decode_agent(std::span<const uint8_t> bytes, const DecodeContext& ctx, ReceivedAgent* out) {
  BitReader r(bytes);
  uint64_t n_modes = 0, stride = 0, n_points = 0;
  if (!r.get(3, &n_modes) || !r.get(8, &stride) || !r.get(8, &n_points)) return false;
  ++n_modes;
  if (static_cast<int>(n_modes) > ctx.num_scenes || stride == 0 || n_points == 0 ||
      n_points > static_cast<uint64_t>(kMaxFutureSteps) ||
      n_points * stride > static_cast<uint64_t>(ctx.horizon_steps)) {
    return false;
  }
  const int n = static_cast<int>(n_points);
  uint32_t scenes_seen = 0;
  std::array<std::array<int64_t, kMaxFutureSteps>, 2> units{};
  for (int m = 0; m < static_cast<int>(n_modes); ++m) {
    uint64_t scene = 0, probability = 0, degree = 0;
    if (!r.get(3, &scene) || !r.get(8, &probability) || !r.get(2, &degree)) return false;
    if (static_cast<int>(scene) >= ctx.num_scenes || (scenes_seen & (1u << scene)) != 0) {
      return false;
    }
    scenes_seen |= 1u << scene;
    for (auto& axis : units) {
      if (!read_axis(r, static_cast<int>(degree), n, axis)) return false;
    }
    if (out == nullptr) continue;
    ReceivedMode& rm = out->modes[static_cast<size_t>(m)];
    rm.scene = static_cast<int>(scene);
    rm.probability = static_cast<float>(probability) / 255.0f;
    rm.stride = static_cast<int>(stride);
    rm.num_points = n;
    for (int j = 0; j < n; ++j) {
      const int64_t x_mm = ctx.origin_x_mm + units[0][static_cast<size_t>(j)] * ctx.resolution_mm;
      const int64_t y_mm = ctx.origin_y_mm + units[1][static_cast<size_t>(j)] * ctx.resolution_mm;
      rm.points[static_cast<size_t>(j)] = {static_cast<float>(static_cast<double>(x_mm) / 1000.0),
                                           static_cast<float>(static_cast<double>(y_mm) / 1000.0)};
    }
  }
  if (!r.at_end()) return false;
  if (out != nullptr) out->num_modes = static_cast<int>(n_modes);
  return true;
}

}  // namespace i2x::payload::curve
