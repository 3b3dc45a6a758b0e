# c3-teleop: its configuration, the simulation report on the bundled recordings, and the
# program itself (exit codes, bus load, live runs driven through c3-ctl).
c3_add_gtest(test_teleop_config SOURCES teleop_config_test.cpp LIBS c3_teleop_lib)
target_compile_definitions(test_teleop_config PRIVATE C3_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

c3_add_gtest(test_teleop_tracking SOURCES tracking_report_test.cpp LIBS c3_teleop_lib)
c3_add_gtest(test_teleop_jog SOURCES jog_command_test.cpp LIBS c3_teleop_lib)
c3_add_gtest(test_teleop_sim_io SOURCES sim_io_command_test.cpp LIBS c3_teleop_lib)
c3_add_gtest(test_teleop_ui_message SOURCES ui_message_test.cpp LIBS c3_teleop_lib)
c3_add_gtest(test_teleop_ui_server SOURCES ui_server_test.cpp ui_scene_test.cpp LIBS c3_teleop_lib
             TIMEOUT 120)
c3_add_gtest(test_teleop_session_analysis SOURCES session_analysis_test.cpp
             LIBS c3_teleop_lib nlohmann_json::nlohmann_json LABELS integration)
target_compile_definitions(test_teleop_session_analysis PRIVATE C3_DATA_DIR="${CMAKE_SOURCE_DIR}/data")

c3_add_gtest(test_teleop_sim SOURCES sim_report_test.cpp LIBS c3_teleop_lib nlohmann_json::nlohmann_json
             LABELS "integration;slow" TIMEOUT 1200)
target_compile_definitions(test_teleop_sim PRIVATE C3_DATA_DIR="${CMAKE_SOURCE_DIR}/data")
# COST (about its seconds under ASan): CTest starts the longest tests first, so that on a
# fresh clone (no timing history) they do not start last and stretch the run.
set_tests_properties(test_teleop_sim PROPERTIES COST 500)

add_test(NAME test_teleop_cli
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE_DIR:c3-teleop>
                 ${CMAKE_SOURCE_DIR})
set_tests_properties(test_teleop_cli PROPERTIES LABELS integration TIMEOUT 600)

# Configuration and load errors at the command line (exit codes, stderr); no live run.
add_test(NAME test_teleop_config_cli
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/config_cli_test.sh $<TARGET_FILE_DIR:c3-teleop>
                 ${CMAKE_SOURCE_DIR})
set_tests_properties(test_teleop_config_cli PROPERTIES LABELS integration TIMEOUT 300)
# Session folders from someone else (issue 30, ADR 0108): symlinks, FIFOs, /dev/zero,
# wrong-typed session.json fields, ../ paths, bad times, a missing config, inf q_act, and
# --record into an existing folder; exit codes, messages, the outside files unchanged.
add_test(NAME test_teleop_hostile_session
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/hostile_session_test.py
                 $<TARGET_FILE_DIR:c3-teleop> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_teleop_hostile_session PROPERTIES LABELS integration TIMEOUT 900)
# docs/operator.md's quick start as written (issue 28 item 3): servo-on, status, the page,
# e-stop, reset, a session that lasts past two loops of the replay (exit 77: the host
# stalled it past its slip budget; CTest reports that as skipped).
add_test(NAME test_teleop_quick_start
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/quick_start_test.py
                 $<TARGET_FILE_DIR:c3-teleop> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_teleop_quick_start PROPERTIES LABELS integration TIMEOUT 300
                     SKIP_RETURN_CODE 77)
# A live c3-teleop stopped with SIGSTOP for 1.2 s must fault on its slip budget (exit 77:
# the host itself stalled it for too long to tell; CTest reports that as skipped).
add_test(NAME test_teleop_stall
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/stall_test.sh $<TARGET_FILE_DIR:c3-teleop>
                 ${CMAKE_SOURCE_DIR})
set_tests_properties(test_teleop_stall PROPERTIES LABELS integration TIMEOUT 120
                     SKIP_RETURN_CODE 77)
# scripts/synth_inputs.py: the synthetic recordings are written (deterministically) into
# the build dir, and the short steps recording runs through the controller's report with
# every frame accepted, both arms evaluated and no violation.
add_test(NAME test_teleop_synth
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/synth_test.sh $<TARGET_FILE_DIR:c3-teleop>
                 ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/synth)
set_tests_properties(test_teleop_synth PROPERTIES LABELS "integration;slow" TIMEOUT 600 COST 90)
# A whole operator's session on the virtual CANopen bus (issue 10): home, engage,
# teleoperate, grip, controlled stop, e-stop, reset, servo off; the state sequence and the
# CiA 402 / 401 traffic of its candump log (kept in the build dir: session/).
add_test(NAME test_teleop_session
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/session_test.sh $<TARGET_FILE_DIR:c3-teleop>
                 ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/session)
set_tests_properties(test_teleop_session PROPERTIES LABELS integration TIMEOUT 600 COST 60)
# The operator page's server (issue 12): the page, the status stream, actions and their
# token, the e-stop without one, and bad clients, against a live c3-teleop on SimBus.
add_test(NAME test_teleop_ui
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/ui_test.py $<TARGET_FILE_DIR:c3-teleop>
                 ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/ui)
set_tests_properties(test_teleop_ui PROPERTIES LABELS integration TIMEOUT 300)
# The operator page in a real browser (issue 12): Debian's chromium headless through
# chromedriver (W3C WebDriver; WebGL on SwiftShader), against a live c3-teleop on SimBus: the
# page goes live, its 3D view holds both arms, the state shown follows c3-ctl, actions need
# the token, the e-stop does not; screenshots in browser/. Fails if chromium or chromedriver
# is missing (scripts/setup.sh installs them).
add_test(NAME test_teleop_ui_browser
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/ui_browser_test.py $<TARGET_FILE_DIR:c3-teleop>
                 ${CMAKE_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/browser)
set_tests_properties(test_teleop_ui_browser PROPERTIES LABELS integration TIMEOUT 300)
# report.html (issue 12 item 4): c3-teleop --report on three-claps, the file opened from the
# disk (file://) in headless chromium: the 3D view holds both arms, seeking the timeline
# moves the arms drawn and the state shown to that frame, a scrub back leaves the charts
# with nothing later, play runs on; without three.js a warning and a page that still plays.
# Screenshots in report-browser/. Fails if chromium or chromedriver is missing.
add_test(NAME test_teleop_report_browser
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/report_browser_test.py
                 $<TARGET_FILE_DIR:c3-teleop> ${CMAKE_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/report-browser)
set_tests_properties(test_teleop_report_browser PROPERTIES LABELS integration TIMEOUT 600)
