c3_add_gtest(test_core SOURCES alloc_guard_test.cpp core_test.cpp LIBS c3::core c3::rt Eigen3::Eigen
             LABELS "unit;tsan")
