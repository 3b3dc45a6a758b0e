c3_add_gtest(test_app SOURCES config_schema_test.cpp control_channel_test.cpp
                            control_channel_hostile_test.cpp metrics_test.cpp
                            safe_file_test.cpp LIBS c3::app)
