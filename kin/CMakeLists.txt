# c3_kin: pure kinematics of the Epson C3 (no I/O, no globals). RT flags.
c3_module(kin RT
  SOURCES
    src/c3_model.cpp
    src/cell.cpp
    src/reach.cpp
    src/dls.cpp
    src/fk.cpp
    src/ik.cpp
    src/jacobian.cpp
    src/mapping.cpp
    src/orientation.cpp
    src/selection.cpp
    src/types.cpp
    src/warnings.cpp
  PUBLIC c3::core Eigen3::Eigen)
