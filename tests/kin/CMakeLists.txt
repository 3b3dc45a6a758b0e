# Kinematics tests (label unit) and the kinematics benchmark.
# Orocos KDL is a test- and benchmark-only reference (C3.md). Code that links it must not
# be built with -march=native: Debian's KDL is built without AVX.
set(_kin_tests
  c3_model_test.cpp
  fk_test.cpp
  ik_test.cpp
  selection_test.cpp
  dls_test.cpp
  orientation_test.cpp
  mapping_test.cpp
)
c3_add_gtest(test_kin SOURCES ${_kin_tests} LIBS c3::kin)
target_include_directories(test_kin PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# The reach analysis needs the supervisor's clearance (rt): its own binary.
c3_add_gtest(test_kin_reach SOURCES reach_test.cpp LIBS c3::kin c3::rt)
if(orocos_kdl_FOUND)
  target_link_libraries(test_kin PRIVATE ${orocos_kdl_LIBRARIES})
  target_compile_definitions(test_kin PRIVATE C3_HAVE_KDL=1)
else()
  message(WARNING "orocos_kdl not found: the KDL comparison tests are skipped")
  target_compile_definitions(test_kin PRIVATE C3_HAVE_KDL=0)
endif()

# The c3-kin command line tool, end to end (Python's standard library only).
if(TARGET c3-kin)
  add_test(NAME test_c3_kin_cli
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/c3_kin_cli_test.py $<TARGET_FILE:c3-kin>)
  set_tests_properties(test_c3_kin_cli PROPERTIES LABELS "integration" TIMEOUT 120)
endif()

# One benchmark binary so that every ratio comes from one run (docs/kinematics.md).
c3_add_benchmark(bench_kin SOURCES bench_kin.cpp LIBS c3::kin)
if(TARGET bench_kin)
  if(orocos_kdl_FOUND)
    target_link_libraries(bench_kin PRIVATE ${orocos_kdl_LIBRARIES})
    target_compile_definitions(bench_kin PRIVATE C3_HAVE_KDL=1)
  else()
    target_compile_definitions(bench_kin PRIVATE C3_HAVE_KDL=0)
  endif()
endif()
