# ROS 2 over DDS (docs/dds.md): the bridge's pure parts (names, frame assembly) as unit tests,
# and two-process tests on loopback: c3-teleop with DDS on against dds_probe, a subscriber
# and publisher written against the same IDL (tests/dds/dds_probe.cpp).
if(NOT C3_WITH_DDS)
  return()
endif()
c3_add_gtest(test_dds_unit SOURCES dds_unit_test.cpp LIBS c3::dds LABELS "unit")
# The dds: input against hostile writers in one process (loopback; docs/dds.md, ADR 0110).
c3_add_gtest(test_dds_source SOURCES dds_source_test.cpp LIBS c3::dds c3_ros2_msgs
             LABELS "integration")

add_executable(dds_probe dds_probe.cpp)
target_link_libraries(dds_probe PRIVATE c3::comms_io c3_ros2_msgs c3::dds CLI11::CLI11 Eigen3::Eigen)
c3_test_flags(dds_probe)

add_test(NAME test_dds_bridge
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/dds_test.py $<TARGET_FILE_DIR:c3-teleop>
                 $<TARGET_FILE:dds_probe> ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/run)
set_tests_properties(test_dds_bridge PROPERTIES LABELS integration TIMEOUT 600)
