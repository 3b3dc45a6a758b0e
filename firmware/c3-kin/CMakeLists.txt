# c3-kin: FK / IK of one C3 arm and the cell's URDF from the command line (host tool).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# c3_urdf: the URDF and its YAML parameters from the kin model, the cell and the
# supervisor's config (host code: strings, allocation; docs/urdf.md).
c3_module(urdf HOST SOURCES urdf.cpp PUBLIC c3::kin c3::rt)
target_include_directories(c3_urdf PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(c3-kin main.cpp)
# c3_teleop_lib: `urdf --config` reads c3-teleop's own file through its own schema; c3::rt:
# `reach` checks the supervisor's clearance.
target_link_libraries(c3-kin PRIVATE c3::kin c3::rt c3::urdf c3_teleop_lib CLI11::CLI11
                      nlohmann_json::nlohmann_json)
c3_host_target(c3-kin)
