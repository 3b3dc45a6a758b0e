# Test support: the allocation guard. OBJECT library so that its malloc/operator new
# replacements are always linked into the test binary (a static archive member that
# nothing references would be dropped).
add_library(c3_alloc_guard OBJECT src/alloc_guard.cpp)
target_include_directories(c3_alloc_guard PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(c3_alloc_guard PUBLIC GTest::gtest Eigen3::Eigen)
