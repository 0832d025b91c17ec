# V2X prediction payloads: the FlatBuffers schema, the encoder + fragmenter
# (RSU), the verifying receiver + reassembly (vehicle), UDP and capture files.

# The host's flatc generates the headers, also for cross builds.
find_program(I2X_FLATC flatc REQUIRED)
set(generated_dir "${CMAKE_CURRENT_BINARY_DIR}/generated")
add_custom_command(
  OUTPUT "${generated_dir}/prediction_generated.h"
  COMMAND "${I2X_FLATC}" --cpp --gen-mutable --scoped-enums -o "${generated_dir}"
          "${CMAKE_CURRENT_SOURCE_DIR}/prediction.fbs"
  DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/prediction.fbs"
  COMMENT "flatc prediction.fbs")
add_custom_target(i2x_payload_schema DEPENDS "${generated_dir}/prediction_generated.h")

find_package(nlohmann_json REQUIRED)
i2x_library(i2x_io_payload
  SOURCES src/prediction_encoder.cc src/prediction_receiver.cc src/capture.cc src/curve_coding.cc
          src/curve_fit.cc
  DEPS nlohmann_json::nlohmann_json
  PUBLIC_DEPS i2x_signal_types)
# The Curve fit's rounding steps are written out (curve_fit.h): no contraction.
# No FP exception traps either (values unchanged), so GCC vectorises its floor().
set_source_files_properties(src/curve_fit.cc PROPERTIES COMPILE_OPTIONS
                            "-ffp-contract=off;-fno-trapping-math")
add_dependencies(i2x_io_payload i2x_payload_schema)
# Tests and the fuzz target build broken buffers with the generated API.
target_include_directories(i2x_io_payload PUBLIC
  $<BUILD_INTERFACE:${generated_dir}> $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>)

add_executable(i2x-payload-listen src/payload_listen_main.cc)
find_package(CLI11 REQUIRED)
target_link_libraries(i2x-payload-listen PRIVATE i2x_io_payload i2x_io_net CLI11::CLI11)
i2x_warnings(i2x-payload-listen)

i2x_test(payload_test
  SOURCES src/prediction_encoder_test.cc src/prediction_receiver_test.cc src/loopback_cycle_test.cc
          src/capture_test.cc src/real_motion_test.cc src/curve_coding_test.cc src/test_frames.cc
  DEPS i2x_io_payload i2x_io_net i2x_udp_receive LABELS unit)
# Counts heap allocations by replacing the global allocation functions: its own binary.
i2x_test(payload_alloc_test SOURCES src/encoder_alloc_test.cc src/test_frames.cc
  DEPS i2x_io_payload i2x_allocation_counter LABELS unit)

i2x_fuzz_target(payload_receiver_fuzz SOURCES src/payload_receiver_fuzz.cc DEPS i2x_io_payload
  SECONDS 30)

# Model outputs in the golden-file layout as encoder input (tests, tool, bench).
i2x_library(i2x_payload_golden SOURCES src/golden_predictions.cc
  DEPS nlohmann_json::nlohmann_json PUBLIC_DEPS i2x_io_payload i2x_golden_tensors)

# The payload on the committed model's golden outputs: bytes per agent, error.
i2x_test(payload_model_output_test SOURCES src/model_output_test.cc
  DEPS i2x_payload_golden LABELS golden)

# The rate-distortion table of io/payload/README.md (bytes per agent, error).
add_executable(payload-rate-distortion src/rate_distortion_main.cc)
target_link_libraries(payload-rate-distortion PRIVATE i2x_payload_golden CLI11::CLI11)
i2x_warnings(payload-rate-distortion)
