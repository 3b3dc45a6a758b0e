# The tools' command lines without hardware: exit codes, the refusals before any CAN
# traffic, and what c3-jitter writes (tests/programs/programs_cli_test.py).
add_test(NAME test_programs_cli
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/programs_cli_test.py
                 $<TARGET_FILE_DIR:c3-jitter> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_programs_cli PROPERTIES LABELS integration TIMEOUT 300)
