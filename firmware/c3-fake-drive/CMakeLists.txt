# c3-fake-drive: fake CiA 402 drives on a SocketCAN interface (vcan0, can0, ...), for bench
# and VM tests of the CANopen master. Host program (CLI11 uses exceptions).
find_package(CLI11 REQUIRED)
add_executable(c3-fake-drive main.cpp)
target_link_libraries(c3-fake-drive PRIVATE c3::canopen CLI11::CLI11)
c3_host_target(c3-fake-drive)
