// i2x-rsu --config FILE: read strictly. CLI11 alone ignores keys it does not
// know and reads a file with a syntax error or binary bytes as empty; a
// misspelt option in a deployment's config file must stop the service at
// start-up instead, naming the file, the line and the key.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace i2x::rsu_app {

// The value of --config in argv (either form), or "" when none is given.
std::string config_path_of(int argc, char** argv);

// Parses `path` as TOML and checks that every key is an option of the mode
// its section names ([replay] or [live], the subcommands of `app`). False with
// "FILE:LINE: ..." in `error`.
bool check_config_file(const std::string& path, CLI::App& app, std::string* error);

}  // namespace i2x::rsu_app
