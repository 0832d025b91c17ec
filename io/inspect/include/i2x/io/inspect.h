// i2x-inspect: decodes what a site's signal controller sends (candump log,
// TSCBM blob, serial capture) into JSON lines for integrators. Each subcommand
// is one function that adds itself to the CLI11 app; main() lists them.
#pragma once

#include <CLI/CLI.hpp>
#include <iosfwd>
#include <span>
#include <string>

namespace i2x::io {

// What every subcommand shares: where JSON lines go, where errors go, and
// the exit status its callback sets (0 = input decoded, even with bad items
// counted; 1 = could not run, e.g. missing file).
struct InspectContext {
  std::ostream* out = nullptr;
  std::ostream* err = nullptr;
  int status = 0;
};

// Adds one subcommand (options and callback) to `app`. To add a subcommand,
// write one of these and list it in kInspectSubcommands (inspect_main.cc).
using InspectSubcommand = void (*)(CLI::App& app, InspectContext& context);

void add_can_subcommand(CLI::App& app, InspectContext& context);
void add_tscbm_subcommand(CLI::App& app, InspectContext& context);
void add_serial_subcommand(CLI::App& app, InspectContext& context);

// Runs the CLI over argv with the given subcommands; returns the exit status.
int run_inspect(int argc, const char* const* argv, std::span<const InspectSubcommand> subcommands,
                std::ostream& out, std::ostream& err);

// The decoders behind the subcommands, for tests and other tools. Each writes
// JSON lines and ends with one {"summary": ...} line; returns false (with a
// message on err) only when the input cannot be read at all.
bool inspect_candump(const std::string& log_path, const std::string& dbc_path, std::ostream& out,
                     std::ostream& err);
bool inspect_tscbm(const std::string& blob_path, std::ostream& out, std::ostream& err);
bool inspect_serial(const std::string& capture_path, const std::string& dbc_path, std::ostream& out,
                    std::ostream& err);

}  // namespace i2x::io
