# Toolchain for the controller PC: x86_64 Linux with a PREEMPT_RT kernel, g++ 12.
#
# Flags and why:
#   -march=x86-64-v2   SSE4.2/POPCNT baseline that every controller-class x86_64 CPU of the
#                      last decade has. Not -march=native (the build host is not the target)
#                      and not v3/AVX: Debian's Orocos KDL and any prebuilt Eigen users are
#                      built for 16-byte alignment; mixing AVX (32-byte) Eigen code crashes.
#   -mtune=generic     no micro-architecture bets.
#   -O2                predictable code size and timing; -O3 buys nothing measurable here.
#   -fno-plt           direct calls into shared libraries, no lazy PLT resolution on the
#                      RT path (together with -Wl,-z,now: all symbols bound at load time).
#   -fstack-protector-strong, -D_FORTIFY_SOURCE=2: hardening that costs no jitter.
#   -Wl,-z,now -Wl,-z,relro: bind all symbols at start-up, so no dynamic linker work
#                      happens the first time the RT thread calls a libc function.
#   -Wl,--as-needed    link only what is used.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR x86_64)

find_program(C3_TC_GXX NAMES x86_64-linux-gnu-g++-12 x86_64-linux-gnu-g++ g++-12 g++ REQUIRED)
find_program(C3_TC_GCC NAMES x86_64-linux-gnu-gcc-12 x86_64-linux-gnu-gcc gcc-12 gcc REQUIRED)
set(CMAKE_CXX_COMPILER ${C3_TC_GXX})
set(CMAKE_C_COMPILER ${C3_TC_GCC})

set(_c3_tc_flags "-march=x86-64-v2 -mtune=generic -fno-plt -fstack-protector-strong")
set(CMAKE_C_FLAGS_INIT "${_c3_tc_flags}")
set(CMAKE_CXX_FLAGS_INIT "${_c3_tc_flags}")
set(CMAKE_C_FLAGS_RELEASE_INIT "-O2 -DNDEBUG -D_FORTIFY_SOURCE=2")
set(CMAKE_CXX_FLAGS_RELEASE_INIT "-O2 -DNDEBUG -D_FORTIFY_SOURCE=2")
set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,-z,now -Wl,-z,relro -Wl,--as-needed")

# Native build on the controller PC's architecture: libraries come from the system.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
