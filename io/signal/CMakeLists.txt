# The SignalSnapshot type alone, for parts that consume signal state without
# decoding it (payload encoder, runtime).
add_library(i2x_signal_types INTERFACE)
target_include_directories(i2x_signal_types INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
