# Proof that the real-time rules are enforced by the compiler, not by memory.
#
# For every target registered with c3_rt_target() (kin, rt, hal, comms and any later RT
# target), and with that target's own COMPILE_OPTIONS and include directories:
#   - probes/clean.cpp must build (control: the probe set-up itself is sound);
#   - probes/throw.cpp, rtti.cpp, conversion.cpp, shadow.cpp, double_promotion.cpp must
#     fail, each with the compiler's message for that rule (so an unrelated error does not
#     count as a pass).
# And check_compile_commands.cmake proves every source of every RT target was compiled
# with all the flags (compile_commands.json).
get_property(_rt_targets GLOBAL PROPERTY C3_RT_TARGETS)
foreach(required c3_kin c3_rt c3_hal c3_comms)
  if(NOT required IN_LIST _rt_targets)
    message(FATAL_ERROR "${required} is not registered as an RT target (c3_rt_target)")
  endif()
endforeach()

# probe name -> regex the compiler's diagnostic must match (g++ 12 | clang 14 wording).
# The patterns are diagnostics, not flags: a failing build prints its command line, which
# contains the flags, so matching "-Wshadow" would pass on any error.
set(_probe_throw "exception handling disabled, use|cannot use .*throw.* with exceptions disabled")
set(_probe_rtti "cannot use .*typeid.* with .*-fno-rtti|use of typeid requires -frtti")  # quotes vary with locale
set(_probe_conversion "\\[-Werror=float-conversion\\]|\\[-Werror,-Wimplicit-float-conversion\\]")
set(_probe_shadow "\\[-Werror=shadow\\]|\\[-Werror,-Wshadow\\]")
set(_probe_double_promotion "\\[-Werror=double-promotion\\]|\\[-Werror,-Wdouble-promotion\\]")

foreach(t IN LISTS _rt_targets)
  foreach(p clean throw rtti conversion shadow double_promotion)
    set(obj flagprobe_${t}_${p})
    add_library(${obj} OBJECT EXCLUDE_FROM_ALL probes/${p}.cpp)
    target_compile_options(${obj} PRIVATE $<TARGET_PROPERTY:${t},COMPILE_OPTIONS>)
    target_include_directories(${obj} PRIVATE $<TARGET_PROPERTY:${t},INCLUDE_DIRECTORIES>)
    set(test_name build.${t}.${p})
    add_test(NAME ${test_name}
             COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target ${obj})
    # The probes drive the same build tree: never two at once.
    set_tests_properties(${test_name} PROPERTIES LABELS "build;unit" RESOURCE_LOCK c3_build_tree)
    if(NOT p STREQUAL "clean")
      set_tests_properties(${test_name} PROPERTIES PASS_REGULAR_EXPRESSION "${_probe_${p}}")
    endif()
  endforeach()
endforeach()

# Every translation unit of every RT target, with its required flags.
set(_src_lines "")
foreach(t IN LISTS _rt_targets)
  get_target_property(_srcs ${t} SOURCES)
  get_target_property(_dir ${t} SOURCE_DIR)
  foreach(s IN LISTS _srcs)
    if(s MATCHES "\\.cpp$")
      cmake_path(ABSOLUTE_PATH s BASE_DIRECTORY ${_dir} NORMALIZE OUTPUT_VARIABLE _abs)
      string(APPEND _src_lines "${t}|${_abs}\n")
    endif()
  endforeach()
endforeach()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/rt_sources.txt "${_src_lines}")
add_test(NAME build.rt_flags_in_compile_commands
         COMMAND ${CMAKE_COMMAND}
                 -DCOMPILE_COMMANDS=${CMAKE_BINARY_DIR}/compile_commands.json
                 -DSOURCES=${CMAKE_CURRENT_BINARY_DIR}/rt_sources.txt
                 "-DFLAGS=-fno-exceptions;-fno-rtti;-Werror;-Wall;-Wextra;-Wpedantic;-Wshadow;-Wconversion;-Wdouble-promotion"
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_compile_commands.cmake)
set_tests_properties(build.rt_flags_in_compile_commands PROPERTIES LABELS "build;unit")
