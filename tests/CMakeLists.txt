# Cross-part tests (golden, end-to-end, HIL) and the support every test shares.

add_library(i2x_allocation_counter STATIC support/allocation_counter.cc)
target_include_directories(i2x_allocation_counter PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/support/include>)
i2x_warnings(i2x_allocation_counter)

i2x_test(allocation_counter_test SOURCES support/allocation_counter_test.cc
         DEPS i2x_allocation_counter LABELS unit)

# Hardware in the loop: a Debian kernel under qemu-system with vcan (tests/hil/).
# Only host builds boot VMs; a cross build's binaries ride inside them.
if(NOT CMAKE_CROSSCOMPILING)
  foreach(arch x86_64 aarch64)
    add_test(NAME hil_can_replay_${arch}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hil/hil_can_replay.sh ${arch}
                     ${CMAKE_BINARY_DIR}/hil)
    set_tests_properties(hil_can_replay_${arch} PROPERTIES
      LABELS "hil;tests" TIMEOUT 600 RESOURCE_LOCK hil_vm)
  endforeach()
endif()

# ONNX's backend node tests through the code generator (tests/conformance/).
add_subdirectory(conformance)
