#include <iostream>

#include "i2x/io/inspect.h"

namespace {

// Every subcommand of i2x-inspect; adding one is adding its function here.
constexpr i2x::io::InspectSubcommand kInspectSubcommands[] = {
    i2x::io::add_can_subcommand,
    i2x::io::add_tscbm_subcommand,
    i2x::io::add_serial_subcommand,
};

}  // namespace

int main(int argc, char** argv) {
  return i2x::io::run_inspect(argc, argv, kInspectSubcommands, std::cout, std::cerr);
}
