# c3_rt: the real-time core. RT flags (no exceptions/RTTI, warnings as errors).
add_library(c3_rt STATIC
  src/clock.cpp
  src/host_check.cpp
  src/controller.cpp
  src/events.cpp
  src/executive.cpp
  src/geometry.cpp
  src/ik_step.cpp
  src/interpolator.cpp
  src/live_runtime.cpp
  src/sim_driver.cpp
  src/state_machine.cpp
  src/supervisor.cpp
  src/telemetry.cpp
)
add_library(c3::rt ALIAS c3_rt)
target_include_directories(c3_rt PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_rt PUBLIC c3::core c3::kin c3::hal c3::comms Threads::Threads)
c3_rt_target(c3_rt)
