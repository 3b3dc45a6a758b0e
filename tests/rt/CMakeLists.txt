# rt core tests. test_rt_unit: pure parts and buses; test_rt_controller: the composed
# controller in simulated time; test_rt_adversarial: >= 1e6 ticks against an independent
# checker; test_rt_handoff: the lock-free hand-offs under threads (also run by the tsan
# preset). bench_rt: the RT and IK step benchmarks.
c3_add_gtest(test_rt_unit
  SOURCES interpolator_test.cpp jerk_profile_test.cpp geometry_test.cpp supervisor_test.cpp state_machine_test.cpp
          buses_test.cpp controller_stages_test.cpp supervisor_stages_test.cpp
          ik_step_stages_test.cpp joint_move_test.cpp safety_io_test.cpp gripper_stages_test.cpp
  LIBS c3::rt)
c3_add_gtest(test_rt_controller SOURCES controller_test.cpp bus_refusal_test.cpp move_home_test.cpp
          per_arm_servo_test.cpp jog_test.cpp safety_inputs_test.cpp gripper_test.cpp LIBS c3::rt)
# C3_ASSERT in a TU compiled with NDEBUG (as a release build): default-mode death tests and
# the Controller's Fault on a failed assert. Its own binary: NDEBUG stays out of the others.
c3_add_gtest(test_rt_assert SOURCES assert_test.cpp LIBS c3::rt)
# Fault entry -> quick stop on MockBus, SimBus and the CANopen master (issue 15 item 2).
c3_add_gtest(test_rt_quick_stop SOURCES quick_stop_test.cpp LIBS c3::rt c3::canopen)
# The periodic executive on a real thread (1 ms period, a cycle that blocks for 60 ms):
# lower bounds on missed releases only, so a slow host cannot fail it.
c3_add_gtest(test_rt_executive SOURCES executive_test.cpp LIBS c3::rt)
# The adversarial run links an optimised (-O2) build of the RT, kin, hal and comms sources,
# still with the preset's sanitizers, so that >= 1e6 ticks stay fast in the Debug presets.
set(_c3_opt_sources "")
foreach(lib c3_rt c3_kin c3_hal c3_comms)
  get_target_property(_src ${lib} SOURCES)
  get_target_property(_dir ${lib} SOURCE_DIR)
  foreach(f IN LISTS _src)
    list(APPEND _c3_opt_sources ${_dir}/${f})
  endforeach()
endforeach()
add_library(c3_rt_opt STATIC ${_c3_opt_sources})
target_include_directories(c3_rt_opt PUBLIC ${PROJECT_SOURCE_DIR}/rt/include ${PROJECT_SOURCE_DIR}/kin/include
                                            ${PROJECT_SOURCE_DIR}/hal/include ${PROJECT_SOURCE_DIR}/comms/include)
target_link_libraries(c3_rt_opt PUBLIC c3::core Eigen3::Eigen Threads::Threads)
target_compile_options(c3_rt_opt PRIVATE ${C3_WARNINGS} -Werror ${C3_RT_FLAGS} -O2)
c3_add_gtest(test_rt_adversarial SOURCES adversarial_test.cpp LIBS c3_rt_opt TIMEOUT 1200)
target_compile_options(test_rt_adversarial PRIVATE -O2)
# The soak (label soak): Adversarial.Soak in shards of 2.5e6 ticks, each a CTest test of
# its own so that they run in parallel. 1e7 ticks per CI run, split over the two presets
# that run everything: g++ (dev) shards 0-1, clang shards 2-3 (other seeds).
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(_c3_soak_shards 2 3)
else()
  set(_c3_soak_shards 0 1)
endif()
foreach(i IN LISTS _c3_soak_shards)
  add_test(NAME test_rt_adversarial_soak_${i}
           COMMAND test_rt_adversarial --gtest_filter=Adversarial.Soak --gtest_color=no)
  set_tests_properties(test_rt_adversarial_soak_${i} PROPERTIES LABELS soak TIMEOUT 1800 COST 90
                       ENVIRONMENT C3_SOAK_SHARD=${i})
endforeach()
c3_add_gtest(test_rt_handoff SOURCES handoff_test.cpp LIBS c3::rt LABELS "unit;tsan")
c3_add_benchmark(bench_rt SOURCES bench_rt.cpp LIBS c3::rt)

# The real Leap recordings through the whole chain: the bundled ones (data/) always, the
# others from ../shared/data/leap (fails without it when CI=true, skips elsewhere).
find_package(nlohmann_json CONFIG REQUIRED)
c3_add_gtest(test_rt_recordings SOURCES recordings_test.cpp LIBS c3_rt_opt nlohmann_json::nlohmann_json
             ZLIB::ZLIB LABELS "integration")
target_compile_options(test_rt_recordings PRIVATE -O2)
set_tests_properties(test_rt_recordings PROPERTIES COST 130)  # started early (tests/teleop)
target_compile_definitions(test_rt_recordings PRIVATE C3_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
  C3_LEAP_DATA_DIR_1="${PROJECT_SOURCE_DIR}/../shared/data/leap" C3_LEAP_DATA_DIR_2="/work/shared/data/leap")
