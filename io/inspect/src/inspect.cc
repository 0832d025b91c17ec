#include "i2x/io/inspect.h"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <vector>

#include "i2x/io/candump.h"
#include "i2x/io/serial_protocol.h"
#include "i2x/io/signal_can_codec.h"
#include "i2x/io/socketcan_source.h"
#include "i2x/io/tscbm.h"

namespace i2x::io {
namespace {

using nlohmann::json;

// Names as the DBC's VAL_ tables and the V2X-Seq CSV spell them.
const char* event_state_name(EventState s) {
  static constexpr const char* kNames[] = {"unavailable",
                                           "dark",
                                           "stop-then-proceed",
                                           "stop-and-remain",
                                           "pre-movement",
                                           "permissive-movement-allowed",
                                           "protected-movement-allowed",
                                           "permissive-clearance",
                                           "protected-clearance",
                                           "caution-conflicting-traffic"};
  const auto i = static_cast<size_t>(s);
  return i < std::size(kNames) ? kNames[i] : "invalid";
}

const char* color_name(SignalColor c) {
  switch (c) {
    case SignalColor::kRed:
      return "RED";
    case SignalColor::kYellow:
      return "YELLOW";
    case SignalColor::kGreen:
      return "GREEN";
    case SignalColor::kUnknown:
      break;
  }
  return "UNKNOWN";
}

const char* movement_name(Movement m) {
  static constexpr const char* kNames[] = {"unknown", "straight",   "left",   "right",
                                           "uturn",   "pedestrian", "bicycle"};
  const auto i = static_cast<size_t>(m);
  return i < std::size(kNames) ? kNames[i] : "invalid";
}

json seconds_or_null(float s) { return s < 0.0f ? json(nullptr) : json(s); }

json group_json(const SignalGroupState& g) {
  return {{"group", g.group_id},
          {"event_state", event_state_name(g.event_state)},
          {"color", color_name(g.color)},
          {"movement", movement_name(g.movement)},
          {"likely_end_s", seconds_or_null(g.likely_end_s)},
          {"min_end_s", seconds_or_null(g.min_end_s)},
          {"max_end_s", seconds_or_null(g.max_end_s)}};
}

void line(std::ostream& out, const json& j) { out << j.dump() << '\n'; }

bool read_file(const std::string& path, std::vector<uint8_t>* bytes, std::ostream& err) {
  std::ifstream file(path, std::ios::binary);
  if (!file) {
    err << "cannot open " << path << '\n';
    return false;
  }
  bytes->assign(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
  return true;
}

std::optional<SignalCanCodec> codec_from(const std::string& dbc_path, std::ostream& err) {
  DbcParseResult dbc = load_dbc(dbc_path);
  if (!dbc.dbc) {
    err << dbc.error << '\n';
    return std::nullopt;
  }
  std::string error;
  auto codec = SignalCanCodec::create(*dbc.dbc, &error);
  if (!codec) err << dbc_path << ": " << error << '\n';
  return codec;
}

// The DBC beside the sources, so `i2x-inspect can log` works from a checkout.
std::string default_dbc() { return I2X_DEFAULT_DBC; }

}  // namespace

json frame_json(const CanFrame& frame, const CanDecodeResult& result) {
  json j = {
      {"t", static_cast<double>(frame.timestamp_ns) * 1e-9}, {"id", frame.id}, {"fd", frame.fd}};
  if (result.has_heartbeat)
    j["heartbeat"] = {{"alive_counter", result.heartbeat.alive_counter},
                      {"controller_mode", result.heartbeat.controller_mode},
                      {"num_groups", result.heartbeat.num_groups},
                      {"cycle_time_s", seconds_or_null(result.heartbeat.cycle_time_s)}};
  if (result.group_count > 0) {
    json groups = json::array();
    for (int i = 0; i < result.group_count; ++i)
      groups.push_back(group_json(result.groups[static_cast<size_t>(i)]));
    j["groups"] = groups;
  }
  if (result.rejected > 0) {
    j["error"] = to_string(result.first_error);
    j["rejected"] = result.rejected;
  }
  return j;
}

json can_errors_json(const SignalCanCodec& codec) {
  json errors = json::object();
  for (size_t i = 0; i < static_cast<size_t>(CanError::kCount); ++i)
    if (codec.count(static_cast<CanError>(i)) > 0)
      errors[to_string(static_cast<CanError>(i))] = codec.count(static_cast<CanError>(i));
  return errors;
}

bool inspect_socketcan(const std::string& interface, int max_frames, int idle_timeout_ms,
                       const std::string& dbc_path, std::ostream& out, std::ostream& err) {
  auto codec = codec_from(dbc_path, err);
  if (!codec) return false;
  SocketCanConfig config;
  config.interface = interface;
  const auto ids = codec->ids();
  config.ids.assign(ids.begin(), ids.end());
  std::string error;
  auto source = SocketCanSource::open(config, &error);
  if (!source) {
    err << error << '\n';
    return false;
  }
  CanFrame frame;
  CanDecodeResult result;
  int frames = 0;
  while (max_frames <= 0 || frames < max_frames) {
    const ReadStatus status = source->read(&frame);
    if (status == ReadStatus::kFailed) {
      err << interface << ": receive failed: " << std::strerror(source->last_errno()) << '\n';
      break;
    }
    if (status != ReadStatus::kFrame) {
      if (!source->wait_readable(idle_timeout_ms)) break;  // the bus went quiet
      continue;
    }
    ++frames;
    codec->decode(frame, frame.timestamp_ns, &result);
    line(out, frame_json(frame, result));
  }
  json errors = can_errors_json(*codec);
  for (size_t i = 0; i < static_cast<size_t>(SocketCanError::kCount); ++i)
    if (source->count(static_cast<SocketCanError>(i)) > 0)
      errors[std::string("socket_") + to_string(static_cast<SocketCanError>(i))] =
          source->count(static_cast<SocketCanError>(i));
  line(out, {{"summary",
              {{"frames", frames}, {"accepted", codec->accepted_frames()}, {"errors", errors}}}});
  return true;
}

bool inspect_candump(const std::string& log_path, const std::string& dbc_path, std::ostream& out,
                     std::ostream& err) {
  auto codec = codec_from(dbc_path, err);
  if (!codec) return false;
  std::string error;
  auto replay = CandumpReplaySource::open(log_path, ReplayPacing::kAsFastAsPossible, &error);
  if (!replay) {
    err << error << '\n';
    return false;
  }
  CanFrame frame;
  CanDecodeResult result;
  std::array<uint64_t, static_cast<size_t>(CandumpError::kCount)> reported{};
  auto report_bad_lines = [&] {
    for (size_t i = 0; i < reported.size(); ++i) {
      const auto cause = static_cast<CandumpError>(i);
      for (; reported[i] < replay->count(cause); ++reported[i])
        line(out, {{"error", std::string("candump_") + to_string(cause)}});
    }
  };
  while (replay->read(&frame) == ReadStatus::kFrame) {
    const uint64_t frame_line = replay->line_number();
    // Lines skipped on the way to this frame lie before it; report them first.
    report_bad_lines();
    codec->decode(frame, frame.timestamp_ns, &result);
    json j = frame_json(frame, result);
    j["line"] = frame_line;
    line(out, j);
  }
  report_bad_lines();
  json errors = can_errors_json(*codec);
  for (size_t i = 0; i < static_cast<size_t>(CandumpError::kCount); ++i)
    if (replay->count(static_cast<CandumpError>(i)) > 0)
      errors[std::string("candump_") + to_string(static_cast<CandumpError>(i))] =
          replay->count(static_cast<CandumpError>(i));
  line(out, {{"summary",
              {{"frames", replay->frames()},
               {"accepted", codec->accepted_frames()},
               {"errors", errors}}}});
  return true;
}

// With a site mapping: one line per signal group, as the runtime will see it.
bool tscbm_groups(const TscbmMessage& message, const std::string& mapping_path, json errors,
                  std::ostream& out, std::ostream& err) {
  std::vector<TscbmMapping> mapping;
  std::string error;
  if (!load_tscbm_mapping(mapping_path, &mapping, &error)) {
    err << error << '\n';
    return false;
  }
  for (const TscbmMapping& m : mapping) {
    auto decoder = TscbmDecoder::create(std::span(&m, 1), &error);
    std::array<SignalGroupState, 1> state{};
    json j = {{"phase", m.number}};
    if (decoder->decode(message, 0, state) == 1) {
      j.update(group_json(state[0]));
    } else {
      j["group"] = m.group_id;
      for (size_t e = 0; e < static_cast<size_t>(TscbmError::kCount); ++e) {
        // The time of day is the message's, counted once above; not this phase's cause.
        if (decoder->count(static_cast<TscbmError>(e)) == 0 ||
            static_cast<TscbmError>(e) == TscbmError::kBadTimeOfDay)
          continue;
        const char* cause = to_string(static_cast<TscbmError>(e));
        j["error"] = cause;
        errors[cause] = errors.value(cause, 0) + 1;
      }
    }
    line(out, j);
  }
  line(out, {{"summary", {{"messages", 1}, {"errors", errors}}}});
  return true;
}

json phase_times_json(const SignalGroupState& g) {
  return {{"color", color_name(g.color)},
          {"event_state", event_state_name(g.event_state)},
          {"min_end_s", seconds_or_null(g.min_end_s)},
          {"max_end_s", seconds_or_null(g.max_end_s)}};
}

bool inspect_tscbm(const std::string& blob_path, const std::string& mapping_path, std::ostream& out,
                   std::ostream& err) {
  std::vector<uint8_t> bytes;
  if (!read_file(blob_path, &bytes, err)) return false;
  TscbmMessage message;
  TscbmError error{};
  if (!parse_tscbm(bytes, &message, &error)) {
    line(out, {{"bytes", bytes.size()}, {"error", to_string(error)}});
    line(out, {{"summary", {{"messages", 0}, {"errors", {{to_string(error), 1}}}}}});
    return true;
  }
  char time[16];
  std::snprintf(time, sizeof time, "%02u:%02u:%02u.%03u", message.hour, message.minute,
                message.second, static_cast<unsigned>(message.millisecond % 1000));
  json header = {{"bytes", bytes.size()},
                 {"sequence", message.sequence},
                 {"intersection_status", message.intersection_status},
                 {"timebase_action", message.timebase_action},
                 {"discontinuous_change", message.discontinuous_change},
                 {"time", time}};
  json errors = json::object();
  if (!message.time_of_day_valid) {
    header["time_error"] = to_string(TscbmError::kBadTimeOfDay);
    errors[to_string(TscbmError::kBadTimeOfDay)] = 1;
  }
  if (message.has_pedestrian_fields) {
    header["pedestrian_calls"] = message.pedestrian_calls;
    header["pedestrian_detects"] = message.pedestrian_detects;
  }
  line(out, {{"message", header}});
  if (!mapping_path.empty()) return tscbm_groups(message, mapping_path, errors, out, err);
  // One single-phase decoder per output, so a rejected phase is named with its cause.
  constexpr std::pair<TscbmOutput, const char*> kOutputs[] = {
      {TscbmOutput::kVehiclePhase, "vehicle"},
      {TscbmOutput::kPedestrianPhase, "pedestrian"},
      {TscbmOutput::kOverlap, "overlap"}};
  for (uint8_t phase = 1; phase <= kTscbmPhases; ++phase) {
    json j = {{"phase", phase}};
    for (const auto& [output, name] : kOutputs) {
      const TscbmMapping mapping{phase, phase, output, Movement::kUnknown, false};
      std::string create_error;
      auto decoder = TscbmDecoder::create(std::span(&mapping, 1), &create_error);
      std::array<SignalGroupState, 1> state{};
      if (decoder->decode(message, 0, state) == 1) {
        j[name] = phase_times_json(state[0]);
        continue;
      }
      for (size_t e = 0; e < static_cast<size_t>(TscbmError::kCount); ++e) {
        // The time of day is the message's, counted once above; not this phase's cause.
        if (decoder->count(static_cast<TscbmError>(e)) == 0 ||
            static_cast<TscbmError>(e) == TscbmError::kBadTimeOfDay)
          continue;
        const char* cause = to_string(static_cast<TscbmError>(e));
        j[name] = {{"error", cause}};
        errors[cause] = errors.value(cause, 0) + 1;
      }
    }
    line(out, j);
  }
  line(out, {{"summary", {{"messages", 1}, {"errors", errors}}}});
  return true;
}

bool inspect_serial(const std::string& capture_path, const std::string& dbc_path, std::ostream& out,
                    std::ostream& err) {
  auto codec = codec_from(dbc_path, err);
  if (!codec) return false;
  std::vector<uint8_t> bytes;
  if (!read_file(capture_path, &bytes, err)) return false;
  SerialFramer framer;
  std::array<SignalGroupState, kMaxSignalGroups> groups{};
  uint64_t groups_accepted = 0;
  auto on_frame = [&](uint8_t sequence, std::span<const uint8_t> payload) {
    const uint64_t bad_before =
        framer.count(SerialError::kBadRecord) + framer.count(SerialError::kBadPayload);
    const int n = decode_serial_payload(*codec, payload, 0, groups, &framer);
    groups_accepted += static_cast<uint64_t>(n);
    json list = json::array();
    for (int i = 0; i < n; ++i) list.push_back(group_json(groups[static_cast<size_t>(i)]));
    json j = {{"sequence", sequence}, {"bytes", payload.size()}, {"groups", list}};
    const uint64_t bad =
        framer.count(SerialError::kBadRecord) + framer.count(SerialError::kBadPayload) - bad_before;
    if (bad > 0) j["rejected"] = bad;
    line(out, j);
  };
  framer.feed(bytes, on_frame);
  framer.flush(on_frame);
  json errors = json::object();
  for (size_t i = 0; i < static_cast<size_t>(SerialError::kCount); ++i)
    if (framer.count(static_cast<SerialError>(i)) > 0)
      errors[to_string(static_cast<SerialError>(i))] = framer.count(static_cast<SerialError>(i));
  line(out, {{"summary",
              {{"bytes", bytes.size()},
               {"frames", framer.frames()},
               {"groups", groups_accepted},
               {"errors", errors}}}});
  return true;
}

void add_can_subcommand(CLI::App& app, InspectContext& context) {
  auto* sub = app.add_subcommand("can", "Decode a candump log (-l/-L format) with the DBC");
  struct Options {
    std::string log, interface, dbc = default_dbc();
    int count = 0, idle_timeout_ms = 1000;
  };
  auto o = std::make_shared<Options>();
  auto* log = sub->add_option("log", o->log, "candump log file")->check(CLI::ExistingFile);
  auto* live = sub->add_option("--interface", o->interface,
                               "read a SocketCAN interface live instead (e.g. can0, vcan0)");
  log->excludes(live);
  sub->add_option("--count", o->count, "live: stop after this many frames (0 = no limit)");
  sub->add_option("--idle-timeout-ms", o->idle_timeout_ms, "live: stop when the bus is quiet")
      ->capture_default_str();
  sub->add_option("--dbc", o->dbc, "DBC describing the controller frames")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  sub->callback([&context, o] {
    if (o->log.empty() == o->interface.empty()) {
      *context.err << "can: give a candump log or --interface\n";
      context.status = 1;
      return;
    }
    const bool ok = o->log.empty() ? inspect_socketcan(o->interface, o->count, o->idle_timeout_ms,
                                                       o->dbc, *context.out, *context.err)
                                   : inspect_candump(o->log, o->dbc, *context.out, *context.err);
    context.status = ok ? 0 : 1;
  });
}

void add_tscbm_subcommand(CLI::App& app, InspectContext& context) {
  auto* sub = app.add_subcommand("tscbm", "Decode an NTCIP 1202 TSCBM SPaT blob, per phase");
  auto blob = std::make_shared<std::string>();
  auto mapping = std::make_shared<std::string>();
  sub->add_option("blob", *blob, "file holding one 241- or 245-byte message")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--mapping", *mapping,
                  "site phase-to-group mapping (JSON); then one line per signal group")
      ->check(CLI::ExistingFile);
  sub->callback([&context, blob, mapping] {
    context.status = inspect_tscbm(*blob, *mapping, *context.out, *context.err) ? 0 : 1;
  });
}

void add_serial_subcommand(CLI::App& app, InspectContext& context) {
  auto* sub = app.add_subcommand("serial", "Decode a raw serial capture of the framed protocol");
  auto capture = std::make_shared<std::string>();
  auto dbc = std::make_shared<std::string>(default_dbc());
  sub->add_option("capture", *capture, "bytes as read from the line")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_option("--dbc", *dbc, "DBC whose SG_STATE layout the records use")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  sub->callback([&context, capture, dbc] {
    context.status = inspect_serial(*capture, *dbc, *context.out, *context.err) ? 0 : 1;
  });
}

int run_inspect(int argc, const char* const* argv, std::span<const InspectSubcommand> subcommands,
                std::ostream& out, std::ostream& err) {
  CLI::App app{"i2x-inspect: signal-controller inputs as JSON lines"};
  app.require_subcommand(1);
  InspectContext context{&out, &err, 0};
  for (InspectSubcommand add : subcommands) add(app, context);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e, out, err);
  }
  return context.status;
}

}  // namespace i2x::io
