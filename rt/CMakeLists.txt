# c3_rt: the real-time core. RT flags (no exceptions/RTTI, warnings as errors).
c3_module(rt RT
  SOURCES
    src/clearance.cpp
    src/clock.cpp
    src/host_check.cpp
    src/controller.cpp
    src/events.cpp
    src/executive.cpp
    src/geometry.cpp
    src/gripper.cpp
    src/ik_step.cpp
    src/interpolator.cpp
    src/jerk_profile.cpp
    src/jog.cpp
    src/safety_io.cpp
    src/joint_move.cpp
    src/live_runtime.cpp
    src/sim_driver.cpp
    src/state_machine.cpp
    src/supervisor.cpp
    src/telemetry.cpp
  PUBLIC c3::core c3::kin c3::hal c3::comms Threads::Threads)
