#include "i2x/io/candump.h"

#include <ctime>
#include <fstream>
#include <sstream>

namespace i2x::io {
namespace {

constexpr uint32_t kErrorFlag = 0x20000000u;  // CAN_ERR_FLAG
constexpr uint32_t kExtendedMask = 0x1FFFFFFFu;

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r'; }

void skip_spaces(std::string_view s, size_t* i) {
  while (*i < s.size() && is_space(s[*i])) ++*i;
}

// "(seconds.fraction)" with up to 9 fraction digits.
bool parse_timestamp(std::string_view s, size_t* i, int64_t* ns) {
  if (*i >= s.size() || s[*i] != '(') return false;
  ++*i;
  int64_t seconds = 0;
  int digits = 0;
  while (*i < s.size() && s[*i] >= '0' && s[*i] <= '9') {
    if (++digits > 12) return false;  // beyond year 33000: not a candump time
    seconds = seconds * 10 + (s[*i] - '0');
    ++*i;
  }
  if (digits == 0 || *i >= s.size() || s[*i] != '.') return false;
  ++*i;
  int64_t fraction = 0;
  int fraction_digits = 0;
  while (*i < s.size() && s[*i] >= '0' && s[*i] <= '9') {
    if (++fraction_digits > 9) return false;
    fraction = fraction * 10 + (s[*i] - '0');
    ++*i;
  }
  if (fraction_digits == 0 || *i >= s.size() || s[*i] != ')') return false;
  ++*i;
  for (int k = fraction_digits; k < 9; ++k) fraction *= 10;
  *ns = seconds * 1'000'000'000 + fraction;
  return true;
}

// Hex byte pairs, '.' separators allowed as in can-utils' lib.c.
bool parse_data(std::string_view s, size_t* i, CanFrame* f, size_t max_bytes, CandumpError* error) {
  size_t n = 0;
  while (*i < s.size() && !is_space(s[*i]) && s[*i] != '_') {
    if (s[*i] == '.') {
      ++*i;
      continue;
    }
    const int hi = hex_value(s[*i]);
    const int lo = *i + 1 < s.size() ? hex_value(s[*i + 1]) : -1;
    if (hi < 0 || lo < 0) {
      *error = CandumpError::kBadData;
      return false;
    }
    if (n == max_bytes) {
      *error = CandumpError::kBadLength;
      return false;
    }
    f->data[n++] = static_cast<uint8_t>(hi << 4 | lo);
    *i += 2;
  }
  f->length = static_cast<uint8_t>(n);
  return true;
}

}  // namespace

const char* to_string(CandumpError error) {
  switch (error) {
    case CandumpError::kSyntax:
      return "syntax";
    case CandumpError::kBadTimestamp:
      return "bad_timestamp";
    case CandumpError::kBadId:
      return "bad_id";
    case CandumpError::kBadData:
      return "bad_data";
    case CandumpError::kBadLength:
      return "bad_length";
    case CandumpError::kCount:
      break;
  }
  return "none";
}

bool parse_candump_line(std::string_view s, CanFrame* f, CandumpError* error) {
  *f = CanFrame{};
  size_t i = 0;
  skip_spaces(s, &i);
  if (!parse_timestamp(s, &i, &f->timestamp_ns)) {
    *error = CandumpError::kBadTimestamp;
    return false;
  }
  const size_t before_interface = i;
  skip_spaces(s, &i);
  if (i == before_interface) {
    *error = CandumpError::kSyntax;
    return false;
  }
  const size_t interface_start = i;
  while (i < s.size() && !is_space(s[i])) ++i;
  if (i == interface_start || i - interface_start > 15) {  // IFNAMSIZ - 1
    *error = CandumpError::kSyntax;
    return false;
  }
  skip_spaces(s, &i);

  const size_t id_start = i;
  uint32_t id = 0;
  while (i < s.size() && s[i] != '#') {
    const int v = hex_value(s[i]);
    if (v < 0 || i - id_start >= 8) {
      *error = CandumpError::kBadId;
      return false;
    }
    id = id << 4 | static_cast<uint32_t>(v);
    ++i;
  }
  const size_t id_digits = i - id_start;
  if (i >= s.size()) {
    *error = CandumpError::kSyntax;
    return false;
  }
  if (id_digits == 3) {
    if (id > 0x7FF) {
      *error = CandumpError::kBadId;
      return false;
    }
  } else if (id_digits == 8) {
    f->error = (id & kErrorFlag) != 0;
    f->extended = !f->error;
    if ((id & ~(kExtendedMask | kErrorFlag)) != 0) {
      *error = CandumpError::kBadId;
      return false;
    }
    id &= kExtendedMask;
  } else {
    *error = CandumpError::kBadId;
    return false;
  }
  f->id = id;
  ++i;  // '#'

  if (i < s.size() && s[i] == '#') {
    f->fd = true;
    ++i;
    if (i >= s.size() || hex_value(s[i]) < 0) {  // the FD flags digit (BRS, ESI)
      *error = CandumpError::kSyntax;
      return false;
    }
    ++i;
    if (!parse_data(s, &i, f, 64, error)) return false;
    if (!is_valid_fd_length(f->length)) {
      *error = CandumpError::kBadLength;
      return false;
    }
  } else if (i < s.size() && (s[i] == 'R' || s[i] == 'r')) {
    f->remote = true;
    ++i;
    if (i < s.size() && s[i] >= '0' && s[i] <= '8') f->length = static_cast<uint8_t>(s[i++] - '0');
  } else {
    if (!parse_data(s, &i, f, 8, error)) return false;
    // "_<dlc>": a classic 8-byte frame's raw DLC 9..15; the payload stays 8 bytes.
    if (i < s.size() && s[i] == '_') {
      if (f->length != 8 || i + 1 >= s.size() || hex_value(s[i + 1]) < 9) {
        *error = CandumpError::kBadLength;
        return false;
      }
      i += 2;
    }
  }
  skip_spaces(s, &i);
  // candump -x style direction marker, then nothing.
  if (i < s.size() && (s[i] == 'R' || s[i] == 'T')) {
    ++i;
    skip_spaces(s, &i);
  }
  if (i != s.size()) {
    *error = CandumpError::kSyntax;
    return false;
  }
  return true;
}

int64_t monotonic_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::optional<CandumpReplaySource> CandumpReplaySource::open(const std::string& path,
                                                             ReplayPacing pacing,
                                                             std::string* error,
                                                             MonotonicClock clock) {
  std::ifstream file(path, std::ios::binary);
  if (!file) {
    *error = "cannot open candump log " + path;
    return std::nullopt;
  }
  std::ostringstream text;
  text << file.rdbuf();
  return CandumpReplaySource(text.str(), pacing, std::move(clock));
}

CandumpReplaySource::CandumpReplaySource(std::string text, ReplayPacing pacing,
                                         MonotonicClock clock)
    : text_(std::move(text)), pacing_(pacing), clock_(std::move(clock)) {}

bool CandumpReplaySource::next_frame(CanFrame* frame) {
  while (position_ < text_.size()) {
    size_t end = text_.find('\n', position_);
    if (end == std::string::npos) end = text_.size();
    const std::string_view line(text_.data() + position_, end - position_);
    position_ = end + 1;
    ++line_number_;
    if (line.find_first_not_of(" \t\r") == std::string_view::npos) continue;
    CandumpError error = CandumpError::kCount;
    if (parse_candump_line(line, frame, &error)) return true;
    ++errors_[static_cast<size_t>(error)];
  }
  return false;
}

ReadStatus CandumpReplaySource::read(CanFrame* frame) {
  if (!has_pending_) {
    if (!next_frame(&pending_)) return ReadStatus::kEnd;
    has_pending_ = true;
  }
  if (pacing_ == ReplayPacing::kOriginalTiming) {
    const int64_t now = clock_();
    if (!started_) {
      started_ = true;
      first_log_ns_ = pending_.timestamp_ns;
      first_clock_ns_ = now;
    }
    if (now - first_clock_ns_ < pending_.timestamp_ns - first_log_ns_) return ReadStatus::kNone;
  }
  *frame = pending_;
  has_pending_ = false;
  ++frames_;
  return ReadStatus::kFrame;
}

}  // namespace i2x::io
