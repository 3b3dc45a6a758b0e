# C3 dual-arm teleoperation controller.
# Modules: kin (pure math), rt (real-time core), hal (servo bus), comms (hand input).
# Executables live in firmware/ and land in build/<preset>/bin/.
cmake_minimum_required(VERSION 3.25)
project(c3_teleop VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE OFF)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(C3_BUILD_TESTS "Build unit, integration and fuzz tests" ON)
option(C3_BUILD_BENCHMARKS "Build Google Benchmark binaries" ON)
option(C3_EIGEN_NO_MALLOC_CHECK "Compile with EIGEN_RUNTIME_NO_MALLOC so tests can forbid Eigen heap use" OFF)
option(C3_FUZZ "Build libFuzzer targets (clang only)" OFF)
# ROS 2 over DDS (comms/dds, docs/dds.md). Debian ships Cyclone DDS as a shared library
# only, so the statically linked VM guest build (tests/vm) turns it off; c3-teleop then
# refuses dds.enabled and --input dds: at start-up.
option(C3_WITH_DDS "Build the DDS bridge (Eclipse Cyclone DDS)" ON)
set(C3_SANITIZE "" CACHE STRING "Sanitizers for every target: empty, 'address;undefined' or 'thread'")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(C3Ccache)
include(C3Sanitizers)
include(C3Flags)
include(C3Dependencies)
# Install layout (docs/deploy.md): Debian's package name for the documentation folder.
set(CMAKE_INSTALL_DOCDIR share/doc/c3-teleop CACHE PATH "documentation")
include(GNUInstallDirs)

if(C3_EIGEN_NO_MALLOC_CHECK)
  # Global so that every translation unit sees the same Eigen inline functions (ODR).
  add_compile_definitions(EIGEN_RUNTIME_NO_MALLOC)
endif()

# Order matters only for readability: CMake resolves target links at generate time.
add_subdirectory(rt/core)   # c3_core: config header, result type, fixed containers
add_subdirectory(kin)
add_subdirectory(hal)
add_subdirectory(comms)
add_subdirectory(rt)
add_subdirectory(firmware)

if(C3_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(C3Tooling)
include(C3Package)
