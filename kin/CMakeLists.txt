# c3_kin: pure kinematics of the Epson C3 (no I/O, no globals). RT flags.
add_library(c3_kin STATIC
  src/c3_model.cpp
)
add_library(c3::kin ALIAS c3_kin)
target_include_directories(c3_kin PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_kin PUBLIC c3::core Eigen3::Eigen)
c3_rt_target(c3_kin)
