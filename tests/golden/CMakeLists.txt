# The committed model (generated in models/CMakeLists.txt) against the
# exporter's golden outputs.
if(TARGET i2xtraj_rt)
  i2x_test(i2xtraj_rt_golden_test SOURCES i2xtraj_rt_golden_test.cc
           DEPS i2xtraj_rt i2x_allocation_counter i2x_golden_tensors LABELS golden)
endif()

# The fixed-point model (issue 19): the same output bytes on every target, within
# bounds of the float model, no allocation in run(), bad input counted.
if(TARGET i2xtraj_rt_fixed AND TARGET i2xtraj_rt)
  # The scalar reference kernels at N = 256 under qemu: 110 s wall on this
  # shared host (qemu-aarch64), more under qemu-arm at load; 5 s natively.
  i2x_test(i2xtraj_rt_fixed_golden_test SOURCES i2xtraj_rt_fixed_golden_test.cc
           DEPS i2xtraj_rt i2xtraj_rt_fixed i2x_allocation_counter i2x_golden_tensors LABELS golden
           TIMEOUT 900)
endif()

# The layer-by-layer float-vs-fixed report on the golden scenes (issue 19):
# `i2xtraj_rt_fixed_layer_report --out FILE` writes it; ctest checks its bounds.
if(TARGET i2xtraj_rt_fixed_taps AND TARGET i2xtraj_rt_taps)
  add_executable(i2xtraj_rt_fixed_layer_report i2xtraj_rt_fixed_layer_report.cc)
  target_link_libraries(i2xtraj_rt_fixed_layer_report PRIVATE i2xtraj_rt i2xtraj_rt_taps
                        i2xtraj_rt_fixed_taps i2x_golden_tensors)
  target_compile_definitions(i2xtraj_rt_fixed_layer_report PRIVATE I2X_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  i2x_warnings(i2xtraj_rt_fixed_layer_report)
  # The report's bounds (see the tool's header): every tensor and the outputs.
  add_test(NAME i2xtraj_rt_fixed_layer_report
           COMMAND i2xtraj_rt_fixed_layer_report --check
                   --out "${CMAKE_CURRENT_BINARY_DIR}/i2xtraj_rt_fixed_layers.md")
  set_tests_properties(i2xtraj_rt_fixed_layer_report PROPERTIES LABELS "golden;tests" TIMEOUT 300)
endif()
