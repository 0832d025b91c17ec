cmake_minimum_required(VERSION 3.25)
project(i2x_rt VERSION 0.1.0 LANGUAGES C CXX)

# C++20 for std::span and designated initializers; nothing newer than GCC 12 offers.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# ccache as the compiler launcher when installed (scripts/install-deps.sh installs
# it). The base dir makes paths relative, so a clone in another folder (CI's)
# hits the cache that a developer's build warmed; hash_dir off for the same reason
# in the builds with debug info.
find_program(I2X_CCACHE ccache)
if(I2X_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(_i2x_launcher ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR} CCACHE_NOHASHDIR=1
                    CCACHE_SLOPPINESS=include_file_mtime,include_file_ctime,time_macros ${I2X_CCACHE})
  set(CMAKE_C_COMPILER_LAUNCHER ${_i2x_launcher})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${_i2x_launcher})
endif()

option(I2X_BUILD_TESTS "Build the test suite" ON)
option(I2X_BUILD_BENCH "Build Google Benchmark targets" ON)
option(I2X_FUZZ "Build libFuzzer targets (needs clang)" OFF)
# The code generator runs on the build host. A cross build points at a generator
# built natively before: -DI2X_HOST_CODEGEN=/path/to/i2x-codegen.
set(I2X_HOST_CODEGEN "" CACHE FILEPATH "Host-built i2x-codegen for cross builds")

# Debian's Python carries torch, onnx and numpy; another python3 may come first on PATH.
set(I2X_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with torch, onnx and numpy")
# Real recordings no one here wrote, beside the checkout.
set(I2X_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data/real" CACHE PATH "Real recordings")
if(NOT IS_DIRECTORY "${I2X_SHARED_DATA}/tscbm")
  message(WARNING "I2X_SHARED_DATA (${I2X_SHARED_DATA}) has no real recordings: the tests "
                  "that read them will fail. Check the repository out beside shared/ or "
                  "configure with -DI2X_SHARED_DATA=/path/to/shared/data/real.")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_SOURCE_DIR}/cmake")
include(I2xTargets)
include(I2xBoard)

enable_testing()
if(I2X_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Data flows one way: io (inputs) -> runtime -> io (payloads). Parts are added in
# dependency order; each owns its CMakeLists.txt. codegen and the models it
# generates come before runtime, whose executable links a generated model
# (codegen's own link to runtime/kernels' i2x_kernels resolves at generation).
foreach(part io quant codegen models runtime sim model tests bench)
  if(EXISTS "${CMAKE_SOURCE_DIR}/${part}/CMakeLists.txt")
    add_subdirectory(${part})
  endif()
endforeach()
