# c3-teleop: the controller program (host code around the RT core).
add_library(c3_teleop_lib STATIC teleop_config.cpp sim_report.cpp audit.cpp status_json.cpp)
target_include_directories(c3_teleop_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(c3_teleop_lib PUBLIC c3::app c3::rt c3::canopen c3::comms_io
                      PRIVATE c3::toml)
c3_host_target(c3_teleop_lib)
target_compile_options(c3_teleop_lib PRIVATE ${C3_ASIO_TSAN_FLAGS})

add_executable(c3-teleop main.cpp)
target_link_libraries(c3-teleop PRIVATE c3_teleop_lib)
target_compile_definitions(c3-teleop PRIVATE C3_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
c3_host_target(c3-teleop)
