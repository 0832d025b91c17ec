# Helpers shared by every part: warnings, test registration, labels.

# Project code builds warning-free; generated and third-party code may opt out.
function(i2x_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
  # GCC 12 reports false maybe-uninitialized warnings inside its own AVX-512
  # intrinsics once Eigen is inlined with -march=native (GCC PR 105593).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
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

# The paths tests read (I2X_SOURCE_DIR, I2X_SHARED_DATA) come from one object
# (tests/support/i2x_test_paths.h says why); its header is forced into every
# test object through the library's usage requirements.
function(i2x_test_paths_library)
  if(TARGET i2x_test_paths)
    return()
  endif()
  set(support "${CMAKE_SOURCE_DIR}/tests/support")
  add_library(i2x_test_paths STATIC "${support}/test_paths.cc")
  target_compile_definitions(i2x_test_paths PRIVATE
    I2X_TEST_SOURCE_DIR="${CMAKE_SOURCE_DIR}" I2X_TEST_SHARED_DATA="${I2X_SHARED_DATA}")
  target_compile_options(i2x_test_paths INTERFACE
    "SHELL:-include ${support}/include/i2x_test_paths.h")
endfunction()

# i2x_test(name SOURCES ... [DEPS ...] LABELS unit|golden|e2e|hil|slow [TIMEOUT s]
#          [COMPILE_OPTIONS ...])
# One gtest binary; each TEST becomes its own ctest entry, labelled by kind and
# by the part folder it lives in. Tests find shared data through I2X_SHARED_DATA
# and the source tree through I2X_SOURCE_DIR.
function(i2x_test name)
  if(NOT I2X_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(A "" "TIMEOUT" "SOURCES;DEPS;LABELS;COMPILE_OPTIONS" ${ARGN})
  if(NOT A_LABELS)
    set(A_LABELS unit)
  endif()
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 300)
  endif()
  file(RELATIVE_PATH rel "${CMAKE_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
  string(REGEX REPLACE "/.*" "" part "${rel}")
  i2x_test_paths_library()
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS} i2x_test_paths GTest::gtest GTest::gtest_main
                                        GTest::gmock)
  target_compile_options(${name} PRIVATE ${A_COMPILE_OPTIONS})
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

# i2x_fuzz_target(name SOURCES ... [DEPS ...] [SECONDS s])
# A libFuzzer target (clang, preset host-fuzz). Registered with ctest under the
# `fuzz` label as a run bounded to SECONDS (default 20), so CI fuzzes every
# decoder for a fixed time. A corpus of seeds may sit in <dir>/<name>_corpus.
function(i2x_fuzz_target name)
  if(NOT I2X_FUZZ)
    return()
  endif()
  cmake_parse_arguments(A "" "SECONDS" "SOURCES;DEPS" ${ARGN})
  if(NOT A_SECONDS)
    set(A_SECONDS 20)
  endif()
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  i2x_warnings(${name})
  set(corpus_args "")
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${name}_corpus")
    set(work_corpus "${CMAKE_CURRENT_BINARY_DIR}/${name}_corpus")
    file(MAKE_DIRECTORY "${work_corpus}")
    set(corpus_args "${work_corpus}" "${CMAKE_CURRENT_SOURCE_DIR}/${name}_corpus")
  endif()
  add_test(NAME ${name} COMMAND ${name} -max_total_time=${A_SECONDS} -rss_limit_mb=2048
                                     -print_final_stats=1 ${corpus_args})
  set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT 600)
endfunction()

# i2x_py_test(name FILE path LABELS kind [ENVIRONMENT VAR=value ...])
# A pytest file run by Debian's Python (I2X_PYTHON) as one ctest entry, from
# the current source folder, with PYTHONPATH at that folder. Python tests do
# not depend on the target, so sanitizer and cross builds do not register them.
function(i2x_py_test name)
  cmake_parse_arguments(A "" "FILE;LABELS" "ENVIRONMENT" ${ARGN})
  if(NOT I2X_BUILD_TESTS OR CMAKE_CROSSCOMPILING OR CMAKE_CXX_FLAGS MATCHES "sanitize")
    return()
  endif()
  add_test(NAME ${name}
           COMMAND ${I2X_PYTHON} -m pytest -q -p no:cacheprovider "${A_FILE}"
           WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}")
  file(RELATIVE_PATH rel "${CMAKE_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
  string(REGEX REPLACE "/.*" "" part "${rel}")
  set_tests_properties(${name} PROPERTIES LABELS "${A_LABELS};${part}" TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR};I2X_SHARED_DATA=${I2X_SHARED_DATA};I2X_SOURCE_DIR=${CMAKE_SOURCE_DIR};OMP_NUM_THREADS=1;OPENBLAS_NUM_THREADS=1;PYTHONDONTWRITEBYTECODE=1;${A_ENVIRONMENT}")
endfunction()
