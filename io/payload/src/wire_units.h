// Conversions between SI values and the integer units of prediction.fbs, in one
// place so the encoder and the receiver cannot disagree.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>

namespace i2x::payload::wire {

inline constexpr uint16_t kUnknownDs = 0xFFFF;
inline constexpr double kBamPerRad = 65536.0 / (2.0 * std::numbers::pi);

template <typename T>
T clamp_round(double v) {
  const double lo = static_cast<double>(std::numeric_limits<T>::min());
  const double hi = static_cast<double>(std::numeric_limits<T>::max());
  return static_cast<T>(std::clamp(std::round(v), lo, hi));
}

inline int32_t to_cm(float m) { return clamp_round<int32_t>(double{m} * 100.0); }
inline uint16_t to_cm_s(float m_s) { return clamp_round<uint16_t>(double{m_s} * 100.0); }
inline uint8_t to_unit_byte(float p) {
  return clamp_round<uint8_t>(std::clamp(double{p}, 0.0, 1.0) * 255.0);
}

inline uint16_t to_bam(float rad) {
  double turns = std::fmod(double{rad} * kBamPerRad, 65536.0);
  if (turns < 0) turns += 65536.0;
  return static_cast<uint16_t>(static_cast<uint32_t>(std::lround(turns)) & 0xFFFFu);
}
inline float from_bam(uint16_t bam) { return static_cast<float>(bam / kBamPerRad); }

// Seconds to tenths; negative (unknown) to kUnknownDs.
inline uint16_t to_ds(float s) {
  if (!(s >= 0.0f)) return kUnknownDs;
  return std::min<uint16_t>(clamp_round<uint16_t>(double{s} * 10.0), kUnknownDs - 1);
}
inline float from_ds(uint16_t ds) {
  return ds == kUnknownDs ? -1.0f : static_cast<float>(ds) / 10.0f;
}

inline int32_t to_age_ms(int64_t age_ns) {
  if (age_ns < 0) return -1;
  return static_cast<int32_t>(std::min<int64_t>(age_ns / 1'000'000, INT32_MAX));
}

// The delta from the reconstructed position `from_mm` to `target_m`, in units
// of `resolution_mm`, saturated to a byte.
inline int8_t delta_units(float target_m, int64_t from_mm, int resolution_mm) {
  const double target_mm = double{target_m} * 1000.0;
  return clamp_round<int8_t>((target_mm - static_cast<double>(from_mm)) / resolution_mm);
}

// The same delta, unsaturated.
inline int64_t exact_units(float target_m, int64_t from_mm, int resolution_mm) {
  const double target_mm = double{target_m} * 1000.0;
  return std::llround((target_mm - static_cast<double>(from_mm)) / resolution_mm);
}

// Two values in -8..7 as one byte: x in the low nibble, y in the high one.
inline int8_t pack_nibbles(int x, int y) {
  return static_cast<int8_t>(static_cast<uint8_t>((x & 0xF) | ((y & 0xF) << 4)));
}
inline int low_nibble(int8_t b) {
  const int v = static_cast<uint8_t>(b) & 0xF;
  return v >= 8 ? v - 16 : v;
}
inline int high_nibble(int8_t b) {
  const int v = (static_cast<uint8_t>(b) >> 4) & 0xF;
  return v >= 8 ? v - 16 : v;
}

}  // namespace i2x::payload::wire
