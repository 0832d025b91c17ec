# Hardware in the loop: a Debian kernel under qemu-system with vcan, booted for
# the architecture this build targets, with this build's binaries inside (see
# README.md here). One VM at a time: they share the Debian package cache.
if(NOT CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|aarch64)$")
  return()
endif()
set(arch ${CMAKE_SYSTEM_PROCESSOR})
# Host-side commands (replay, inspect) run this build's binaries, under the
# emulator when cross-compiled.
string(JOIN " " emulator ${CMAKE_CROSSCOMPILING_EMULATOR})

if(TARGET i2x_io_signal)
  add_executable(socketcan_probe socketcan_probe.cc)
  target_link_libraries(socketcan_probe PRIVATE i2x_io_signal)
  i2x_warnings(socketcan_probe)
  add_test(NAME hil_socketcan_${arch}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hil_socketcan.sh ${arch}
                   ${CMAKE_BINARY_DIR}/hil $<TARGET_FILE:socketcan_probe> ${I2X_SIGNAL_DBC}
                   ${CMAKE_CROSSCOMPILING_EMULATOR} $<TARGET_FILE:i2x-inspect>)
  set_tests_properties(hil_socketcan_${arch} PROPERTIES
    LABELS "hil;tests" TIMEOUT 600 RESOURCE_LOCK hil_vm)
endif()

# i2x-rsu live in the VM against host replay: a clean run and one with faults.
# The clean run's model is the fixed-point one on aarch64 (the numeric path of
# the small ARM boards) and the float one on x86_64, so each path has a live
# run in CI without another VM boot (the fault run predicts constant velocity).
if(arch STREQUAL "aarch64")
  set(hil_numeric fixed)
else()
  set(hil_numeric float)
endif()
if(TARGET i2x-rsu AND TARGET i2x-inspect)
  foreach(mode normal faults)
    add_test(NAME hil_live_${mode}_${arch}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hil_live.sh ${arch} ${CMAKE_BINARY_DIR}/hil
                     ${mode} $<TARGET_FILE:i2x-rsu> ${I2X_SIGNAL_DBC}
                     ${CMAKE_SOURCE_DIR}/sim/sample/recordings/demo_medium_0_sparse_r0 1700018020.0
                     "${emulator} $<TARGET_FILE:i2x-rsu>" "${emulator} $<TARGET_FILE:i2x-inspect>"
                     ${hil_numeric})
    set_tests_properties(hil_live_${mode}_${arch} PROPERTIES
      LABELS "hil;tests" TIMEOUT 900 RESOURCE_LOCK hil_vm)
  endforeach()
endif()
