# Board profile: -DI2X_BOARD=<name> picks boards/profiles/<name>.toml, the one
# place a board's CPU tuning is written. Its cpu_flags go on every target; the
# runtime reads the rest of the profile (N_max, numeric path, MTU, deadline).
set(I2X_BOARD "" CACHE STRING "Board profile name (boards/profiles/<name>.toml)")
# A native x86-64 build is for this host: its profile tunes for this CPU.
if(NOT I2X_BOARD AND NOT CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR STREQUAL "x86_64")
  set(I2X_BOARD host-x86_64)
endif()
if(I2X_BOARD)
  set(I2X_BOARD_PROFILE "${CMAKE_SOURCE_DIR}/boards/profiles/${I2X_BOARD}.toml")
  if(NOT EXISTS "${I2X_BOARD_PROFILE}")
    message(FATAL_ERROR "I2X_BOARD=${I2X_BOARD}: no ${I2X_BOARD_PROFILE}")
  endif()
  file(STRINGS "${I2X_BOARD_PROFILE}" arch_line REGEX "^arch *=")
  file(STRINGS "${I2X_BOARD_PROFILE}" flags_line REGEX "^cpu_flags *=")
  string(REGEX REPLACE "^arch *= *\"([^\"]*)\".*" "\\1" board_arch "${arch_line}")
  string(REGEX REPLACE "^cpu_flags *= *\"([^\"]*)\".*" "\\1" board_flags "${flags_line}")
  set(arch_ok FALSE)
  if(board_arch STREQUAL CMAKE_SYSTEM_PROCESSOR OR
     (board_arch STREQUAL "armv7" AND CMAKE_SYSTEM_PROCESSOR MATCHES "^armv7"))
    set(arch_ok TRUE)
  endif()
  if(NOT arch_ok)
    message(FATAL_ERROR "board ${I2X_BOARD} is ${board_arch}, this build targets ${CMAKE_SYSTEM_PROCESSOR}")
  endif()
  separate_arguments(board_flags UNIX_COMMAND "${board_flags}")
  add_compile_options(${board_flags})
  message(STATUS "i2x board ${I2X_BOARD}: ${board_arch} ${board_flags}")
endif()
