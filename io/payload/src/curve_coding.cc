#include "curve_coding.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "curve_fit.h"

namespace i2x::payload::curve {
namespace {

constexpr int kControlK = 2;      // Exp-Golomb order of the control-point steps
constexpr int kMaxEgPrefix = 40;  // longer prefixes are malformed

constexpr std::array<std::array<int64_t, 4>, 4> kBinomial{
    {{1, 0, 0, 0}, {1, 1, 0, 0}, {1, 2, 1, 0}, {1, 3, 3, 1}}};

uint64_t zigzag(int64_t v) {
  return (static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63);
}
int64_t unzigzag(uint64_t z) { return static_cast<int64_t>(z >> 1) ^ -static_cast<int64_t>(z & 1); }

int bit_length(uint64_t v) { return v == 0 ? 0 : 64 - __builtin_clzll(v); }

// An adaptive binary range coder (LZMA's): 11-bit probabilities, integer only,
// so both sides compute the same bits on any CPU. Each agent's stream starts
// from fresh contexts.
constexpr int kProbBits = 11;
constexpr uint32_t kProbOne = 1u << kProbBits;
constexpr int kAdaptShift = 4;  // fast adaptation: one agent has ~600 residuals
constexpr uint32_t kTop = 1u << 24;
// Ends every stream: a truncated or corrupted one decodes its last bits as
// noise, so it fails this (and the length check) but for about 1 in 2^16.
constexpr uint64_t kEndMarker = 0xC0DE;

struct Contexts {
  // Residual bins: "is zero" by the previous residual's magnitude (0, 1, 2+);
  // sign by the previous sign; magnitude unary bins by bin and previous zero.
  static constexpr int kMagBins = 12;
  std::array<uint16_t, 3> zero{};
  std::array<uint16_t, 3> sign{};
  std::array<std::array<uint16_t, kMagBins>, 2> magnitude{};
  Contexts() {
    zero.fill(kProbOne / 2);
    sign.fill(kProbOne / 2);
    for (auto& m : magnitude) m.fill(kProbOne / 2);
  }
};

class RangeEncoder {
 public:
  explicit RangeEncoder(std::span<uint8_t> out) : out_(out) {}
  // Selects instead of branching: the bits are data, and a mispredicted
  // branch per bit cost more than the arithmetic.
  void bit(uint16_t* prob, bool b) {
    const uint32_t p = *prob;
    const uint32_t bound = (range_ >> kProbBits) * p;
    low_ += b ? bound : 0;
    range_ = b ? range_ - bound : bound;
    *prob = static_cast<uint16_t>(b ? p - (p >> kAdaptShift) : p + ((kProbOne - p) >> kAdaptShift));
    normalize();
  }
  void direct(uint64_t v, int n) {
    for (int i = n - 1; i >= 0; --i) {
      range_ >>= 1;
      if (((v >> i) & 1) != 0) low_ += range_;
      normalize();
    }
  }
  void eg(uint64_t v, int k) {
    const uint64_t w = (v >> k) + 1;
    const int len = bit_length(w);
    direct(0, len - 1);
    direct(w, len);
    direct(v, k);
  }
  // Ends the stream; returns its size in bytes, 0 on overflow. The final
  // value is rounded up to a multiple of 2^24 (range >= 2^24 leaves room), so
  // its last 3 bytes are zero and are not sent: the decoder reads them as 0.
  size_t finish() {
    low_ = (low_ + (kTop - 1)) & ~uint64_t{kTop - 1};
    for (int i = 0; i < 5; ++i) shift_low();
    if (overflow_ || emitted_ < 4) return 0;
    return emitted_ - 4;  // less the leading 0 of the first shift and the 3 zero bytes
  }
  // What finish() would return after `direct_bits` more bits of probability
  // 1/2 (the end marker), without coding them. Every shift_low() call adds
  // one byte, sent or pending (emitted_ + cache_size_ - 1 calls so far), and
  // finish() adds 5 and leaves 1 pending, so the size is the calls + 1.
  size_t size_after(int direct_bits) const {
    uint32_t range = range_;
    size_t calls = emitted_ + static_cast<size_t>(cache_size_) - 1;
    for (int i = 0; i < direct_bits; ++i) {
      range >>= 1;
      while (range < kTop) {
        range <<= 8;
        ++calls;
      }
    }
    return calls + 1 > kMaxBytes ? 0 : calls + 1;
  }

 private:
  void normalize() {
    while (range_ < kTop) {
      range_ <<= 8;
      shift_low();
    }
  }
  void shift_low() {
    if (static_cast<uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      const auto carry = static_cast<uint8_t>(low_ >> 32);
      uint8_t temp = cache_;
      do {
        emit(static_cast<uint8_t>(temp + carry));
        temp = 0xFF;
      } while (--cache_size_ != 0);
      cache_ = static_cast<uint8_t>(low_ >> 24);
    }
    ++cache_size_;
    low_ = (low_ & 0x00FFFFFFu) << 8;
  }
  void emit(uint8_t b) {
    // The first byte is always the initial cache, 0: not sent.
    if (emitted_ > 0) {
      if (emitted_ - 1 < out_.size()) {
        out_[emitted_ - 1] = b;
      } else if (b != 0 || emitted_ - 1 >= out_.size() + 3) {
        overflow_ = true;
      }
    }
    ++emitted_;
  }
  std::span<uint8_t> out_;
  uint64_t low_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  uint8_t cache_ = 0;
  uint64_t cache_size_ = 1;
  size_t emitted_ = 0;
  bool overflow_ = false;
};

// Reads past the end as zero bytes, up to the 3 the encoder leaves out; a
// stream that needs more, or ends with bytes left, is malformed (at_end()).
class RangeDecoder {
 public:
  explicit RangeDecoder(std::span<const uint8_t> in) : in_(in) {
    for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next();
  }
  bool bit(uint16_t* prob) {
    const uint32_t bound = (range_ >> kProbBits) * *prob;
    bool b = false;
    if (code_ < bound) {
      range_ = bound;
      *prob = static_cast<uint16_t>(*prob + ((kProbOne - *prob) >> kAdaptShift));
    } else {
      code_ -= bound;
      range_ -= bound;
      *prob = static_cast<uint16_t>(*prob - (*prob >> kAdaptShift));
      b = true;
    }
    normalize();
    return b;
  }
  uint64_t direct(int n) {
    uint64_t v = 0;
    for (int i = 0; i < n; ++i) {
      range_ >>= 1;
      const bool b = code_ >= range_;
      if (b) code_ -= range_;
      v = (v << 1) | (b ? 1 : 0);
      normalize();
    }
    return v;
  }
  bool eg(int k, uint64_t* v) {
    int zeros = 0;
    while (direct(1) == 0) {
      if (++zeros > kMaxEgPrefix || !ok_) return ok_ = false;
    }
    const uint64_t rest = direct(zeros);
    *v = ((((uint64_t{1} << zeros) | rest) - 1) << k) | direct(k);
    return ok_;
  }
  bool ok() const { return ok_; }
  // Every byte was read, and exactly the 3 left-out zero bytes after them;
  // the encoder's final value is within 2^24 of the interval's low end.
  bool at_end() const { return ok_ && pos_ == in_.size() + 3 && code_ < kTop; }

 private:
  void normalize() {
    while (range_ < kTop) {
      range_ <<= 8;
      code_ = (code_ << 8) | next();
    }
  }
  uint32_t next() {
    const size_t i = pos_++;
    if (i < in_.size()) return in_[i];
    if (i >= in_.size() + 3) ok_ = false;
    return 0;
  }
  std::span<const uint8_t> in_;
  size_t pos_ = 0;
  uint32_t code_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  bool ok_ = true;
};

void encode_residual(RangeEncoder& e, Contexts& c, int64_t prev, int64_t v) {
  const uint64_t prev_mag = static_cast<uint64_t>(prev < 0 ? -prev : prev);
  const size_t zc = prev_mag >= 2 ? 2 : static_cast<size_t>(prev_mag);
  e.bit(&c.zero[zc], v != 0);
  if (v == 0) return;
  e.bit(&c.sign[prev < 0 ? 0 : (prev == 0 ? 1 : 2)], v < 0);
  const uint64_t m = static_cast<uint64_t>(v < 0 ? -v : v) - 1;
  auto& bins = c.magnitude[prev == 0 ? 0 : 1];
  for (uint64_t i = 0; i < Contexts::kMagBins; ++i) {
    e.bit(&bins[i], m > i);
    if (m == i) return;
  }
  e.eg(m - Contexts::kMagBins, 0);
}

bool decode_residual(RangeDecoder& d, Contexts& c, int64_t prev, int64_t* v) {
  const uint64_t prev_mag = static_cast<uint64_t>(prev < 0 ? -prev : prev);
  const size_t zc = prev_mag >= 2 ? 2 : static_cast<size_t>(prev_mag);
  if (!d.bit(&c.zero[zc])) {
    *v = 0;
    return d.ok();
  }
  const bool negative = d.bit(&c.sign[prev < 0 ? 0 : (prev == 0 ? 1 : 2)]);
  auto& bins = c.magnitude[prev == 0 ? 0 : 1];
  uint64_t m = 0;
  while (m < Contexts::kMagBins && d.bit(&bins[m])) ++m;
  if (m == Contexts::kMagBins) {
    uint64_t extra = 0;
    if (!d.eg(0, &extra)) return false;
    m += extra;
  }
  if (m + 1 > static_cast<uint64_t>(kMaxResidual)) return false;
  *v = negative ? -static_cast<int64_t>(m + 1) : static_cast<int64_t>(m + 1);
  return d.ok();
}

int64_t ipow(int64_t b, int e) {
  int64_t r = 1;
  for (int i = 0; i < e; ++i) r *= b;
  return r;
}

// Inverts the d x d matrix `a` in place (Gauss-Jordan, partial pivoting);
// false when it is singular.
bool invert(std::array<std::array<double, 2 * kMaxDegree>, kMaxDegree>& a, int d) {
  for (int r = 0; r < d; ++r) {
    for (int s = 0; s < d; ++s) a[static_cast<size_t>(r)][static_cast<size_t>(d + s)] = r == s;
  }
  for (int col = 0; col < d; ++col) {
    int pivot = col;
    for (int r = col + 1; r < d; ++r) {
      if (std::fabs(a[static_cast<size_t>(r)][static_cast<size_t>(col)]) >
          std::fabs(a[static_cast<size_t>(pivot)][static_cast<size_t>(col)]))
        pivot = r;
    }
    if (std::fabs(a[static_cast<size_t>(pivot)][static_cast<size_t>(col)]) < 1e-12) return false;
    std::swap(a[static_cast<size_t>(col)], a[static_cast<size_t>(pivot)]);
    const double inv = 1.0 / a[static_cast<size_t>(col)][static_cast<size_t>(col)];
    for (int s = 0; s < 2 * d; ++s) a[static_cast<size_t>(col)][static_cast<size_t>(s)] *= inv;
    for (int r = 0; r < d; ++r) {
      if (r == col) continue;
      const double f = a[static_cast<size_t>(r)][static_cast<size_t>(col)];
      for (int s = 0; s < 2 * d; ++s) {
        a[static_cast<size_t>(r)][static_cast<size_t>(s)] -=
            f * a[static_cast<size_t>(col)][static_cast<size_t>(s)];
      }
    }
  }
  return true;
}

}  // namespace

void make_basis(int n, Basis* out) {
  out->n = n;
  out->ok[0] = true;
  out->den[0] = 1;
  for (int d = 1; d <= kMaxDegree; ++d) {
    const auto du = static_cast<size_t>(d);
    out->den[du] = ipow(n, d);
    std::array<std::array<double, kMaxDegree>, kMaxFutureSteps> b{};
    for (int j = 1; j <= n; ++j) {
      const auto ju = static_cast<size_t>(j - 1);
      for (int i = 1; i <= d; ++i) {
        const int64_t w = kBinomial[du][static_cast<size_t>(i)] * ipow(j, i) * ipow(n - j, d - i);
        out->weight[du][ju][static_cast<size_t>(i - 1)] = w;
        b[ju][static_cast<size_t>(i - 1)] =
            static_cast<double>(w) / static_cast<double>(out->den[du]);
      }
    }
    out->ok[du] = n >= d;
    if (!out->ok[du]) continue;
    std::array<std::array<double, 2 * kMaxDegree>, kMaxDegree> a{};
    for (int j = 0; j < n; ++j) {
      for (int r = 0; r < d; ++r) {
        for (int s = 0; s < d; ++s) {
          a[static_cast<size_t>(r)][static_cast<size_t>(s)] +=
              b[static_cast<size_t>(j)][static_cast<size_t>(r)] *
              b[static_cast<size_t>(j)][static_cast<size_t>(s)];
        }
      }
    }
    out->ok[du] = invert(a, d);
    if (!out->ok[du]) continue;
    for (int i = 0; i < d; ++i) {
      for (int j = 0; j < n; ++j) {
        double v = 0.0;
        for (int k = 0; k < d; ++k) {
          v += a[static_cast<size_t>(i)][static_cast<size_t>(d + k)] *
               b[static_cast<size_t>(j)][static_cast<size_t>(k)];
        }
        out->pinv[du][static_cast<size_t>(i)][static_cast<size_t>(j)] = v;
      }
    }
  }
  out->pinv_by_point = {};
  for (int j = 0; j < n; ++j) {
    auto& row = out->pinv_by_point[static_cast<size_t>(j)];
    size_t k = 0;
    for (size_t d = 1; d <= kMaxDegree; ++d) {
      for (size_t i = 0; i < d; ++i, ++k) {
        row[k] = out->ok[d] ? out->pinv[d][i][static_cast<size_t>(j)] : 0.0;
      }
    }
  }
  for (size_t d = 0; d <= kMaxDegree; ++d) {
    for (size_t j = 0; j < kMaxFutureSteps; ++j) {
      for (size_t i = 0; i < kMaxDegree; ++i) {
        out->weight_d[d][i][j] = static_cast<double>(out->weight[d][j][i]);
      }
    }
  }
}

namespace {

// One axis: control-point steps, then each point's residual by context. On
// a copy of the coder, so its state stays in registers (the byte stores of
// the output could alias it in memory).
void write_axis(RangeEncoder& coder, Contexts& c, std::span<const int64_t, kMaxDegree + 1> control,
                std::span<const int64_t, kMaxFutureSteps> residual, int degree, int n) {
  RangeEncoder e = coder;
  for (int i = 1; i <= degree; ++i) {
    e.eg(zigzag(control[static_cast<size_t>(i)] - control[static_cast<size_t>(i - 1)]), kControlK);
  }
  int64_t prev = 0;
  for (int j = 0; j < n; ++j) {
    encode_residual(e, c, prev, residual[static_cast<size_t>(j)]);
    prev = residual[static_cast<size_t>(j)];
  }
  coder = e;
}

// Reads one axis into mm from the agent (curve + residual) per point; false
// when malformed.
bool read_axis(RangeDecoder& d, Contexts& c, int degree, int n, int resolution_mm,
               std::span<int64_t> offset_mm, std::array<int64_t, kMaxDegree + 1>& control) {
  control = {};
  for (int i = 1; i <= degree; ++i) {
    uint64_t z = 0;
    if (!d.eg(kControlK, &z) || z > 4 * static_cast<uint64_t>(kMaxControl)) return false;
    const int64_t c_i = control[static_cast<size_t>(i - 1)] + unzigzag(z);
    if (c_i > kMaxControl || c_i < -kMaxControl) return false;
    control[static_cast<size_t>(i)] = c_i;
  }
  int64_t prev = 0;
  for (int j = 1; j <= n; ++j) {
    int64_t res = 0;
    if (!decode_residual(d, c, prev, &res)) return false;
    prev = res;
    offset_mm[static_cast<size_t>(j - 1)] =
        bezier_mm(control, degree, j, n, resolution_mm) + res * resolution_mm;
  }
  return true;
}

}  // namespace

size_t record_size(size_t stream_bytes) {
  const size_t rest = kRecordFixedBytes + stream_bytes;
  return rest + (rest < 128 ? 1 : 2);
}

size_t write_record(const AgentRecord& r, std::span<uint8_t> out) {
  const size_t rest = kRecordFixedBytes + r.stream.size();
  size_t p = 0;
  if (rest < 128) {
    out[p++] = static_cast<uint8_t>(rest);
  } else {
    out[p++] = static_cast<uint8_t>(0x80 | (rest & 0x7F));
    out[p++] = static_cast<uint8_t>(rest >> 7);
  }
  const auto le = [&](uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out[p++] = static_cast<uint8_t>(v >> (8 * i));
  };
  le(r.track_id, 4);
  le(r.type, 1);
  le(static_cast<uint32_t>(r.x_cm), 4);
  le(static_cast<uint32_t>(r.y_cm), 4);
  le(r.heading_bam, 2);
  le(r.speed_cm_s, 2);
  std::copy(r.stream.begin(), r.stream.end(), out.begin() + static_cast<std::ptrdiff_t>(p));
  return p + r.stream.size();
}

bool read_record(std::span<const uint8_t> records, size_t* pos, AgentRecord* out) {
  size_t p = *pos;
  const size_t left = records.size() - p;
  if (left < 1) return false;
  size_t rest = records[p] & 0x7Fu;
  if ((records[p++] & 0x80u) != 0) {
    // Two bytes at most; a zero high byte is not the shortest form.
    if (left < 2 || records[p] == 0 || (records[p] & 0x80u) != 0) return false;
    rest |= size_t{records[p++]} << 7;
  }
  if (rest < kRecordFixedBytes || rest > records.size() - p) return false;
  const auto le = [&](int bytes) {
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= uint64_t{records[p++]} << (8 * i);
    return v;
  };
  out->track_id = static_cast<uint32_t>(le(4));
  out->type = static_cast<uint8_t>(le(1));
  out->x_cm = static_cast<int32_t>(static_cast<uint32_t>(le(4)));
  out->y_cm = static_cast<int32_t>(static_cast<uint32_t>(le(4)));
  out->heading_bam = static_cast<uint16_t>(le(2));
  out->speed_cm_s = static_cast<uint16_t>(le(2));
  out->stream = records.subspan(p, rest - kRecordFixedBytes);
  *pos = p + out->stream.size();
  return true;
}

int64_t div_round(int64_t num, int64_t den) {
  const int64_t a = 2 * num + den, b = 2 * den;
  const int64_t q = a / b;
  return (a % b != 0 && a < 0) ? q - 1 : q;  // floor
}

int64_t scale_round(int64_t num, int64_t den, int64_t resolution_mm) {
  int64_t q = num / den;
  if (num % den != 0 && num < 0) --q;  // floor
  return q * resolution_mm + div_round((num - q * den) * resolution_mm, den);
}

int64_t bezier_mm(std::span<const int64_t> control, int degree, int j, int n, int resolution_mm) {
  if (degree == 0) return 0;
  int64_t num = 0;
  for (int i = 1; i <= degree; ++i) {
    num += kBinomial[static_cast<size_t>(degree)][static_cast<size_t>(i)] *
           control[static_cast<size_t>(i)] * ipow(j, i) * ipow(n - j, degree - i);
  }
  return scale_round(num, ipow(n, degree), resolution_mm);
}

size_t min_stream_bytes(int n_modes) {
  const int bits = 3 + 8 + 8 + n_modes * (3 + 8 + 2) + 16;
  return static_cast<size_t>((bits - 8 + 7) / 8) + 1;
}

namespace {

size_t encode_with(const AgentInput& in, std::span<uint8_t, kMaxBytes> out, const Basis& basis,
                   std::array<size_t, kMaxModes + 1>* prefix_bytes) {
  RangeEncoder w(out);
  Contexts contexts;
  w.direct(static_cast<uint64_t>(in.n_modes - 1), 3);
  w.direct(static_cast<uint64_t>(in.stride), 8);
  w.direct(static_cast<uint64_t>(in.n_points), 8);
  ModeCode code;
  for (int m = 0; m < in.n_modes; ++m) {
    const ModeInput& mode = in.modes[static_cast<size_t>(m)];
    if (!fit_mode(in, mode, basis, &code)) return 0;
    w.direct(static_cast<uint64_t>(mode.scene), 3);
    w.direct(mode.probability, 8);
    w.direct(static_cast<uint64_t>(code.degree), 2);
    write_axis(w, contexts, code.control[0], code.residual[0], code.degree, in.n_points);
    write_axis(w, contexts, code.control[1], code.residual[1], code.degree, in.n_points);
    if (prefix_bytes != nullptr) (*prefix_bytes)[static_cast<size_t>(m + 1)] = w.size_after(16);
  }
  w.direct(kEndMarker, 16);
  return w.finish();
}

}  // namespace

size_t encode_agent(const AgentInput& in, std::span<uint8_t, kMaxBytes> out, const Basis* shared,
                    std::array<size_t, kMaxModes + 1>* prefix_bytes) {
  if (prefix_bytes != nullptr) prefix_bytes->fill(0);
  if (in.n_modes < 1 || in.n_modes > kMaxModes || in.n_points < 1 ||
      in.n_points > kMaxFutureSteps || in.stride < 1 || in.stride > 255 || in.resolution_mm < 1) {
    return 0;
  }
  if (shared != nullptr && shared->n == in.n_points)
    return encode_with(in, out, *shared, prefix_bytes);
  // A basis of its own (28 kB on the stack), only when none is given.
  Basis local;
  make_basis(in.n_points, &local);
  return encode_with(in, out, local, prefix_bytes);
}

bool decode_agent(std::span<const uint8_t> bytes, const DecodeContext& ctx, ReceivedAgent* out) {
  RangeDecoder r(bytes);
  Contexts contexts;
  uint64_t n_modes = r.direct(3) + 1;
  const uint64_t stride = r.direct(8);
  const uint64_t n_points = r.direct(8);
  if (static_cast<int>(n_modes) > ctx.num_scenes || stride == 0 || n_points == 0 ||
      n_points > static_cast<uint64_t>(kMaxFutureSteps) ||
      n_points * stride > static_cast<uint64_t>(ctx.horizon_steps)) {
    return false;
  }
  const int n = static_cast<int>(n_points);
  uint32_t scenes_seen = 0;
  std::array<std::array<int64_t, kMaxFutureSteps>, 2> offset_mm{};
  std::array<std::array<int64_t, kMaxDegree + 1>, 2> control{};
  for (int m = 0; m < static_cast<int>(n_modes); ++m) {
    const uint64_t scene = r.direct(3), probability = r.direct(8), degree = r.direct(2);
    if (!r.ok()) return false;
    if (static_cast<int>(scene) >= ctx.num_scenes || (scenes_seen & (1u << scene)) != 0) {
      return false;
    }
    scenes_seen |= 1u << scene;
    for (size_t axis = 0; axis < 2; ++axis) {
      if (!read_axis(r, contexts, static_cast<int>(degree), n, ctx.resolution_mm, offset_mm[axis],
                     control[axis])) {
        return false;
      }
    }
    if (out == nullptr) continue;
    ReceivedMode& rm = out->modes[static_cast<size_t>(m)];
    rm.scene = static_cast<int>(scene);
    rm.probability = static_cast<float>(probability) / 255.0f;
    rm.stride = static_cast<int>(stride);
    rm.num_points = n;
    rm.curve_degree = static_cast<int>(degree);
    rm.curve_control = control;
    for (int j = 0; j < n; ++j) {
      const int64_t x_mm = ctx.origin_x_mm + offset_mm[0][static_cast<size_t>(j)];
      const int64_t y_mm = ctx.origin_y_mm + offset_mm[1][static_cast<size_t>(j)];
      rm.points[static_cast<size_t>(j)] = {static_cast<float>(static_cast<double>(x_mm) / 1000.0),
                                           static_cast<float>(static_cast<double>(y_mm) / 1000.0)};
    }
  }
  if (r.direct(16) != kEndMarker || !r.at_end()) return false;
  if (out != nullptr) out->num_modes = static_cast<int>(n_modes);
  return true;
}

}  // namespace i2x::payload::curve
