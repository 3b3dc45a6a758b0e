# c3_kin: pure kinematics of the Epson C3 (no I/O, no globals). RT flags.
add_library(c3_kin STATIC
  src/c3_model.cpp
  src/cell.cpp
  src/dls.cpp
  src/fk.cpp
  src/ik.cpp
  src/jacobian.cpp
  src/mapping.cpp
  src/orientation.cpp
  src/selection.cpp
  src/types.cpp
)
add_library(c3::kin ALIAS c3_kin)
target_include_directories(c3_kin PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_kin PUBLIC c3::core Eigen3::Eigen)
c3_rt_target(c3_kin)
