add_executable(c3-ctl main.cpp)
target_link_libraries(c3-ctl PRIVATE c3::app)
c3_host_target(c3-ctl)
