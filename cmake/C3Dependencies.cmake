# Third-party dependencies, all from Debian 12 packages (scripts/setup.sh installs them).
# Core: Eigen 3.4 (kin, rt) and the kernel's SocketCAN headers (hal).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

if(C3_BUILD_TESTS)
  find_package(GTest REQUIRED)
  # Orocos KDL is a test- and benchmark-only reference for FK, Jacobian and IK.
  find_package(orocos_kdl QUIET)
  # The URDF test (tests/kin/urdf_test.cpp) reads c3-kin's URDF with urdfdom and kdl_parser
  # (Debian liburdfdom-dev, libkdl-parser-dev) and checks it with check_urdf
  # (liburdfdom-tools). Debian's CMake config of kdl_parser pulls ament and catkin, and its
  # pkg-config file needs pluginlib: the library and its header are found directly.
  find_package(urdfdom CONFIG QUIET)
  find_path(C3_KDL_PARSER_INCLUDE_DIR kdl_parser/kdl_parser.hpp)
  find_library(C3_KDL_PARSER_LIBRARY kdl_parser)
  find_library(C3_TINYXML_LIBRARY tinyxml)
  find_library(C3_TINYXML2_LIBRARY tinyxml2)
  find_program(C3_CHECK_URDF check_urdf)
endif()
if(C3_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# Host-side libraries of the controller programs (config, CLI, JSON): never on the RT path.
find_package(tomlplusplus 3 REQUIRED)
# c3::toml: Debian's toml++, as its shared library (default) or header-only
# (C3_TOML_HEADER_ONLY, for statically linked programs such as the VM test's guest binaries:
# Debian ships no libtomlplusplus.a).
option(C3_TOML_HEADER_ONLY "use toml++ header-only instead of libtomlplusplus.so" OFF)
add_library(c3_toml INTERFACE)
add_library(c3::toml ALIAS c3_toml)
if(C3_TOML_HEADER_ONLY)
  get_target_property(_c3_toml_inc tomlplusplus::tomlplusplus INTERFACE_INCLUDE_DIRECTORIES)
  target_include_directories(c3_toml SYSTEM INTERFACE ${_c3_toml_inc})
  target_compile_definitions(c3_toml INTERFACE TOML_HEADER_ONLY=1)
else()
  target_link_libraries(c3_toml INTERFACE tomlplusplus::tomlplusplus)
endif()
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED CONFIG)
