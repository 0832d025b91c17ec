// What every i2x-rsu mode shares (i2x_rsu_main.cc has the CLI, replay.cc,
// live.cc and recording_clock.cc one mode each): the common options, the
// board, the payload sinks, the model, the cycle and the end-of-run summary.
// Internal to the executable.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "i2x/io/can_log_time_input.h"
#include "i2x/io/dbc.h"
#include "i2x/io/immediate_forward.h"
#include "i2x/io/signal_snapshot.h"
#include "i2x/io/udp_socket.h"
#include "i2x/payload/capture.h"
#include "i2x/runtime/board_profile.h"
#include "i2x/runtime/model_predictor.h"
#include "i2x/runtime/rsu_cycle.h"
#include "i2x/runtime/scene_builder.h"
#include "i2x/runtime/signal_heads.h"
#include "i2x/runtime/slowed_predictor.h"
#include "i2x/tracks/tracks_csv.h"
#ifdef I2X_HAVE_I2XTRAJ_RT
#include "i2xtraj_rt_sizes.h"
#endif
#ifdef I2X_HAVE_I2XTRAJ_RT_FIXED
#include "i2xtraj_rt_fixed_sizes.h"
#endif

namespace i2x::rsu_app {

// SIGINT and SIGTERM end the run after the current cycle.
void install_stop_handlers();
bool stop_requested();

// "i2x-rsu: <what>: <detail>" on stderr.
void log_event(const char* what, const std::string& detail);

bool split_host_port(const std::string& text, std::string* host, uint16_t* port);

struct CommonOptions {
  std::string board = "host-x86_64";
  std::string profile;
  std::string dbc;
  std::string capture;
  std::string udp;
  std::string radio;  // HOST[:PORT] of a roadside radio taking RSU 4.1 immediate-forward messages
  std::string stats_json;
  bool quiet = false;
  uint32_t rsu_id = 1;
  std::string payload_coding;     // empty: the board profile's [v2x] coding
  int payload_resolution_mm = 0;  // 0: the board profile's [v2x] resolution_mm
  std::string predictor = "model";
  std::string numeric;  // "float" or "fixed"; empty: the board profile's [model] numeric
  int deadline_ms = 0;  // 0: the board profile's
  std::string model_card;
  std::string map;
  std::string signal_heads;
  // Test only (replay): stall the model's run of these cycles, "CYCLE:MS".
  std::vector<std::string> inject_stalls;
  std::string http;  // HOST:PORT of the HTTP endpoint (service_http.cc)
  bool http_hold = false;
};

void add_common_options(CLI::App* app, CommonOptions* o);
void add_http_options(CLI::App* app, CommonOptions* o);  // service_http.cc

struct ReplayOptions {
  CommonOptions common;
  std::string recording, tracks, can_log;
  bool realtime = false;
  int max_cycles = 0;
  std::string dump_inputs;
  std::vector<size_t> dump_cycles;
  // Soak: the recording this many times back to back (recorded time, track ids
  // and payload cycles go on), and one JSON line per recorded minute.
  int loop = 1;
  std::string minute_stats;
};

struct LiveOptions {
  CommonOptions common;
  std::string tracks_udp, tracks_csv, can, serial, tscbm, tscbm_mapping;
  double duration_s = 0.0;
  bool recording_clock = false;
};

// The modes; each returns the process's exit code.
int run_replay(const ReplayOptions& o);              // replay.cc
int run_live(const LiveOptions& o);                  // live.cc
int run_live_recording_clock(const LiveOptions& o);  // recording_clock.cc

// The controller's DBC (--dbc, default io/signal_controller.dbc) as a codec.
std::optional<io::SignalCanCodec> load_codec(const std::string& dbc_option, std::string* error);

// One count of the signal input: its key under --stats-json's inputs.signal
// and the words after it on the summary's "signal" line.
struct SignalCount {
  const char* key;
  const char* words;
  uint64_t n;
};
using SignalCounts = std::vector<SignalCount>;
// A CAN feed's counts (replay, live on the recording clock).
SignalCounts can_feed_signal_counts(const io::CanFeedCounters& c);

#ifdef I2X_HAVE_I2XTRAJ_RT
// The committed model at every generated size (models/), one weights blob:
// each cycle runs the smallest that holds the agents present.
using ModelPredictor = models::WithI2xTrajRtSizes<runtime::GeneratedModelPredictor>;
#endif
#ifdef I2X_HAVE_I2XTRAJ_RT_FIXED
// The same model in fixed point (issue 19), at the same sizes.
using FixedModelPredictor = models::WithI2xTrajRtFixedSizes<runtime::GeneratedModelPredictor>;
#endif

const char* numeric_name(runtime::NumericPath numeric);  // "float" or "fixed"

// The model this process runs: the float or the fixed-point predictor,
// whichever the numeric path selected; the other is never constructed, so
// its arena (scratch workspace and persistent part) is never allocated.
struct ActiveModel {
  runtime::Predictor* predictor = nullptr;  // null: no model (--predictor cv)
  runtime::ModelPredictorCore* core = nullptr;
  const runtime::SignalHeadStates* heads = nullptr;
  runtime::NumericPath numeric = runtime::NumericPath::kFloat;
  size_t scratch_bytes = 0;     // its workspace, allocated once at start-up
  size_t persistent_bytes = 0;  // its generated objects' init() results
};

// What the radio hand-off did with the fragments it was given.
struct RadioCounters {
  uint64_t sent = 0;
  uint64_t refused = 0;  // the message would exceed what the radio takes: never sent
  uint64_t send_failed = 0;
};

// Fans each fragment out to the capture file, the UDP socket and the roadside
// radio (as an immediate-forward message), when set.
class FragmentSinks : public runtime::PayloadSink {
 public:
  payload::CaptureWriter capture;
  io::UdpSocket udp;
  io::UdpSocket radio;
  io::ImmediateForwardWriter radio_message;
  RadioCounters radio_counters;
  bool use_capture = false;
  bool use_udp = false;
  bool use_radio = false;
  bool send(std::span<const uint8_t> fragment) override;

 private:
  bool send_to_radio(std::span<const uint8_t> fragment);
};

// The board profile's [radio] section as the immediate-forward configuration.
io::ImmediateForwardConfig radio_config(const runtime::RadioProfile& profile);

class HttpView;
struct ViewFrame;

// What every mode shares: the board, the sinks, the cycle, the summary.
class Service {
 public:
  Service();
  ~Service();
  // False (the error logged) when an option or a file is wrong.
  bool setup(const CommonOptions& o);
  // The model's last frame and outputs, for --dump-inputs.
  bool dump_inputs(const std::filesystem::path& dir, size_t cycle_index);
  // One log line when the controller goes silent or comes back.
  void note_signal(const io::SignalSnapshot& s);
  // The progress line, and a log line when the deadline monitor stepped.
  void progress(size_t i, size_t total, const runtime::CycleResult& r);
  // Before cycle i runs (stall injection keys on it).
  void begin_cycle(size_t i) {
    if (slowed_) slowed_->set_cycle(i);
  }
  // Cycle i of a recording: the controller log read up to the frame's time,
  // the signal snapshot then, the cycle, the progress line.
  runtime::CycleResult run_recorded(io::CanLogTimeInput& signals, const tracks::TrackFrame& frame,
                                    int64_t time_ns, size_t i, size_t total,
                                    io::SignalSnapshot* snapshot);
  // Prints the summary and writes --stats-json; `inputs` describes the
  // inputs, `signal` counts the signal input. Returns the exit code.
  int finish(nlohmann::json inputs, const SignalCounts& signal);

  // --http (service_http.cc): publish() gives the endpoint this cycle's
  // numbers (no heap, no lock); after finish(), hold_http() tells it the run
  // has ended and, with --http-hold, serves on until SIGINT/SIGTERM.
  void publish(const runtime::CycleResult& r, const io::SignalSnapshot& s);
  int hold_http(int exit_code);
  std::unique_ptr<HttpView> http;  // null without --http

  runtime::BoardProfile board;
  runtime::ModelCard card;
  runtime::SignalHeadTable head_table;
  ActiveModel model;
  // The numeric path of the model: --numeric, else the board profile's.
  runtime::NumericPath numeric = runtime::NumericPath::kFloat;
  std::unique_ptr<runtime::RsuCycle> cycle;

 private:
  bool setup_model(const CommonOptions& o, runtime::RsuCycleConfig* config,
                   runtime::Predictor** predictor);
  template <class P>
  bool start_model(const runtime::SceneMap& map, runtime::ModelPredictorParts<P>* parts);
  nlohmann::json model_json() const;
  bool setup_radio(const std::string& where);
  void note_deadline(size_t i, const runtime::CycleResult& r);
  uint64_t declined_no_agents() const;
  bool fail(const std::string& error);
  bool start_http(const CommonOptions& o);
  void publish_agents(ViewFrame* f);
  void publish_heads(const io::SignalSnapshot& s, ViewFrame* f);
  void publish_counters(ViewFrame* f);

#ifdef I2X_HAVE_I2XTRAJ_RT
  runtime::ModelPredictorParts<ModelPredictor> float_model_;
#endif
#ifdef I2X_HAVE_I2XTRAJ_RT_FIXED
  runtime::ModelPredictorParts<FixedModelPredictor> fixed_model_;
#endif
  FragmentSinks sinks_;
  std::unique_ptr<runtime::SlowedPredictor> slowed_;
  bool quiet_ = false, tty_ = false, was_stale_ = true;
  std::string stats_json_;
  bool http_hold_ = false;
  std::vector<runtime::TrackStep> history_scratch_;
};

}  // namespace i2x::rsu_app
