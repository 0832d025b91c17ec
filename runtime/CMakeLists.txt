i2x_library(i2x_runtime SOURCES src/cv_predictor.cc src/track_table.cc src/board_profile.cc
                          src/latency_recorder.cc src/deadline_monitor.cc
                          src/constant_velocity_predictor.cc src/rsu_cycle.cc
                          src/scene_builder.cc src/signal_heads.cc
                          src/model_predictor.cc src/cycle_clock.cc src/slowed_predictor.cc)
# PREPROCESSING.md: no fused multiply-add, so float32 rounds as numpy does.
set_source_files_properties(src/scene_builder.cc PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
find_package(nlohmann_json 3 REQUIRED)
target_link_libraries(i2x_runtime PRIVATE nlohmann_json::nlohmann_json)

# toml++ is used header-only, so cross builds need no target-arch library.
target_link_libraries(i2x_runtime PUBLIC i2x_io_tracks i2x_io_signal i2x_io_payload)
find_path(TOMLPLUSPLUS_INCLUDE_DIR toml++/toml.h REQUIRED)
target_include_directories(i2x_runtime SYSTEM PRIVATE ${TOMLPLUSPLUS_INCLUDE_DIR})

# The generated models' input binding (model_binding.h, header-only) for
# test support and benchmarks that do not link the runtime.
add_library(i2x_model_binding INTERFACE)
target_include_directories(i2x_model_binding INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)

i2x_test(cv_predictor_test SOURCES src/cv_predictor_test.cc DEPS i2x_runtime LABELS unit)
i2x_test(cycle_timing_test SOURCES src/cycle_timing_test.cc
         DEPS i2x_runtime i2x_allocation_counter LABELS unit)
i2x_test(rsu_cycle_test SOURCES src/rsu_cycle_test.cc
         DEPS i2x_runtime i2x_allocation_counter LABELS unit)
i2x_test(board_profile_test SOURCES src/board_profile_test.cc DEPS i2x_runtime LABELS unit)
i2x_test(scene_builder_test SOURCES src/scene_builder_test.cc
         DEPS i2x_runtime i2x_allocation_counter i2x_golden_tensors LABELS unit)
i2x_test(signal_heads_test SOURCES src/signal_heads_test.cc DEPS i2x_runtime LABELS unit)
i2x_test(model_predictor_test SOURCES src/model_predictor_test.cc DEPS i2x_runtime LABELS unit)
i2x_test(track_table_test SOURCES src/track_table_test.cc
         DEPS i2x_runtime i2x_allocation_counter LABELS unit)

# Float and fixed-point kernels the generated models call.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/kernels/CMakeLists.txt")
  add_subdirectory(kernels)
endif()

find_package(nlohmann_json 3 REQUIRED)
add_executable(i2x-rsu app/i2x_rsu_main.cc app/service.cc app/replay.cc app/live.cc
                       app/recording_clock.cc app/systemd_notify.cc app/config_file.cc
                       app/input_counts.cc app/http_view.cc app/service_http.cc
                       app/process_memory.cc)
target_include_directories(i2x-rsu SYSTEM PRIVATE ${TOMLPLUSPLUS_INCLUDE_DIR})
find_package(CLI11 CONFIG REQUIRED)
target_link_libraries(i2x-rsu PRIVATE i2x_runtime nlohmann_json::nlohmann_json CLI11::CLI11)
# The default profile, card and DBC paths: only service.cc names the checkout
# (every other object's compile line is the same in any clone, for ccache).
set_source_files_properties(app/service.cc PROPERTIES
  COMPILE_DEFINITIONS "I2X_SOURCE_DIR=\"${CMAKE_SOURCE_DIR}\"")
i2x_warnings(i2x-rsu)

# --http: Debian's cpp-httplib (libcpp-httplib-dev: a header and a shared
# library) serves the metrics and the live view, built into the executable.
# A cross build without the target's package gets an i2x-rsu whose --http
# says so.
set(page_in "${CMAKE_CURRENT_SOURCE_DIR}/app/web/index.html")
set(page_cc "${CMAKE_CURRENT_BINARY_DIR}/live_view_page.cc")
add_custom_command(OUTPUT "${page_cc}"
  COMMAND ${CMAKE_COMMAND} -DIN=${page_in} -DOUT=${page_cc}
          -P "${CMAKE_CURRENT_SOURCE_DIR}/app/web/embed_page.cmake"
  DEPENDS "${page_in}" "${CMAKE_CURRENT_SOURCE_DIR}/app/web/embed_page.cmake"
  COMMENT "Embedding the live view page")
target_sources(i2x-rsu PRIVATE "${page_cc}")
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND AND NOT CMAKE_CROSSCOMPILING)
  pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
endif()
if(HTTPLIB_FOUND)
  target_sources(i2x-rsu PRIVATE app/http_endpoint.cc)
  target_link_libraries(i2x-rsu PRIVATE PkgConfig::HTTPLIB)
else()
  target_sources(i2x-rsu PRIVATE app/http_endpoint_none.cc)
endif()

# The committed model (models/CMakeLists.txt) behind the Predictor interface.
if(TARGET i2xtraj_rt)
  i2x_test(model_predictor_golden_test SOURCES src/model_predictor_golden_test.cc
           DEPS i2x_runtime i2xtraj_rt_sizes i2x_allocation_counter i2x_golden_tensors LABELS golden)
  i2x_test(rsu_cycle_model_test SOURCES src/rsu_cycle_model_test.cc
           DEPS i2x_runtime i2xtraj_rt_sizes i2x_allocation_counter LABELS unit)
  if(CMAKE_CROSSCOMPILING AND TARGET rsu_cycle_model_test)
    target_compile_definitions(rsu_cycle_model_test PRIVATE I2X_CROSS_TEST_BUILD=1)
  endif()
  target_link_libraries(i2x-rsu PRIVATE i2xtraj_rt_sizes)
  target_compile_definitions(i2x-rsu PRIVATE I2X_HAVE_I2XTRAJ_RT=1)
  # The fixed-point model beside it (issue 19): `numeric = "fixed"` in the
  # board profile or --numeric fixed selects it; only the selected one's arena
  # is allocated, both models' weights are in the executable.
  if(TARGET i2xtraj_rt_fixed_sizes)
    target_link_libraries(i2x-rsu PRIVATE i2xtraj_rt_fixed_sizes)
    target_compile_definitions(i2x-rsu PRIVATE I2X_HAVE_I2XTRAJ_RT_FIXED=1)
    if(TARGET rsu_cycle_model_test)
      target_link_libraries(rsu_cycle_model_test PRIVATE i2xtraj_rt_fixed_sizes)
      target_compile_definitions(rsu_cycle_model_test PRIVATE I2X_HAVE_I2XTRAJ_RT_FIXED=1)
    endif()
  endif()
endif()

# The endpoint's frame hand-off and renderings, without a server.
i2x_test(http_view_test SOURCES app/http_view_test.cc app/http_view.cc app/input_counts.cc
         app/http_endpoint_none.cc
         DEPS i2x_runtime nlohmann_json::nlohmann_json i2x_allocation_counter LABELS unit)
if(CMAKE_CROSSCOMPILING AND TARGET http_view_test)
  target_compile_definitions(http_view_test PRIVATE I2X_CROSS_TEST_BUILD=1)
endif()
