# i2x-inspect: signal-controller inputs (candump log, TSCBM blob, serial
# capture) as JSON lines. The subcommands live in a library so tests drive them.
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)

i2x_library(i2x_inspect
  SOURCES src/inspect.cc
  DEPS i2x_io_signal nlohmann_json::nlohmann_json
  PUBLIC_DEPS CLI11::CLI11)
target_compile_definitions(i2x_inspect PRIVATE I2X_DEFAULT_DBC="${I2X_SIGNAL_DBC}")

add_executable(i2x-inspect src/inspect_main.cc)
target_link_libraries(i2x-inspect PRIVATE i2x_inspect)
i2x_warnings(i2x-inspect)

i2x_test(inspect_test SOURCES src/inspect_test.cc
  DEPS i2x_inspect i2x_io_signal nlohmann_json::nlohmann_json LABELS unit)
if(TARGET inspect_test)
  target_compile_definitions(inspect_test PRIVATE I2X_SIGNAL_DBC="${I2X_SIGNAL_DBC}")
endif()
