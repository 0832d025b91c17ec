# The SignalSnapshot type alone, for parts that consume signal state without
# decoding it (payload encoder, runtime).
add_library(i2x_signal_types INTERFACE)
target_include_directories(i2x_signal_types INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

# Decoders and sources for every signal-controller input: DBC-described CAN
# (SocketCAN, candump replay), the serial framing, NTCIP 1202 TSCBM over UDP.
find_package(nlohmann_json CONFIG REQUIRED)  # start-up configuration only

i2x_library(i2x_io_signal
  SOURCES
    src/can_log_time_input.cc
    src/candump.cc
    src/dbc.cc
    src/serial_port.cc
    src/serial_protocol.cc
    src/signal_can_codec.cc
    src/signal_inputs.cc
    src/socketcan_source.cc
    src/tscbm.cc
    src/tscbm_mapping.cc
    src/signal_tracker.cc
  DEPS nlohmann_json::nlohmann_json
  PUBLIC_DEPS i2x_signal_types i2x_io_net)

# The DBC every test and tool reads; the decoder follows it, never a copy of it.
set(I2X_SIGNAL_DBC "${CMAKE_CURRENT_SOURCE_DIR}/../signal_controller.dbc" CACHE INTERNAL "")

function(i2x_signal_test name)
  i2x_test(${name} SOURCES src/${name}.cc DEPS i2x_io_signal LABELS unit)
  if(TARGET ${name})
    target_compile_definitions(${name} PRIVATE I2X_SIGNAL_DBC="${I2X_SIGNAL_DBC}")
    target_link_libraries(${name} PRIVATE util)  # openpty
  endif()
endfunction()

i2x_signal_test(dbc_test)
i2x_signal_test(signal_can_codec_test)
i2x_signal_test(signal_tracker_test)
i2x_signal_test(candump_test)
i2x_signal_test(socketcan_source_test)
i2x_signal_test(serial_protocol_test)
i2x_signal_test(serial_port_test)
i2x_signal_test(tscbm_test)
i2x_signal_test(signal_inputs_test)
i2x_signal_test(can_log_time_input_test)
i2x_signal_test(no_allocation_test)


add_subdirectory(fuzz)

if(I2X_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(signal_decode_bench src/signal_decode_bench.cc)
  target_link_libraries(signal_decode_bench PRIVATE i2x_io_signal benchmark::benchmark_main)
  target_compile_definitions(signal_decode_bench PRIVATE
    I2X_SIGNAL_DBC="${I2X_SIGNAL_DBC}" I2X_SHARED_DATA="${I2X_SHARED_DATA}")
  i2x_warnings(signal_decode_bench)
endif()
