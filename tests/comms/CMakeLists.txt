# comms tests. Recordings: the bundled ones (data/) always; the shared set
# (../shared/data/leap, or $C3_LEAP_RECORDINGS) when present.
set(_comms_defs
  C3_DATA_DIR="${CMAKE_SOURCE_DIR}/data"
  C3_SHARED_LEAP_DIR="${CMAKE_SOURCE_DIR}/../shared/data/leap")

c3_add_gtest(test_comms_validator SOURCES validator_test.cpp LIBS c3::comms LABELS "unit;tsan")
c3_add_gtest(test_comms_mailbox SOURCES mailbox_test.cpp LIBS c3::comms LABELS "unit;tsan")

c3_add_gtest(test_comms_parser SOURCES parser_test.cpp LIBS c3::comms_io nlohmann_json::nlohmann_json
             LABELS "unit")
target_compile_definitions(test_comms_parser PRIVATE ${_comms_defs})

c3_add_gtest(test_comms_udp SOURCES udp_test.cpp LIBS c3::comms_io LABELS "unit;tsan")

# The shared-memory writer runs in its own process.
add_executable(comms_shm_writer shm_writer.cpp)
target_link_libraries(comms_shm_writer PRIVATE c3::comms)
c3_test_flags(comms_shm_writer)
c3_add_gtest(test_comms_shm SOURCES shm_test.cpp LIBS c3::comms LABELS "integration;tsan")
target_compile_definitions(test_comms_shm PRIVATE C3_SHM_WRITER="$<TARGET_FILE:comms_shm_writer>")
add_dependencies(test_comms_shm comms_shm_writer)

# Sources end to end: the Leap client against c3-leap-replay over a localhost WebSocket,
# the replay, shm and UDP sources, spec strings.
c3_add_gtest(test_comms_sources SOURCES sources_test.cpp LIBS c3::comms_io LABELS "integration;tsan")
target_compile_definitions(test_comms_sources PRIVATE ${_comms_defs}
  C3_LEAP_REPLAY="$<TARGET_FILE:c3-leap-replay>"
  C3_LEAP_BRIDGE="$<TARGET_FILE:c3-leap-bridge>")
add_dependencies(test_comms_sources c3-leap-replay c3-leap-bridge)

# libFuzzer targets (clang preset: C3_FUZZ=ON), each run for a bounded time by CTest from
# a seed corpus: frames and service messages from the recordings (JSON) and valid
# datagrams written by fuzz_udp_corpus (UDP).
if(C3_FUZZ)
  set(_fuzz_time 30)
  foreach(f leap_json udp_datagram)
    add_executable(fuzz_${f} fuzz/fuzz_${f}.cpp)
    target_link_libraries(fuzz_${f} PRIVATE c3::comms_io)
    target_compile_options(fuzz_${f} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${f} PRIVATE -fsanitize=fuzzer)
    c3_test_flags(fuzz_${f})
  endforeach()
  target_link_libraries(fuzz_udp_datagram PRIVATE PkgConfig::SODIUM)
  add_executable(fuzz_udp_corpus fuzz/udp_corpus.cpp)
  target_link_libraries(fuzz_udp_corpus PRIVATE c3::comms_io)
  target_compile_definitions(fuzz_udp_corpus PRIVATE ${_comms_defs})
  c3_test_flags(fuzz_udp_corpus)

  set(_json_corpus ${CMAKE_CURRENT_BINARY_DIR}/corpus_leap_json)
  set(_udp_corpus ${CMAKE_CURRENT_BINARY_DIR}/corpus_udp_datagram)
  add_test(NAME fuzz.corpus
           COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/json
                   ${_json_corpus})
  add_test(NAME fuzz.udp_corpus COMMAND fuzz_udp_corpus ${_udp_corpus})
  set_tests_properties(fuzz.corpus fuzz.udp_corpus PROPERTIES LABELS "fuzz" FIXTURES_SETUP fuzz_corpus)
  add_test(NAME fuzz.leap_json
           COMMAND fuzz_leap_json -max_total_time=${_fuzz_time} -max_len=16384 -print_final_stats=1
                   ${_json_corpus})
  add_test(NAME fuzz.udp_datagram
           COMMAND fuzz_udp_datagram -max_total_time=${_fuzz_time} -max_len=512 -print_final_stats=1
                   ${_udp_corpus})
  set_tests_properties(fuzz.leap_json fuzz.udp_datagram PROPERTIES
    LABELS "fuzz" FIXTURES_REQUIRED fuzz_corpus TIMEOUT 300)
endif()
# --record's frames file (issue 10 item 4): a candidate writes and reads back bit for bit.
c3_add_gtest(test_comms_frame_recorder SOURCES frame_recorder_test.cpp LIBS c3::comms_io LABELS "unit")

# Hostile publishers through the real UDP, shm, Leap and replay sources (issue 30 item 7,
# ADR 0110): what was sent against what each source counted.
c3_add_gtest(test_comms_hostile SOURCES hostile_test.cpp LIBS c3::comms_io Boost::headers
             LABELS "integration")
target_compile_definitions(test_comms_hostile PRIVATE C3_SHM_WRITER="$<TARGET_FILE:comms_shm_writer>")
add_dependencies(test_comms_hostile comms_shm_writer)
