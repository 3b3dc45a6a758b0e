# c3-kin: FK / IK of one C3 arm from the command line, JSON out (host tool).
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_executable(c3-kin main.cpp)
target_link_libraries(c3-kin PRIVATE c3::kin c3::rt CLI11::CLI11 nlohmann_json::nlohmann_json)
c3_host_target(c3-kin)
