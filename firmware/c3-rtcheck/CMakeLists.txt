add_executable(c3-rtcheck main.cpp)
target_link_libraries(c3-rtcheck PRIVATE c3::rt)
c3_host_target(c3-rtcheck)
