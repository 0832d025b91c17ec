#include "i2x/io/dbc.h"

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

namespace i2x::io {
namespace {

constexpr uint32_t kExtendedIdFlag = 0x80000000u;

// Frame bit position of the value's bit `lsb_index` (0 = least significant).
// Motorola signals are numbered from their MSB along the DBC "sawtooth".
int frame_bit(const DbcSignal& s, int lsb_index) {
  if (s.little_endian) return s.start_bit + lsb_index;
  int pos = s.start_bit;
  for (int k = 0; k < s.length - 1 - lsb_index; ++k) pos = (pos % 8 == 0) ? pos + 15 : pos - 1;
  return pos;
}

bool fits(const DbcSignal& s, int message_length) {
  for (int i = 0; i < s.length; ++i) {
    const int b = frame_bit(s, i);
    if (b < 0 || b >= message_length * 8) return false;
  }
  return true;
}

void set_raw_range(DbcSignal& s) {
  s.has_range = !(s.min == 0.0 && s.max == 0.0);
  if (!s.has_range) return;
  constexpr double kEps = 1e-6;  // absorbs decimal rounding such as 6553.4 / 0.1
  double lo = (s.min - s.offset) / s.factor;
  double hi = (s.max - s.offset) / s.factor;
  if (lo > hi) std::swap(lo, hi);
  s.raw_min = static_cast<int64_t>(std::ceil(lo - kEps));
  s.raw_max = static_cast<int64_t>(std::floor(hi + kEps));
}

DbcParseResult fail(int line, const std::string& what) {
  return {std::nullopt, "line " + std::to_string(line) + ": " + what};
}

}  // namespace

const DbcSignal* DbcMessage::find_signal(std::string_view signal_name) const {
  for (const auto& s : signals)
    if (s.name == signal_name) return &s;
  return nullptr;
}

const DbcMessage* Dbc::find_message(std::string_view message_name) const {
  for (const auto& m : messages)
    if (m.name == message_name) return &m;
  return nullptr;
}

static DbcParseResult parse_dbc_lines(std::string_view text) {
  static const std::regex kMessage(R"(^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+\w+\s*$)");
  static const std::regex kSignal(
      R"(^\s+SG_\s+(\w+)\s+(\w*)\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([^,]+),([^)]+)\)\s*)"
      R"(\[([^|]+)\|([^\]]+)\]\s*"[^"]*"\s*.*$)");
  static const std::regex kFormatDef(R"(^BA_DEF_\s+BO_\s+"VFrameFormat"\s+ENUM\s+(.*);\s*$)");
  static const std::regex kFormat(R"(^BA_\s+"VFrameFormat"\s+BO_\s+(\d+)\s+(\d+)\s*;\s*$)");
  static const std::regex kQuoted(R"x("([^"]*)")x");

  Dbc dbc;
  std::vector<std::string> formats;
  std::istringstream in{std::string(text)};
  std::string line;
  int line_no = 0;
  std::smatch m;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (std::regex_match(line, m, kMessage)) {
      DbcMessage msg;
      const uint64_t raw_id = std::stoull(m[1]);
      if (raw_id > 0xFFFFFFFFull) return fail(line_no, "message id out of range");
      msg.extended = (raw_id & kExtendedIdFlag) != 0;
      msg.id = static_cast<uint32_t>(raw_id) & ~kExtendedIdFlag;
      if (msg.id > (msg.extended ? 0x1FFFFFFFu : 0x7FFu)) return fail(line_no, "bad message id");
      msg.name = m[2];
      msg.length = std::stoi(m[3]);
      if (msg.length < 0 || msg.length > 64) return fail(line_no, "message length above 64");
      dbc.messages.push_back(std::move(msg));
    } else if (line.find_first_not_of(" \t") != std::string::npos &&
               line.compare(line.find_first_not_of(" \t"), 4, "SG_ ") == 0) {
      if (dbc.messages.empty()) return fail(line_no, "SG_ before any BO_");
      if (!std::regex_match(line, m, kSignal)) return fail(line_no, "unreadable SG_ line");
      if (!m[2].str().empty()) return fail(line_no, "multiplexed signals are not supported");
      DbcSignal s;
      s.name = m[1];
      s.start_bit = std::stoi(m[3]);
      s.length = std::stoi(m[4]);
      s.little_endian = m[5] == "1";
      s.is_signed = m[6] == "-";
      s.factor = std::stod(m[7]);
      s.offset = std::stod(m[8]);
      s.min = std::stod(m[9]);
      s.max = std::stod(m[10]);
      if (s.length < 1 || s.length > 64) return fail(line_no, "signal length not in 1..64");
      if (s.factor == 0.0) return fail(line_no, "factor 0 in SG_ " + s.name);
      DbcMessage& msg = dbc.messages.back();
      if (!fits(s, msg.length)) return fail(line_no, "SG_ " + s.name + " lies outside its message");
      set_raw_range(s);
      msg.signals.push_back(std::move(s));
    } else if (std::regex_match(line, m, kFormatDef)) {
      const std::string list = m[1];
      for (auto it = std::sregex_iterator(list.begin(), list.end(), kQuoted);
           it != std::sregex_iterator(); ++it)
        formats.push_back((*it)[1]);
    } else if (std::regex_match(line, m, kFormat)) {
      const uint64_t raw_id = std::stoull(m[1]);
      const size_t index = std::stoul(m[2]);
      if (index >= formats.size()) return fail(line_no, "VFrameFormat value not in its BA_DEF_");
      const uint32_t id = static_cast<uint32_t>(raw_id) & ~kExtendedIdFlag;
      bool found = false;
      for (auto& msg : dbc.messages) {
        if (msg.id != id) continue;
        const std::string& f = formats[index];
        msg.fd = f.size() >= 3 && f.compare(f.size() - 3, 3, "_FD") == 0;
        found = true;
      }
      if (!found) return fail(line_no, "VFrameFormat for unknown message " + m[1].str());
    } else if (line.rfind("SIG_VALTYPE_", 0) == 0) {
      return fail(line_no, "float signals are not supported");
    }
  }
  for (size_t i = 0; i < dbc.messages.size(); ++i)
    for (size_t j = i + 1; j < dbc.messages.size(); ++j)
      if (dbc.messages[i].id == dbc.messages[j].id &&
          dbc.messages[i].extended == dbc.messages[j].extended)
        return {std::nullopt, "duplicate message id " + std::to_string(dbc.messages[i].id)};
  return {std::move(dbc), ""};
}

// std::sto* throw on numbers that do not fit; the parser runs at start-up only,
// so one catch here turns them into an error like any other.
DbcParseResult parse_dbc(std::string_view text) {
  try {
    return parse_dbc_lines(text);
  } catch (const std::exception& e) {
    return {std::nullopt, std::string("unreadable number: ") + e.what()};
  }
}

DbcParseResult load_dbc(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) return {std::nullopt, "cannot open " + path};
  std::ostringstream text;
  text << file.rdbuf();
  DbcParseResult result = parse_dbc(text.str());
  if (!result.dbc) result.error = path + ": " + result.error;
  return result;
}

int64_t dbc_raw(const DbcSignal& s, std::span<const uint8_t> data) {
  uint64_t value = 0;
  for (int i = 0; i < s.length; ++i) {
    const int b = frame_bit(s, i);
    value |= static_cast<uint64_t>((data[static_cast<size_t>(b / 8)] >> (b % 8)) & 1u) << i;
  }
  if (s.is_signed && s.length < 64 && (value >> (s.length - 1)) & 1u)
    value |= ~uint64_t{0} << s.length;
  return static_cast<int64_t>(value);
}

void dbc_put_raw(const DbcSignal& s, int64_t raw, std::span<uint8_t> data) {
  const auto value = static_cast<uint64_t>(raw);
  for (int i = 0; i < s.length; ++i) {
    const int b = frame_bit(s, i);
    auto& byte = data[static_cast<size_t>(b / 8)];
    const auto mask = static_cast<uint8_t>(1u << (b % 8));
    byte = ((value >> i) & 1u) ? static_cast<uint8_t>(byte | mask)
                               : static_cast<uint8_t>(byte & ~mask);
  }
}

int64_t dbc_raw_of(const DbcSignal& s, double physical) {
  return static_cast<int64_t>(std::llround((physical - s.offset) / s.factor));
}

}  // namespace i2x::io
