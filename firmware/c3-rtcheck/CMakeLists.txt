# c3-rtcheck: the host audit (ADR 0113). The judging (host_audit.cpp) reads /sys and /proc
# through HostFiles so that tests/rtcheck can feed it fake files.
add_library(c3_rtcheck_lib STATIC host_audit.cpp)
target_include_directories(c3_rtcheck_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(c3_rtcheck_lib PUBLIC c3::core)
c3_host_target(c3_rtcheck_lib)

add_executable(c3-rtcheck main.cpp)
target_link_libraries(c3-rtcheck PRIVATE c3_rtcheck_lib c3::rt c3::toml nlohmann_json::nlohmann_json)
c3_host_target(c3-rtcheck)
