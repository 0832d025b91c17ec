# The committed model (generated in models/CMakeLists.txt) against the
# exporter's golden outputs.
if(TARGET i2xtraj_rt)
  i2x_test(i2xtraj_rt_golden_test SOURCES i2xtraj_rt_golden_test.cc
           DEPS i2xtraj_rt i2x_allocation_counter i2x_golden_tensors LABELS golden)
endif()

# The fixed-point model (issue 19): the same output bytes on every target, within
# bounds of the float model, no allocation in run(), bad input counted.
if(TARGET i2xtraj_rt_fixed AND TARGET i2xtraj_rt)
  i2x_test(i2xtraj_rt_fixed_golden_test SOURCES i2xtraj_rt_fixed_golden_test.cc
           DEPS i2xtraj_rt i2xtraj_rt_fixed i2x_allocation_counter i2x_golden_tensors LABELS golden)
endif()
