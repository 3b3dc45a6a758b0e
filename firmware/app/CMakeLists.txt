# c3_app: host-side building blocks of the controller programs (not RT): the TOML config
# schema, the control channel and the no-follow file helpers (safe_file.hpp). Exceptions
# allowed; never linked into RT code paths.
c3_module(app HOST
  SOURCES
    src/config_schema.cpp
    src/control_channel.cpp
    src/metrics.cpp
    src/safe_file.cpp
  PUBLIC c3::core nlohmann_json::nlohmann_json Threads::Threads Eigen3::Eigen
  PRIVATE c3::toml)
