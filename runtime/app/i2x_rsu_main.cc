// i2x-rsu: the roadside unit's prediction service.
//
//   i2x-rsu replay --recording DIR [common options] [--realtime]
//                  [--loop N --minute-stats FILE]  (a soak: tests/soak/soak.py)
//                  [--inject-stall CYCLE:MS]      (test only: a slow model run)
//   i2x-rsu live   (--tracks-udp HOST:PORT | --tracks CSV)
//                  (--can IFACE | --serial DEV[:BAUD] | --tscbm HOST:PORT) [common options]
//   i2x-rsu live   --recording-clock --tracks CSV --can IFACE [common options]
//                  (a recording against its controller log replayed onto CAN: HIL tests)
//   common: [--board NAME | --profile FILE] [--capture FILE] [--udp HOST:PORT]
//           [--stats-json FILE] [--rsu-id N] [--quiet]
//           [--predictor model|cv] [--numeric float|fixed] [--model-card FILE] [--map FILE]
//           [--signal-heads CSV]
//
// The predictor is the committed I2XTraj-RT, generated at build time, unless
// `--predictor cv`, in float or fixed point as the board profile's [model]
// numeric says (`--numeric` overrides it); the deadline monitor still falls
// back to constant velocity for a cycle that would overrun, and counts it.
// The model needs the map JSON and the intersection's traffic-light CSV (stop
// lines, see runtime/include/i2x/runtime/signal_heads.h); replay takes both
// from the recording folder.
//
// `replay` runs a recorded scene (a V2X-Seq tracks CSV and the controller's
// candump log) through the same cycle the RSU runs live, in the log's time, at
// the recording's pace or as fast as possible. `live` ticks at the board's
// period on the monotonic clock, taking the newest perception frame and the
// signal controller's state at each tick. Options may also come from a TOML
// file (--config), one key per option under [replay] or [live].
//
// This file is the CLI; service.h/.cc what every mode shares (the board, the
// sinks, the model, the cycle, the summary); replay.cc, live.cc and
// recording_clock.cc one mode each.
#include "config_file.h"
#include "service.h"

using namespace i2x::rsu_app;

int main(int argc, char** argv) {
  CLI::App app{"i2x-rsu: infrastructure-side joint trajectory prediction for V2X"};
  app.set_config("--config", "", "TOML file with option values ([replay] or [live] section)");
  app.require_subcommand(1);

  ReplayOptions replay;
  CLI::App* r = app.add_subcommand("replay", "Run a recorded scene (tracks CSV + candump log)");
  r->add_option("--recording", replay.recording,
                "Recording folder (tracks_observed.csv or tracks.csv, can.log)");
  r->add_option("--tracks", replay.tracks, "V2X-Seq tracks CSV (overrides the recording's)");
  r->add_option("--can", replay.can_log, "Controller candump log (overrides the recording's)");
  r->add_option("--max-cycles", replay.max_cycles, "Stop after this many cycles");
  r->add_flag("--realtime", replay.realtime,
              "Pace cycles at the board's period (default: as fast as possible)");
  r->add_option("--dump-inputs", replay.dump_inputs,
                "Debug: write the model's input and output tensors of --dump-cycles to DIR");
  r->add_option("--dump-cycles", replay.dump_cycles, "Cycles (0-based) to dump, e.g. 50,150,300")
      ->delimiter(',');
  r->add_option("--loop", replay.loop,
                "Soak: replay the recording N times back to back (time, ids and cycles go on)")
      ->check(CLI::Range(1, 100000));
  r->add_option("--minute-stats", replay.minute_stats,
                "Soak: one JSON line per recorded minute (latency quantiles, RSS, counters)");
  add_common_options(r, &replay.common);
  r->add_option("--inject-stall", replay.common.inject_stalls,
                "Test only: the model's run of cycle CYCLE (0-based) takes MS ms longer, "
                "CYCLE:MS (repeatable)");

  LiveOptions live;
  CLI::App* l = app.add_subcommand("live", "Run at the board's period on live inputs");
  l->add_option("--tracks-udp", live.tracks_udp, "Listen for the track feed on HOST:PORT");
  l->add_option("--tracks", live.tracks_csv, "Play a tracks CSV, one frame per period");
  l->add_option("--can", live.can, "Controller on this SocketCAN interface (e.g. can0)");
  l->add_option("--serial", live.serial, "Controller on this serial line, DEV[:BAUD]");
  l->add_option("--tscbm", live.tscbm, "Listen for NTCIP 1202 TSCBM SPaT on HOST:PORT");
  l->add_option("--tscbm-mapping", live.tscbm_mapping, "JSON phase-to-signal-group mapping");
  l->add_option("--duration", live.duration_s,
                "Stop after this many seconds (default: until a signal)");
  l->add_flag("--recording-clock", live.recording_clock,
              "With --tracks CSV and --can: the first CAN frame starts the CSV's clock; cycles "
              "on its timestamps, frames at their receive times (equals replay of what arrived)");
  add_common_options(l, &live.common);

  // Strict before CLI11 reads it: unknown keys and syntax errors stop here.
  if (const std::string config = config_path_of(argc, argv); !config.empty()) {
    std::string error;
    if (!check_config_file(config, app, &error)) {
      log_event("error", "--config " + error);
      return 2;
    }
  }
  CLI11_PARSE(app, argc, argv);
  if (r->parsed()) return run_replay(replay);
  if (l->parsed()) return run_live(live);
  return 2;
}
