#include "config_file.h"

#include <cstring>

#define TOML_HEADER_ONLY 1
#define TOML_EXCEPTIONS 0
#include <toml++/toml.h>

namespace i2x::rsu_app {

std::string config_path_of(int argc, char** argv) {
  std::string path;
  for (int i = 1; i < argc; ++i) {
    const char* arg = argv[i];
    if (std::strcmp(arg, "--config") == 0 && i + 1 < argc) path = argv[++i];
    if (std::strncmp(arg, "--config=", 9) == 0) path = arg + 9;
  }
  return path;
}

namespace {

std::string at(const std::string& path, const toml::source_region& where) {
  return path + ":" + std::to_string(where.begin.line) + ": ";
}

bool check_section(const std::string& path, const std::string& name, const toml::table& section,
                   CLI::App& mode, std::string* error) {
  for (const auto& [key, value] : section) {
    const std::string k(key.str());
    // CLI11 matches a key to the option of that long name.
    const CLI::Option* option = mode.get_option_no_throw("--" + k);
    if (!option || k == "help") {
      *error = at(path, key.source()) + "unknown key '" + k + "' in [" + name + "]";
      return false;
    }
    if (value.is_table() || value.is_array_of_tables()) {
      *error = at(path, key.source()) + "key '" + k + "' in [" + name + "] must be a value";
      return false;
    }
  }
  return true;
}

}  // namespace

bool check_config_file(const std::string& path, CLI::App& app, std::string* error) {
  toml::parse_result parsed = toml::parse_file(path);
  if (!parsed) {
    const toml::parse_error& e = parsed.error();
    *error = at(path, e.source()) + std::string(e.description());
    return false;
  }
  for (const auto& [key, value] : parsed.table()) {
    const std::string name(key.str());
    CLI::App* mode = nullptr;
    for (CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
      if (sub->get_name() == name) mode = sub;
    }
    if (!mode || !value.is_table()) {
      *error = at(path, key.source()) + "unknown key '" + name +
               "': options go under [replay] or [live]";
      return false;
    }
    if (!check_section(path, name, *value.as_table(), *mode, error)) return false;
  }
  return true;
}

}  // namespace i2x::rsu_app
