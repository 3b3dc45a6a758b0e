# rt core tests. test_rt_unit: pure parts and buses; test_rt_controller: the composed
# controller in simulated time; test_rt_adversarial: >= 1e6 ticks against an independent
# checker; test_rt_handoff: the lock-free hand-offs under threads (also run by the tsan
# preset). bench_rt: the RT and IK step benchmarks.
c3_add_gtest(test_rt_unit
  SOURCES interpolator_test.cpp geometry_test.cpp supervisor_test.cpp state_machine_test.cpp
          buses_test.cpp
  LIBS c3::rt)
c3_add_gtest(test_rt_controller SOURCES controller_test.cpp LIBS c3::rt)
c3_add_gtest(test_rt_adversarial SOURCES adversarial_test.cpp LIBS c3::rt TIMEOUT 1200)
c3_add_gtest(test_rt_handoff SOURCES handoff_test.cpp LIBS c3::rt LABELS "unit;tsan")
c3_add_benchmark(bench_rt SOURCES bench_rt.cpp LIBS c3::rt)

# The buses and the event sink are polymorphic classes compiled without RTTI (RT flags);
# UBSan's vptr check in the test code would need their typeinfo.
if(C3_SANITIZE MATCHES "undefined")
  foreach(t test_rt_unit test_rt_controller test_rt_adversarial test_rt_handoff)
    target_compile_options(${t} PRIVATE -fno-sanitize=vptr)
  endforeach()
endif()
