# Tests. Every test binary links the allocation guard and GoogleTest; CTest labels:
#   unit         fast, pure, deterministic
#   integration  several modules or processes together
#   build        compile-flag probes (they invoke the build system)
#   vm           real SocketCAN inside a qemu guest
#   fuzz         bounded libFuzzer runs (clang preset)
#   tsan         tests meant to run under ThreadSanitizer (the tsan test preset filters on it)
#   slow         minutes under a sanitizer: dev runs them, the clang test preset skips them
#   soak         the adversarial soak shards (tests/rt): dev and clang run their half each
# No test asserts a wall time (the machine is shared); speed lives in bench/.
# c3_add_gtest(<name> SOURCES ... [LIBS ...] [LABELS ...] [TIMEOUT s])
function(c3_add_gtest name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} c3_alloc_guard GTest::gtest GTest::gtest_main)
  c3_test_flags(${name})
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  # One CTest test per binary (gtest_discover_tests in CMake 3.25 cannot carry more
  # than one label). GoogleTest's output names the failing case.
  add_test(NAME ${name} COMMAND ${name} --gtest_color=no)
  set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT})
  if("tsan" IN_LIST ARG_LABELS)
    add_dependencies(tsan_tests ${name})
  endif()
endfunction()

# `tsan_tests` builds what the tsan test preset runs (the tests labelled tsan and the
# programs they start), so the tsan build in scripts/test-all.sh skips everything else.
add_custom_target(tsan_tests)

# c3_add_benchmark(<name> SOURCES ... [LIBS ...]): a Google Benchmark binary in bin/.
# Benchmarks are not tests; run them from the release preset (docs/development.md).
function(c3_add_benchmark name)
  if(NOT C3_BUILD_BENCHMARKS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark)
  c3_test_flags(${name})
endfunction()

add_subdirectory(support)
add_subdirectory(build)
# Every other folder with a CMakeLists.txt is a module's tests (kin, rt, hal, comms, ...).
file(GLOB _c3_test_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT _c3_test_dirs)
foreach(d IN LISTS _c3_test_dirs)
  get_filename_component(_name ${d} NAME)
  if(IS_DIRECTORY ${d} AND EXISTS ${d}/CMakeLists.txt AND NOT _name MATCHES "^(support|build)$")
    add_subdirectory(${d})
  endif()
endforeach()
