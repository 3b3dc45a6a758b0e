# c3-canopen-check: brings up the CANopen master on SocketCAN interfaces, runs servo on, a
# CSP motion, an optional fake-drive fault, servo off, and reports (commissioning tool and
# the guest side of the VM test in tests/vm/). Host program (CLI11 uses exceptions).
find_package(CLI11 REQUIRED)
add_executable(c3-canopen-check main.cpp)
target_link_libraries(c3-canopen-check PRIVATE c3::canopen CLI11::CLI11)
c3_host_target(c3-canopen-check)
