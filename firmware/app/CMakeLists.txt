# c3_app: host-side building blocks of the controller programs (not RT): the TOML config
# schema and the control channel. Exceptions allowed; never linked into RT code paths.
c3_module(app HOST
  SOURCES
    src/config_schema.cpp
    src/control_channel.cpp
    src/metrics.cpp
  PUBLIC c3::core nlohmann_json::nlohmann_json Threads::Threads Eigen3::Eigen
  PRIVATE c3::toml)
