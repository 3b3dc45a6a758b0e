# c3-leap-replay: serves a Leap v6 recording over the Leap service's WebSocket protocol.
find_package(CLI11 REQUIRED)
add_executable(c3-leap-replay main.cpp)
target_link_libraries(c3-leap-replay PRIVATE c3::comms_io nlohmann_json::nlohmann_json
                                             Boost::headers CLI11::CLI11)
c3_host_target(c3-leap-replay)
target_compile_options(c3-leap-replay PRIVATE ${C3_ASIO_TSAN_FLAGS})  # see comms/CMakeLists.txt
