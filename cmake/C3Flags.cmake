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

# A module library: c3_<name> (static) with the alias c3::<name>, its include/ folder as
# public headers, and the RT or the host flag set above.
#   c3_module(<name> RT|HOST SOURCES <files...> [PUBLIC <libs...>] [PRIVATE <libs...>])
function(c3_module name kind)
  cmake_parse_arguments(M "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  set(t c3_${name})
  add_library(${t} STATIC ${M_SOURCES})
  add_library(c3::${name} ALIAS ${t})
  target_include_directories(${t} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${t} PUBLIC ${M_PUBLIC} PRIVATE ${M_PRIVATE})
  if(kind STREQUAL "RT")
    c3_rt_target(${t})
  elseif(kind STREQUAL "HOST")
    c3_host_target(${t})
  else()
    message(FATAL_ERROR "c3_module(${name}): kind must be RT or HOST, not '${kind}'")
  endif()
endfunction()
