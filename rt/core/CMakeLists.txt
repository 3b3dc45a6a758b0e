# c3_core: header-only foundation shared by every module: the system configuration
# (sizes and task table), the error-value types and fixed-capacity containers.
add_library(c3_core INTERFACE)
add_library(c3::core ALIAS c3_core)
target_include_directories(c3_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(c3_core INTERFACE cxx_std_20)
