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

# c3-kin's URDF: read back by urdfdom and kdl_parser (FK against kin, collision shapes
# against the supervisor's capsules), and checked by check_urdf (docs/urdf.md).
if(TARGET c3_urdf AND orocos_kdl_FOUND AND urdfdom_FOUND AND C3_KDL_PARSER_LIBRARY
   AND C3_KDL_PARSER_INCLUDE_DIR AND C3_TINYXML_LIBRARY AND C3_TINYXML2_LIBRARY)
  c3_add_gtest(test_urdf SOURCES urdf_test.cpp
               LIBS c3::urdf ${orocos_kdl_LIBRARIES} ${C3_KDL_PARSER_LIBRARY}
                    ${urdfdom_LIBRARIES} ${C3_TINYXML_LIBRARY} ${C3_TINYXML2_LIBRARY})
  target_include_directories(test_urdf SYSTEM PRIVATE ${C3_KDL_PARSER_INCLUDE_DIR}
                             ${urdfdom_INCLUDE_DIRS})
else()
  message(WARNING "kdl_parser, urdfdom or KDL not found (scripts/setup.sh): test_urdf skipped")
endif()
if(TARGET c3-kin AND TARGET c3-teleop)
  if(C3_CHECK_URDF)
    # From the whole default config c3-teleop prints (what the Debian package installs).
    add_test(NAME test_c3_kin_check_urdf
             COMMAND sh -c "'$<TARGET_FILE:c3-teleop>' --print-config > urdf_teleop.toml && '$<TARGET_FILE:c3-kin>' urdf --config urdf_teleop.toml -o c3_cell.urdf && '${C3_CHECK_URDF}' c3_cell.urdf"
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(test_c3_kin_check_urdf PROPERTIES LABELS "integration" TIMEOUT 120)
  else()
    message(WARNING "check_urdf not found (liburdfdom-tools, scripts/setup.sh): test_c3_kin_check_urdf skipped")
  endif()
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
