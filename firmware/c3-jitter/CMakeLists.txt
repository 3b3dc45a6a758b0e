# c3-jitter: the periodic executive's jitter, measured with the real per-tick work (or an
# empty step), with cyclictest-compatible flags and output. Host program: CLI11 and
# nlohmann-json (Debian packages, header-only); the RT loop is rt's PeriodicExecutive.
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
add_executable(c3-jitter main.cpp)
target_link_libraries(c3-jitter PRIVATE c3::rt CLI11::CLI11 nlohmann_json::nlohmann_json)
c3_host_target(c3-jitter)
# The plot script lands next to the binary (c3-jitter --png runs it with /usr/bin/python3).
configure_file(plot_jitter.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/c3-jitter-plot.py COPYONLY)
install(PROGRAMS ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/c3-jitter-plot.py
        DESTINATION ${CMAKE_INSTALL_BINDIR})
