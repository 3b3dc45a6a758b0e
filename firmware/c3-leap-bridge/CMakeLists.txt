# c3-leap-bridge: forwards validated hand frames from any input to shared memory or UDP.
find_package(CLI11 REQUIRED)
add_executable(c3-leap-bridge main.cpp)
target_link_libraries(c3-leap-bridge PRIVATE c3::comms_io CLI11::CLI11)
c3_host_target(c3-leap-bridge)
