#include "i2x/payload/capture.h"

#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <vector>

#include "fragment_reader.h"

namespace i2x::payload {
namespace {

nlohmann::json signal_json(const io::SignalSnapshot& s) {
  nlohmann::json groups = nlohmann::json::array();
  for (const io::SignalGroupState& g : s.groups) {
    if (g.group_id == 0) continue;
    groups.push_back({{"group_id", g.group_id},
                      {"event_state", static_cast<int>(g.event_state)},
                      {"color", static_cast<int>(g.color)},
                      {"movement", static_cast<int>(g.movement)},
                      {"likely_end_s", g.likely_end_s},
                      {"min_end_s", g.min_end_s},
                      {"max_end_s", g.max_end_s}});
  }
  return {{"controller_stale", s.controller_stale},
          {"age_ms", s.age_ns < 0 ? -1 : s.age_ns / 1'000'000},
          {"groups", std::move(groups)}};
}

nlohmann::json agent_json(const ReceivedAgent& a) {
  nlohmann::json modes = nlohmann::json::array();
  for (int m = 0; m < a.num_modes; ++m) {
    const ReceivedMode& mode = a.modes[static_cast<size_t>(m)];
    nlohmann::json points = nlohmann::json::array();
    for (int j = 0; j < mode.num_points; ++j) {
      const Point& p = mode.points[static_cast<size_t>(j)];
      points.push_back({p.x, p.y});
    }
    nlohmann::json entry = {{"scene", mode.scene},
                            {"probability", mode.probability},
                            {"stride", mode.stride},
                            {"points", std::move(points)}};
    if (mode.curve_degree >= 0) {
      const auto d = static_cast<std::ptrdiff_t>(mode.curve_degree) + 1;
      const auto& c = mode.curve_control;
      entry["curve"] = {{"degree", mode.curve_degree},
                        {"control_x", std::vector<int64_t>(c[0].begin(), c[0].begin() + d)},
                        {"control_y", std::vector<int64_t>(c[1].begin(), c[1].begin() + d)}};
    }
    modes.push_back(std::move(entry));
  }
  return {{"track_id", a.track_id},
          {"type", static_cast<int>(a.type)},
          {"x", a.pose.position.x},
          {"y", a.pose.position.y},
          {"heading_rad", a.pose.heading_rad},
          {"speed_m_s", a.pose.speed_m_s},
          {"modes", std::move(modes)}};
}

}  // namespace

CaptureWriter::~CaptureWriter() { close(); }

bool CaptureWriter::open(const std::string& path, std::string* error) {
  close();
  file_ = std::fopen(path.c_str(), "wb");
  if (file_ == nullptr && error != nullptr) *error = path + ": " + std::strerror(errno);
  return file_ != nullptr;
}

bool CaptureWriter::write(std::span<const uint8_t> record) {
  if (file_ == nullptr) return false;
  const auto n = static_cast<uint32_t>(record.size());
  const std::array<uint8_t, 4> length{static_cast<uint8_t>(n), static_cast<uint8_t>(n >> 8),
                                      static_cast<uint8_t>(n >> 16), static_cast<uint8_t>(n >> 24)};
  return std::fwrite(length.data(), 1, length.size(), file_) == length.size() &&
         std::fwrite(record.data(), 1, record.size(), file_) == record.size();
}

void CaptureWriter::close() {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
}

std::string fragment_to_json(std::span<const uint8_t> bytes, uint64_t record_index,
                             FragmentStatus* status_out) {
  nlohmann::json j = {{"record", record_index}, {"bytes", bytes.size()}};
  const ReceiverConfig limits;
  const fb::Prediction* p = nullptr;
  const FragmentStatus status = detail::check(bytes, limits, &p);
  if (status_out != nullptr) *status_out = status;
  j["status"] = fragment_status_name(status);
  if (status != FragmentStatus::kAccepted) return j.dump();
  j["rsu_id"] = p->rsu_id();
  j["cycle"] = p->cycle();
  j["time_ms"] = p->time_ms();
  j["fragment_index"] = p->fragment_index();
  j["fragment_count"] = p->fragment_count();
  j["dt_s"] = p->dt_ms() / 1000.0;
  j["horizon_steps"] = p->horizon_steps();
  j["resolution_m"] = p->resolution_mm() / 1000.0;
  j["path_coding"] = p->path_coding() == fb::PathCoding::Curve ? "curve" : "modes";
  nlohmann::json scenes = nlohmann::json::array();
  for (const uint8_t q : *p->scene_probabilities()) scenes.push_back(q / 255.0);
  j["scene_probabilities"] = std::move(scenes);
  io::SignalSnapshot signal;
  detail::read_signal(*p, &signal);
  j["signal"] = signal_json(signal);
  nlohmann::json agents = nlohmann::json::array();
  {
    // ReceivedAgent is large; one on the heap is fine outside the cycle.
    auto agent = std::make_unique<ReceivedAgent>();
    detail::AgentCursor cursor(*p);
    detail::AgentRef ref;
    while (cursor.next(&ref)) {
      detail::read_agent(ref, *p, agent.get());
      agents.push_back(agent_json(*agent));
    }
  }
  j["agents"] = std::move(agents);
  return j.dump();
}

bool decode_capture_to_json_lines(const std::string& path, std::ostream& out, CaptureStats* stats,
                                  std::string* error) {
  CaptureStats local;
  CaptureStats& st = stats != nullptr ? *stats : local;
  st = CaptureStats{};
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (error) *error = path + ": cannot open";
    return false;
  }
  std::vector<uint8_t> record;
  for (;;) {
    std::array<uint8_t, 4> length{};
    in.read(reinterpret_cast<char*>(length.data()), length.size());
    if (in.gcount() == 0) break;
    const uint64_t index = st.records++;
    const uint32_t n = uint32_t{length[0]} | uint32_t{length[1]} << 8 | uint32_t{length[2]} << 16 |
                       uint32_t{length[3]} << 24;
    // A length beyond any datagram is corruption; reading it would swallow
    // the rest of the file into one record.
    if (in.gcount() != 4 || n > 65535) {
      st.truncated_tail = in.gcount() != 4;
      ++st.rejected;
      out << nlohmann::json{{"record", index},
                            {"status", in.gcount() != 4 ? "truncated_record" : "bad_length"},
                            {"bytes", n}}
                 .dump()
          << '\n';
      break;
    }
    record.resize(n);
    in.read(reinterpret_cast<char*>(record.data()), n);
    if (static_cast<uint32_t>(in.gcount()) != n) {
      st.truncated_tail = true;
      ++st.rejected;
      out << nlohmann::json{{"record", index}, {"status", "truncated_record"}, {"bytes", n}}.dump()
          << '\n';
      break;
    }
    FragmentStatus status = FragmentStatus::kAccepted;
    const std::string line = fragment_to_json(record, index, &status);
    ++(status == FragmentStatus::kAccepted ? st.accepted : st.rejected);
    out << line << '\n';
  }
  return true;
}

}  // namespace i2x::payload
