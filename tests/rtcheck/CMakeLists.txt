# c3-rtcheck. test_rtcheck_audit: the host audit's verdicts on fake /sys and /proc trees
# (host_audit_test.cpp). test_rtcheck_cli: the real binary on this host prints every check
# and its --json parses with every id (never a verdict: CI hosts differ).
c3_add_gtest(test_rtcheck_audit SOURCES host_audit_test.cpp LIBS c3_rtcheck_lib)
add_test(NAME test_rtcheck_cli
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/rtcheck_cli_test.py
                 $<TARGET_FILE:c3-rtcheck>)
set_tests_properties(test_rtcheck_cli PROPERTIES LABELS integration TIMEOUT 120)
