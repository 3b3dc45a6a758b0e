# c3_hal: the ServoBus interface and its implementations. RT flags (no exceptions/RTTI).
add_library(c3_hal STATIC
  src/servo_bus.cpp
  src/sim_bus.cpp
  src/mock_bus.cpp
)
add_library(c3::hal ALIAS c3_hal)
target_include_directories(c3_hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_hal PUBLIC c3::core)
c3_rt_target(c3_hal)
