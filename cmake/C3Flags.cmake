# The one place where compiler flags for the project's own targets are set.
#
# Real-time libraries (kin, rt, hal and the comms types the RT side uses) get
#   -fno-exceptions -fno-rtti      : no hidden unwinding paths or type_info on the RT path
#   C3_WARNINGS + -Werror          : warnings are errors
# via c3_rt_target(). Non-RT code (firmware programs, parsers using nlohmann-json or
# Boost.Beast, tests) keeps exceptions but uses the same warning set via c3_host_target().
# tests/build/ proves that these flags are really on (see tests/build/CMakeLists.txt).

set(C3_WARNINGS
    -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wdouble-promotion
    -Wnon-virtual-dtor -Woverloaded-virtual -Wcast-qual -Wformat=2
    -Wimplicit-fallthrough)

set(C3_RT_FLAGS -fno-exceptions -fno-rtti)

# The RT set: warnings as errors, no exceptions, no RTTI.
function(c3_rt_target target)
  target_compile_options(${target} PRIVATE ${C3_WARNINGS} -Werror ${C3_RT_FLAGS})
  set_property(TARGET ${target} PROPERTY C3_RT_TARGET TRUE)
  # tests/build/ walks this list to prove every RT target really has the flags.
  set_property(GLOBAL APPEND PROPERTY C3_RT_TARGETS ${target})
endfunction()

# Host (non-RT) code: the same warnings as errors, exceptions allowed.
function(c3_host_target target)
  target_compile_options(${target} PRIVATE ${C3_WARNINGS} -Werror)
endfunction()

# Tests: same warnings but not -Wconversion/-Wshadow errors, because GoogleTest macros
# trip them; tests are not shipped.
function(c3_test_flags target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
endfunction()
