# Cross-part tests (golden, end-to-end, HIL) and the support every test shares.

add_library(i2x_allocation_counter STATIC support/allocation_counter.cc)
target_include_directories(i2x_allocation_counter PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/support/include>)
i2x_warnings(i2x_allocation_counter)

# Receiving datagrams over a loopback socket (io's UDP tests).
add_library(i2x_udp_receive STATIC support/udp_receive.cc)
target_include_directories(i2x_udp_receive PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/support/include>)
target_link_libraries(i2x_udp_receive PUBLIC i2x_io_net)
i2x_warnings(i2x_udp_receive)

# Reading the exporter's golden tensors (header-only), for tests and benchmarks;
# golden_scene.h binds them to a model as the runtime does (i2x_model_binding).
find_package(nlohmann_json 3 REQUIRED)
add_library(i2x_golden_tensors INTERFACE)
target_include_directories(i2x_golden_tensors INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/support/include>)
target_link_libraries(i2x_golden_tensors INTERFACE nlohmann_json::nlohmann_json i2x_model_binding)

i2x_test(allocation_counter_test SOURCES support/allocation_counter_test.cc
         DEPS i2x_allocation_counter LABELS unit)

# Hardware in the loop (tests/hil/): the VM tests need i2x-rsu, so they come
# after the runtime.
if(I2X_BUILD_TESTS)
  add_subdirectory(hil)
endif()

# End to end: the committed recording through i2x-rsu, payloads decoded back.
if(TARGET i2x-rsu)
  foreach(mode replay live model_replay radio service stall inputs soak http live_view numeric
               memory)
    i2x_py_test(e2e_${mode} FILE "${CMAKE_CURRENT_SOURCE_DIR}/e2e/test_${mode}.py" LABELS e2e
                ENVIRONMENT "I2X_RSU=$<TARGET_FILE:i2x-rsu>" "I2X_INSPECT=$<TARGET_FILE:i2x-inspect>")
  endforeach()
  # Live mode under 100,000 malformed datagrams beside the valid inputs (~20 s).
  i2x_py_test(e2e_flood FILE "${CMAKE_CURRENT_SOURCE_DIR}/e2e/test_flood.py" LABELS e2e
              ENVIRONMENT "I2X_RSU=$<TARGET_FILE:i2x-rsu>"
                          "I2X_TRACK_FEED=$<TARGET_FILE:i2x-track-feed>")
endif()

# ONNX's own node tests through the code generator, and the committed model's
# golden scenes through its generated code.
if(I2X_BUILD_TESTS)
  add_subdirectory(conformance)
  add_subdirectory(golden)
endif()

# The generated float and fixed-point models scored by `python3 -m i2xtraj
# evaluate --cpp` (tests/eval/).
if(I2X_BUILD_TESTS AND TARGET i2xtraj_rt_sizes AND TARGET i2xtraj_rt_fixed_sizes)
  add_subdirectory(eval)
endif()
