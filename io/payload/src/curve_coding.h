// The `Curve` path coding of prediction.fbs: all modes of one agent in one
// bit stream, each axis of each mode as a Bezier curve (degree 0..3, first
// control point at the agent's position) plus the point's quantised residual
// from that curve. The curve is evaluated in integers on both sides, and every
// point is coded against it independently, so each point is within half a
// unit per axis of its input on any path (zig-zags and jumps only cost bits),
// and no error accumulates along the path. Layout: io/payload/README.md.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "i2x/payload/prediction_receiver.h"

namespace i2x::payload::curve {

// Largest agent bit stream the encoder writes: an agent that needs more (a
// path no detail level can code compactly) is not sent.
inline constexpr size_t kMaxBytes = 4096;
inline constexpr int kMaxDegree = 3;
// Magnitude limits in units, checked on both sides: they keep the integer
// evaluation inside int64 for up to kMaxFutureSteps points.
inline constexpr int64_t kMaxControl = int64_t{1} << 31;
inline constexpr int64_t kMaxResidual = int64_t{1} << 33;

// One mode as the encoder sees it: `point(j)` for j < n_points.
struct ModeInput {
  int scene = 0;
  uint8_t probability = 0;
  const Point* points = nullptr;  // n_points, every stride-th of the model's
  int point_stride = 1;           // in elements of `points`
};

struct AgentInput {
  int64_t origin_x_mm = 0;  // the agent's wire position (x_cm * 10)
  int64_t origin_y_mm = 0;
  int resolution_mm = 100;
  int stride = 1;  // time stride of the points, as Mode.stride
  int n_points = 0;
  int n_modes = 0;
  std::array<ModeInput, kMaxModes> modes{};
};

// For one point count n and each degree: the least-squares fit as a matrix
// (control points 1..d = pinv * target, control 0 fixed at 0) and the integer
// weights of bezier_mm. Depends on n only: an encoder makes one per detail level.
struct Basis {
  int n = 0;
  std::array<bool, kMaxDegree + 1> ok{};
  std::array<std::array<std::array<double, kMaxFutureSteps>, kMaxDegree>, kMaxDegree + 1> pinv{};
  std::array<std::array<std::array<int64_t, kMaxDegree>, kMaxFutureSteps>, kMaxDegree + 1> weight{};
  std::array<int64_t, kMaxDegree + 1> den{};
  // pinv point by point, the encoder's fit reads it so: by_point[j][k] is
  // pinv[d][i][j] for the k-th (d, i) of (1,1) (2,1) (2,2) (3,1) (3,2) (3,3)
  // (0.0 for a degree that is not ok, and in the two spare columns).
  std::array<std::array<double, 8>, kMaxFutureSteps> pinv_by_point{};
  // weight[d][j][i] as doubles (exact: below 2^53) at weight_d[d][i][j], for
  // the encoder's estimate.
  std::array<std::array<std::array<double, kMaxFutureSteps>, kMaxDegree>, kMaxDegree + 1>
      weight_d{};
};
void make_basis(int n, Basis* out);

// Writes the agent's stream to `out`; returns its size in bytes, or 0 when it
// does not fit kMaxBytes or a value is out of the limits above. `basis` (for
// in.n_points) saves making one; without it, or for another n, one is made.
// With `prefix_bytes`, (*prefix_bytes)[m] for m = 1..n_modes is what this call
// would return with n_modes = m (the same agent's first m modes; 0 when that
// fails), without encoding them: the range coder's length depends only on the
// probabilities of the coded bits, and a prefix codes the same bits but for
// the value of the leading mode count (3 bits of probability 1/2 whatever
// their value). The planner sizes the 3-mode level by it.
size_t encode_agent(const AgentInput& in, std::span<uint8_t, kMaxBytes> out,
                    const Basis* basis = nullptr,
                    std::array<size_t, kMaxModes + 1>* prefix_bytes = nullptr);

// A lower bound on encode_agent's size for n_modes modes, from its bits of
// probability 1/2 alone (header, per-mode scene, probability and degree, end
// marker): each halves the coder's range, and a stream of S + 1 bytes
// shifted the range S times by 8 bits, so S >= (bits - 8) / 8. The planner
// skips a level this rules out without encoding it.
size_t min_stream_bytes(int n_modes);

struct DecodeContext {
  int64_t origin_x_mm = 0;
  int64_t origin_y_mm = 0;
  int resolution_mm = 100;
  int horizon_steps = 50;
  int num_scenes = 6;
};

// Parses (and, with `out`, reconstructs) one agent's stream. False on any
// malformed stream: truncated, trailing bytes, value or count out of range,
// duplicate scene. `out` gets num_modes and modes[].
bool decode_agent(std::span<const uint8_t> bytes, const DecodeContext& ctx, ReceivedAgent* out);

// A Curve fragment's agent_records: per agent, the byte count of the rest
// (LEB128, 1 or 2 bytes, shortest form), then track_id u32, type u8, x_cm and
// y_cm i32, heading_bam and speed_cm_s u16, all little-endian, then the
// agent's stream (encode_agent).
inline constexpr size_t kRecordFixedBytes = 17;
struct AgentRecord {
  uint32_t track_id = 0;
  uint8_t type = 0;
  int32_t x_cm = 0, y_cm = 0;
  uint16_t heading_bam = 0, speed_cm_s = 0;
  std::span<const uint8_t> stream;
};
size_t record_size(size_t stream_bytes);
// Writes the record to `out` (at least record_size bytes); returns its size.
size_t write_record(const AgentRecord& r, std::span<uint8_t> out);
// Reads the record at `*pos` and moves `*pos` past it; false (and `*pos`
// unchanged) when it is truncated or its length is not in shortest form.
bool read_record(std::span<const uint8_t> records, size_t* pos, AgentRecord* out);

// Round-half-up division for den > 0: floor((2 * num + den) / (2 * den)).
int64_t div_round(int64_t num, int64_t den);

// num * resolution_mm / den rounded half up, exact in int64 for
// |num / den| < 2^46, 0 < den < 2^21, resolution_mm < 2^16 (bezier_mm stays
// within 2^33): floor(num / den) * resolution_mm plus div_round(remainder *
// resolution_mm, den).
int64_t scale_round(int64_t num, int64_t den, int64_t resolution_mm);

// The curve's offset in mm from the agent at point j (1-based) of n, control
// points in units: scale_round of sum over i of C(d, i) * c[i] * j^i *
// (n - j)^(d - i), over n^d, with c[0] = 0. The curve is kept to the mm (not
// rounded to a unit), so a path the curve fits has zero residuals.
int64_t bezier_mm(std::span<const int64_t> control, int degree, int j, int n, int resolution_mm);

}  // namespace i2x::payload::curve
