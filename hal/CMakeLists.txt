# c3_hal: the ServoBus interface and its implementations. RT flags (no exceptions/RTTI).
c3_module(hal RT
  SOURCES
    src/servo_bus.cpp
    src/electric_gripper.cpp
    src/sim_bus.cpp
    src/mock_bus.cpp
  PUBLIC c3::core c3::kin)

# c3_canopen: the CANopen CiA 402 master (CanOpenBus), the CAN transport seam with its
# SocketCAN and virtual-bus implementations, the candump log, the bus-load calculator and
# the fake CiA 402 drive (docs/canopen.md). RT flags: the cyclic path is RT code.
c3_module(canopen RT
  SOURCES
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
    src/canopen/fake_io_node.cpp
    src/canopen/protocol.cpp
    src/canopen/stack.cpp
  PUBLIC c3::hal c3::core Threads::Threads)
