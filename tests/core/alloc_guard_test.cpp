// The allocation guard's own tests: it must catch every way RT code could allocate by
// accident, stay quiet on fixed-size work, and count per thread.
#include "c3/test/alloc_guard.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cstdlib>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

namespace {

// Keeps the optimiser from eliding an allocation whose result is unused
// (C++14 allows new/delete pairs to be removed).
template <class T>
void escape(T&& v) {
  asm volatile("" : : "g"(&v) : "memory");
}

using c3::test::AllocCounter;
using c3::test::NoAllocGuard;

TEST(AllocGuard, SeesPlainMalloc) {
  AllocCounter c(false);
  void* volatile p = std::malloc(64);
  std::free(p);
  EXPECT_GE(c.count(), 1U) << "mechanism " << c3::test::alloc_guard_mechanism();
}

TEST(AllocGuard, CatchesVectorGrowth) {
  std::vector<int> v;
  v.reserve(4);
  for (int i = 0; i < 4; ++i) {
    v.push_back(i);  // within capacity: no allocation
  }
  {
    AllocCounter quiet(false);
    v[0] = 7;
    EXPECT_EQ(quiet.count(), 0U);
  }
  AllocCounter c(false);
  for (int i = 0; i < 100; ++i) {
    v.push_back(i);
  }
  escape(v);
  EXPECT_GE(c.count(), 1U);
}

TEST(AllocGuard, CatchesString) {
  AllocCounter c(false);
  std::string s(100, 'x');  // beyond the small-string buffer
  escape(s);
  EXPECT_GE(c.count(), 1U);
}

TEST(AllocGuard, CatchesDynamicEigenMatrixByCounting) {
  AllocCounter c(false);  // Eigen's own check off: the counter alone must see it
  Eigen::MatrixXd m = Eigen::MatrixXd::Identity(6, 6);
  escape(m);
  EXPECT_GE(c.count(), 1U);
}

#if defined(EIGEN_RUNTIME_NO_MALLOC) && !defined(NDEBUG)
TEST(AllocGuardDeathTest, EigenRuntimeNoMallocAssertsAtTheCulprit) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(
      {
        AllocCounter c(true);
        Eigen::MatrixXd m(6, 6);
        escape(m);
      },
      "is_malloc_allowed");
}
#endif

TEST(AllocGuard, CatchesStdFunctionCapture) {
  std::array<double, 16> big{};
  big[3] = 1.0;
  AllocCounter c(false);
  std::function<double()> f = [big] { return big[3]; };  // too big for the small buffer
  escape(f);
  EXPECT_GE(c.count(), 1U);
}

TEST(AllocGuard, CatchesNewAndAlignedNew) {
  struct alignas(64) Wide {
    double v[8];
  };
  AllocCounter c(false);
  auto* a = new int(3);
  auto* w = new Wide{};
  escape(a);
  escape(w);
  delete a;
  delete w;
  EXPECT_GE(c.count(), 2U);
}

TEST(AllocGuard, QuietOnFixedSizeWork) {
  NoAllocGuard g;
  Eigen::Matrix<double, 6, 6> j = Eigen::Matrix<double, 6, 6>::Identity();
  Eigen::Matrix<double, 6, 1> x = Eigen::Matrix<double, 6, 1>::Constant(0.5);
  Eigen::Matrix<double, 6, 1> y = j.ldlt().solve(x);
  std::array<double, 12> a{};
  for (std::size_t i = 0; i < a.size(); ++i) {
    a[i] = y[static_cast<Eigen::Index>(i % 6)] * 2.0;
  }
  escape(a);
  EXPECT_EQ(g.count(), 0U);
}

TEST(AllocGuard, CountsPerThread) {
  AllocCounter c(false);
  std::thread other([] {
    std::vector<int> v(1000, 1);
    escape(v);
  });  // creating the thread allocates on this thread; measure after it
  const auto after_spawn = c.count();
  other.join();
  // The 1000-int vector was allocated on the other thread and must not show here
  // beyond what spawning/joining itself cost on this thread.
  EXPECT_EQ(c.count(), after_spawn);
}

TEST(AllocGuard, NoAllocGuardReportsAFailure) {
  EXPECT_NONFATAL_FAILURE(
      {
        NoAllocGuard g;
        std::vector<double> v(32, 1.0);
        escape(v);
      },
      "heap allocation");
}

}  // namespace
