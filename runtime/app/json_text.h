// JSON written straight into one string, with no document tree in between:
// /snapshot at 256 agents is 1.2 MB of coordinates rendered at the cycle rate
// (the tree took 42 ms a render there; bench/http_snapshot_bench). Internal to
// i2x-rsu.
#pragma once

#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

namespace i2x::rsu_app {

class JsonText {
 public:
  explicit JsonText(size_t reserve = 0) { text_.reserve(reserve); }

  void begin_object() { open('{'); }
  void end_object() { close('}'); }
  void begin_array() { open('['); }
  void end_array() { close(']'); }
  void key(std::string_view name) {
    separate();
    quoted(name);
    text_ += ':';
    after_key_ = true;
  }

  // v rounded to `digits` decimals, half away from zero (std::round), written
  // without trailing zeros ("12.5", "4", "-0.001"); null when not finite.
  // Beyond 9e15 units of the last decimal: the shortest form that reads back.
  void decimal(double v, int digits) {
    separate();
    static constexpr std::array<double, 7> kPow10 = {1, 10, 100, 1e3, 1e4, 1e5, 1e6};
    const double scaled = std::round(v * kPow10[static_cast<size_t>(digits)]);
    if (!std::isfinite(scaled)) {
      text_ += "null";
      return;
    }
    if (std::fabs(scaled) > 9e15) {
      append_chars(v);
      return;
    }
    auto n = static_cast<int64_t>(scaled);
    if (n < 0) text_ += '-';
    n = n < 0 ? -n : n;
    const auto unit = static_cast<int64_t>(kPow10[static_cast<size_t>(digits)]);
    append_chars(n / unit);
    int64_t fraction = n % unit;
    if (fraction == 0) return;
    int width = digits;
    while (fraction % 10 == 0) {
      fraction /= 10;
      --width;
    }
    char buf[8] = {'.', '0', '0', '0', '0', '0', '0', '0'};
    for (int i = width; i > 0; --i, fraction /= 10) buf[i] = static_cast<char>('0' + fraction % 10);
    text_.append(buf, static_cast<size_t>(width) + 1);
  }
  void integer(int64_t v) {
    separate();
    append_chars(v);
  }
  void boolean(bool v) {
    separate();
    text_ += v ? "true" : "false";
  }
  void null() {
    separate();
    text_ += "null";
  }
  void string(std::string_view s) {
    separate();
    quoted(s);
  }

  std::string take() { return std::move(text_); }

 private:
  void open(char bracket) {
    separate();
    text_ += bracket;
    first_[static_cast<size_t>(++depth_)] = true;
  }
  void close(char bracket) {
    text_ += bracket;
    --depth_;
  }
  // The comma before every member but the first (none right after a key).
  void separate() {
    if (after_key_) {
      after_key_ = false;
      return;
    }
    if (!first_[static_cast<size_t>(depth_)]) text_ += ',';
    first_[static_cast<size_t>(depth_)] = false;
  }
  // RFC 8259 escaping: quote, backslash and control characters.
  void quoted(std::string_view s) {
    text_ += '"';
    for (const char c : s) {
      if (c == '"' || c == '\\') {
        text_ += '\\';
        text_ += c;
      } else if (static_cast<unsigned char>(c) < 0x20) {
        static constexpr char kHex[] = "0123456789abcdef";
        text_ += "\\u00";
        text_ += kHex[(c >> 4) & 0xf];
        text_ += kHex[c & 0xf];
      } else {
        text_ += c;
      }
    }
    text_ += '"';
  }
  template <typename T>
  void append_chars(T v) {
    char buf[32];
    const auto result = std::to_chars(buf, buf + sizeof buf, v);
    text_.append(buf, result.ptr);
  }

  std::string text_;
  // Per nesting depth (at most 15: the snapshot uses 6): no member written yet.
  std::array<bool, 16> first_{true};
  int depth_ = 0;
  bool after_key_ = false;
};

}  // namespace i2x::rsu_app
