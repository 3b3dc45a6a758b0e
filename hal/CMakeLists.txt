# c3_hal: the ServoBus interface and its implementations. RT flags (no exceptions/RTTI).
add_library(c3_hal STATIC
  src/servo_bus.cpp
  src/sim_bus.cpp
  src/mock_bus.cpp
)
add_library(c3::hal ALIAS c3_hal)
target_include_directories(c3_hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_hal PUBLIC c3::core c3::kin)
c3_rt_target(c3_hal)

# c3_canopen: the CANopen CiA 402 master (CanOpenBus), the CAN transport seam with its
# SocketCAN and virtual-bus implementations, the candump log, the bus-load calculator and
# the fake CiA 402 drive (docs/canopen.md). RT flags: the cyclic path is RT code.
add_library(c3_canopen STATIC
  src/can/can_channel.cpp
  src/can/can_frame.cpp
  src/can/candump_log.cpp
  src/can/socketcan.cpp
  src/can/virtual_can.cpp
  src/canopen/bus_load.cpp
  src/canopen/canopen_boot.cpp
  src/canopen/canopen_bus.cpp
  src/canopen/canopen_cyclic.cpp
  src/canopen/config.cpp
  src/canopen/fake_drive.cpp
  src/canopen/protocol.cpp
  src/canopen/stack.cpp
)
add_library(c3::canopen ALIAS c3_canopen)
target_include_directories(c3_canopen PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_canopen PUBLIC c3::hal c3::core Threads::Threads)
c3_rt_target(c3_canopen)
