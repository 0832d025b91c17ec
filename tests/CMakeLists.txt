# Cross-part tests (golden, end-to-end, HIL) and the support every test shares.

add_library(i2x_allocation_counter STATIC support/allocation_counter.cc)
target_include_directories(i2x_allocation_counter PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/support/include>)
i2x_warnings(i2x_allocation_counter)

i2x_test(allocation_counter_test SOURCES support/allocation_counter_test.cc
         DEPS i2x_allocation_counter LABELS unit)
