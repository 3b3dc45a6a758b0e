# c3_app: host-side building blocks of the controller programs (not RT): the TOML config
# schema and the control channel. Exceptions allowed; never linked into RT code paths.
add_library(c3_app STATIC
  src/config_schema.cpp
  src/control_channel.cpp
  src/metrics.cpp
)
add_library(c3::app ALIAS c3_app)
target_include_directories(c3_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_app PUBLIC c3::core nlohmann_json::nlohmann_json Threads::Threads Eigen3::Eigen
                      PRIVATE c3::toml)
c3_host_target(c3_app)
