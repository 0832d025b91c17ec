# Helpers shared by every part: warnings, test registration, labels.

# Project code builds warning-free; generated and third-party code may opt out.
function(i2x_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
endfunction()

# i2x_library(name SOURCES ... [DEPS ...] [PUBLIC_DEPS ...])
# A part's library; its public headers live under <part>/include.
function(i2x_library name)
  cmake_parse_arguments(A "" "" "SOURCES;DEPS;PUBLIC_DEPS" ${ARGN})
  add_library(${name} ${A_SOURCES})
  target_include_directories(${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  target_link_libraries(${name} PUBLIC ${A_PUBLIC_DEPS} PRIVATE ${A_DEPS})
  i2x_warnings(${name})
endfunction()

# i2x_test(name SOURCES ... [DEPS ...] LABELS unit|golden|e2e|hil|slow [TIMEOUT s])
# One gtest binary; each TEST becomes its own ctest entry, labelled by kind and
# by the part folder it lives in. Tests find shared data through I2X_SHARED_DATA
# and the source tree through I2X_SOURCE_DIR.
function(i2x_test name)
  if(NOT I2X_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(A "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT A_LABELS)
    set(A_LABELS unit)
  endif()
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 300)
  endif()
  file(RELATIVE_PATH rel "${CMAKE_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
  string(REGEX REPLACE "/.*" "" part "${rel}")
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE
    I2X_SHARED_DATA="${I2X_SHARED_DATA}" I2X_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  i2x_warnings(${name})
  # One kind per binary through the test property; the part through the
  # directory property, which ctest adds to every test defined below it.
  list(LENGTH A_LABELS n_labels)
  if(NOT n_labels EQUAL 1)
    message(FATAL_ERROR "i2x_test(${name}): give exactly one kind in LABELS")
  endif()
  set_property(DIRECTORY APPEND PROPERTY LABELS ${part})
  gtest_discover_tests(${name}
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 120
    PROPERTIES LABELS ${A_LABELS} TIMEOUT ${A_TIMEOUT})
endfunction()
