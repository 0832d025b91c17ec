# Agent tracks in: V2X-Seq-schema CSV replay and the UDP track feed (tracks.fbs).

find_program(I2X_FLATC flatc REQUIRED)
set(generated_dir "${CMAKE_CURRENT_BINARY_DIR}/generated")
add_custom_command(
  OUTPUT "${generated_dir}/tracks_generated.h"
  COMMAND "${I2X_FLATC}" --cpp --scoped-enums -o "${generated_dir}"
          "${CMAKE_CURRENT_SOURCE_DIR}/tracks.fbs"
  DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tracks.fbs"
  COMMENT "flatc tracks.fbs")
add_custom_target(i2x_tracks_schema DEPENDS "${generated_dir}/tracks_generated.h")

# Depends on i2x_io_payload for AgentType and the arena allocator.
i2x_library(i2x_io_tracks
  SOURCES src/track_frame.cc src/tracks_csv.cc src/track_feed.cc
  PUBLIC_DEPS i2x_io_payload i2x_io_net)
add_dependencies(i2x_io_tracks i2x_tracks_schema)
target_include_directories(i2x_io_tracks PUBLIC $<BUILD_INTERFACE:${generated_dir}>)

# A tracks CSV as the UDP feed, one frame per period (integration tests, trying live mode).
find_package(CLI11 REQUIRED)
add_executable(i2x-track-feed src/track_feed_send_main.cc)
target_link_libraries(i2x-track-feed PRIVATE i2x_io_tracks i2x_io_net CLI11::CLI11)
i2x_warnings(i2x-track-feed)

i2x_test(tracks_test SOURCES src/tracks_csv_test.cc src/track_feed_test.cc
  DEPS i2x_io_tracks i2x_io_net LABELS unit)
# Replaces the global allocation functions to count allocations: its own binary.
i2x_test(track_feed_alloc_test SOURCES src/track_feed_alloc_test.cc
  DEPS i2x_io_tracks i2x_allocation_counter LABELS unit)

i2x_fuzz_target(track_feed_fuzz SOURCES src/track_feed_fuzz.cc DEPS i2x_io_tracks SECONDS 15)
