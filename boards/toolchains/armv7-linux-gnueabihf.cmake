# Cross build for 32-bit ARMv7 hard-float Linux with Debian's
# g++-arm-linux-gnueabihf; target libraries from :armhf multiarch packages.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR armv7l)
set(CMAKE_C_COMPILER arm-linux-gnueabihf-gcc)
set(CMAKE_CXX_COMPILER arm-linux-gnueabihf-g++)
set(CMAKE_LIBRARY_ARCHITECTURE arm-linux-gnueabihf)
set(CMAKE_FIND_ROOT_PATH /usr/arm-linux-gnueabihf /usr/lib/arm-linux-gnueabihf)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-arm;-L;/usr/arm-linux-gnueabihf)
# Debian armhf is ARMv7 + VFPv3-D16; NEON comes from the board profile (-DI2X_BOARD).
# Debian 12's GCC 12 at -O3 on 32-bit targets reports std::string assignment
# from a char pointer as an overlapping memcpy (-Wrestrict, GCC bug 105329,
# fixed in GCC 13): a false positive inside libstdc++ that -Werror turns into a
# failed build. (The toolchain file runs before the compiler's version is known.)
if(NOT CMAKE_CXX_FLAGS_INIT MATCHES "-Wno-restrict")
  string(APPEND CMAKE_CXX_FLAGS_INIT " -Wno-restrict")
endif()
# GCC notes every std::span passed by value that its ARM EABI parameter passing
# changed in GCC 7.1 (-Wpsabi): nothing here links against objects built by a
# GCC older than 7, so the notes only bury real diagnostics.
if(NOT CMAKE_CXX_FLAGS_INIT MATCHES "-Wno-psabi")
  string(APPEND CMAKE_CXX_FLAGS_INIT " -Wno-psabi")
endif()
