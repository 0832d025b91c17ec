i2x_library(i2x_runtime SOURCES src/cv_predictor.cc src/track_table.cc src/board_profile.cc
                          src/latency_recorder.cc src/deadline_monitor.cc)

# toml++ is used header-only, so cross builds need no target-arch library.
find_path(TOMLPLUSPLUS_INCLUDE_DIR toml++/toml.h REQUIRED)
target_include_directories(i2x_runtime SYSTEM PRIVATE ${TOMLPLUSPLUS_INCLUDE_DIR})

i2x_test(cv_predictor_test SOURCES src/cv_predictor_test.cc DEPS i2x_runtime LABELS unit)
i2x_test(cycle_timing_test SOURCES src/cycle_timing_test.cc
         DEPS i2x_runtime i2x_allocation_counter LABELS unit)
i2x_test(board_profile_test SOURCES src/board_profile_test.cc DEPS i2x_runtime LABELS unit)
i2x_test(track_table_test SOURCES src/track_table_test.cc
         DEPS i2x_runtime i2x_allocation_counter LABELS unit)

# Float and fixed-point kernels the generated models call.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/kernels/CMakeLists.txt")
  add_subdirectory(kernels)
endif()
