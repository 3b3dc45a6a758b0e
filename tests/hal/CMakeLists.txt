# hal tests: CAN frames, CANopen protocol, config and bus load, the virtual bus, the fake
# CiA 402 drive, the master against 12 fake drives, the candump log. All on the in-process
# virtual bus (this kernel has no SocketCAN); the real-kernel test is tests/vm/.
c3_add_gtest(test_hal_can SOURCES can_frame_test.cpp protocol_test.cpp config_test.cpp
             virtual_can_test.cpp LIBS c3::canopen LABELS "unit")
c3_add_gtest(test_hal_fake_drive SOURCES fake_drive_test.cpp LIBS c3::canopen LABELS "unit")
# tsan: the master runs with the candump writer thread (the cross-thread ring).
c3_add_gtest(test_hal_canopen SOURCES canopen_bus_test.cpp LIBS c3::canopen
             LABELS "integration;tsan")
c3_add_gtest(test_hal_candump SOURCES candump_log_test.cpp LIBS c3::canopen LABELS "unit;tsan")
c3_add_benchmark(bench_hal_canopen SOURCES canopen_bench.cpp LIBS c3::canopen)
