c3_add_gtest(test_kin SOURCES c3_model_test.cpp LIBS c3::kin)
