# Third-party dependencies, all from Debian 12 packages (scripts/setup.sh installs them).
# Core: Eigen 3.4 (kin, rt) and the kernel's SocketCAN headers (hal).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

if(C3_BUILD_TESTS)
  find_package(GTest REQUIRED)
  # Orocos KDL is a test- and benchmark-only reference for FK, Jacobian and IK.
  find_package(orocos_kdl QUIET)
endif()
if(C3_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# Host-side libraries of the controller programs (config, CLI, JSON): never on the RT path.
find_package(tomlplusplus 3 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED CONFIG)
