// Closed-form IK: FK -> IK -> FK round trips, branch bookkeeping, singularity rules,
// statuses and the allocation guard.
#include <cmath>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

#include "kin_test_util.hpp"

namespace {

using namespace c3::kin;
using c3::kin::test::JointSampler;
using c3::kin::test::max_abs_diff;
using c3::kin::test::pos_err;
using c3::kin::test::rot_err;

constexpr int kRoundTrips = 100'000;

TEST(Ik, RoundTripsOverRandomJointsWithinRanges) {
  const ArmModel m = c3_default_model();
  JointSampler s(m, 42);
  IkResult r;
  long total = 0;
  long valid = 0;
  long found_checked = 0;
  std::size_t max_candidates = 0;
  double worst_p = 0.0;
  double worst_r = 0.0;
  for (int n = 0; n < kRoundTrips; ++n) {
    const JointArray q = s();
    const Pose target = fk_tcp(m, q);
    ASSERT_EQ(solve_ik(m, target, q, r), IkStatus::kOk) << "n=" << n;
    max_candidates = std::max(max_candidates, r.candidates.size());
    total += static_cast<long>(r.candidates.size());
    valid += r.n_valid;
    bool found = false;
    unsigned n_valid = 0;
    for (const IkCandidate& c : r.candidates) {
      // Every candidate, valid or not, is an exact solution.
      const Pose p = fk_tcp(m, c.q);
      worst_p = std::max(worst_p, pos_err(p, target));
      worst_r = std::max(worst_r, rot_err(p, target));
      EXPECT_EQ(c.valid, within_limits(m.limits, c.q));
      EXPECT_EQ(c.violations, limit_violations(m.limits, c.q));
      n_valid += c.valid ? 1U : 0U;
      if (c.valid && max_abs_diff(c.q, q) < 1e-7) {
        found = true;
        EXPECT_EQ(c.branch, branch_of(m, q));
      }
    }
    EXPECT_EQ(n_valid, r.n_valid);
    const SingularityMeasures sm = singularity_measures(m, q);
    if (sm.wrist > 1e-6 && sm.elbow > 1e-6 && sm.shoulder > 1e-6) {
      ++found_checked;
      EXPECT_TRUE(found) << "q not among candidates at n=" << n;
    }
  }
  EXPECT_LE(worst_p, 1e-9);
  EXPECT_LE(worst_r, 1e-9);
  EXPECT_LE(max_candidates, c3::kin::kMaxIkCandidates);
  EXPECT_GT(found_checked, kRoundTrips * 99 / 100);
  // For the record (C3.md measured 9.8 valid candidates on average on this model).
  std::printf("candidates/target %.2f, valid %.2f, max %zu, worst %.2e m %.2e rad\n",
              static_cast<double>(total) / kRoundTrips, static_cast<double>(valid) / kRoundTrips,
              max_candidates, worst_p, worst_r);
}

TEST(Ik, EveryBranchOnceAndEquivalentsDifferBy2Pi) {
  const ArmModel m = c3_default_model();
  JointSampler s(m, 7);
  IkResult r;
  std::array<int, kIkBranches> ever{};  // samples that returned each branch
  int all_eight = 0;                    // samples with both shoulder sides in reach
  for (int n = 0; n < 2000; ++n) {
    const JointArray q = s();
    ASSERT_EQ(solve_ik(m, fk_tcp(m, q), q, r), IkStatus::kOk);
    std::array<int, kIkBranches> seen{};
    for (const IkCandidate& c : r.candidates) {
      ++seen[c.branch];
      if (!c.valid) {
        EXPECT_NE(c.violations & 0b010111, 0) << "invalid only through J1/J2/J3/J5";
      }
    }
    for (const IkCandidate& a : r.candidates) {
      for (const IkCandidate& b : r.candidates) {
        if (&a == &b || a.branch != b.branch) {
          continue;
        }
        // Same branch: J1, J2, J3, J5 equal; J4 and J6 differ by multiples of 2 pi.
        for (std::size_t i : {0U, 1U, 2U, 4U}) {
          EXPECT_NEAR(a.q[i], b.q[i], 1e-12);
        }
        for (std::size_t i : {3U, 5U}) {
          const double k = (a.q[i] - b.q[i]) / (2 * std::numbers::pi);
          EXPECT_NEAR(k, std::round(k), 1e-9);
        }
      }
    }
    // Every branch: the sampled joints' own branch is there, and a shoulder side that is
    // within reach gives all four of its elbow x wrist branches (an invalid one once,
    // marked invalid). Each appears at most once per equivalent (2 for J4 x 3 for J6).
    EXPECT_GE(seen[branch_of(m, q)], 1) << "n=" << n;
    bool both_sides = true;
    for (const std::uint8_t side : {std::uint8_t{0}, kBranchBack}) {
      const bool reached = seen[side] + seen[side | kBranchElbowB] + seen[side | kBranchFlip] +
                               seen[side | kBranchElbowB | kBranchFlip] >
                           0;
      both_sides = both_sides && reached;
      for (const std::uint8_t b : {std::uint8_t{0}, kBranchElbowB, kBranchFlip,
                                   static_cast<std::uint8_t>(kBranchElbowB | kBranchFlip)}) {
        if (reached) {
          EXPECT_GE(seen[side | b], 1) << "n=" << n << " branch " << (side | b);
        }
      }
    }
    for (std::size_t b = 0; b < kIkBranches; ++b) {
      EXPECT_LE(seen[b], 6);
      ever[b] += seen[b] > 0 ? 1 : 0;
    }
    all_eight += both_sides ? 1 : 0;
  }
  // Over the samples every branch appears, and most targets reach both shoulder sides.
  for (std::size_t b = 0; b < kIkBranches; ++b) {
    EXPECT_GT(ever[b], 0) << "branch " << b << " never returned";
  }
  std::printf("targets with both shoulder sides in reach: %d of 2000\n", all_eight);
  EXPECT_GT(all_eight, 500);  // 1062 with this seed
}

TEST(Ik, WristSingularityKeepsJ4AndSolvesJ6) {
  const ArmModel m = c3_default_model();
  const JointArray q{0.3, -0.5, 0.4, 0.7, 0.0, -0.2};  // q5 = 0
  const Pose target = fk_tcp(m, q);
  for (double q4_now : {-1.0, 0.0, 0.7, 2.5}) {
    JointArray ref = q;
    ref[3] = q4_now;
    IkResult r;
    ASSERT_EQ(solve_ik(m, target, ref, r), IkStatus::kOk);
    EXPECT_NE(r.singular & kSingularWrist, 0);
    bool kept = false;
    for (const IkCandidate& c : r.candidates) {
      EXPECT_LT(pos_err(fk_tcp(m, c.q), target), 1e-12);
      EXPECT_LT(rot_err(fk_tcp(m, c.q), target), 1e-12);
      EXPECT_TRUE(std::isfinite(c.q[3]) && std::isfinite(c.q[5]));
      if (c.valid && (c.branch & kBranchFlip) == 0 && std::abs(c.q[3] - q4_now) < 1e-12) {
        kept = true;
        // q4 + q6 is what the pose fixes (both turn about the same axis, same sign).
        EXPECT_NEAR(wrap_pi(c.q[3] + c.q[5] - (q[3] + q[5])), 0.0, 1e-12);
      }
    }
    EXPECT_TRUE(kept) << "q4_now=" << q4_now;
  }
  // Epson zero itself is wrist-singular: the IK must return it for q_ref = 0.
  IkResult r;
  ASSERT_EQ(solve_ik(m, fk_tcp(m, JointArray{}), JointArray{}, r), IkStatus::kOk);
  bool zero = false;
  for (const IkCandidate& c : r.candidates) {
    zero = zero || (c.valid && max_abs_diff(c.q, JointArray{}) < 1e-12);
  }
  EXPECT_TRUE(zero);
}

TEST(Ik, ShoulderSingularityKeepsJ1) {
  const ArmModel m = c3_default_model();
  // Find q3 that puts the wrist centre on the J1 axis for q2 = 30 deg (C3.md).
  double lo = deg2rad(50.0);
  double hi = deg2rad(58.0);
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (wrist_centre(m, JointArray{0, deg2rad(30.0), mid, 0, 0.5, 0}).x() > 0 ? lo : hi) = mid;
  }
  const JointArray q{0.4, deg2rad(30.0), lo, 0.3, 0.8, -0.1};
  const Vec3 wc = wrist_centre(m, q);
  ASSERT_LT(std::hypot(wc.x(), wc.y()), kShoulderSingularEps);
  const Pose target = fk_tcp(m, q);
  for (double q1_now : {-1.2, 0.4, 1.0}) {
    JointArray ref = q;
    ref[0] = q1_now;
    IkResult r;
    ASSERT_EQ(solve_ik(m, target, ref, r), IkStatus::kOk);
    EXPECT_NE(r.singular & kSingularShoulder, 0);
    bool kept = false;
    for (const IkCandidate& c : r.candidates) {
      EXPECT_LT(pos_err(fk_tcp(m, c.q), target), 1e-12);
      EXPECT_LT(rot_err(fk_tcp(m, c.q), target), 1e-12);
      if ((c.branch & kBranchBack) == 0) {
        EXPECT_NEAR(c.q[0], q1_now, 1e-12);
        kept = kept || c.valid;
      }
    }
    EXPECT_TRUE(kept);
  }
}

TEST(Ik, ElbowStretchedAndOutOfReach) {
  const ArmModel m = c3_default_model();
  const JointArray q{0.2, -0.3, deg2rad(90.0), 0.4, 0.6, 0.1};  // stretched
  IkResult r;
  ASSERT_EQ(solve_ik(m, fk_tcp(m, q), q, r), IkStatus::kOk);
  EXPECT_NE(r.singular & kSingularElbow, 0);
  bool found = false;
  for (const IkCandidate& c : r.candidates) {
    EXPECT_LT(pos_err(fk_tcp(m, c.q), fk_tcp(m, q)), 1e-9);
    found = found || (c.valid && max_abs_diff(c.q, q) < 1e-6);
  }
  EXPECT_TRUE(found);

  // 1 mm beyond the stretched arm: unreachable, no candidates, status says so.
  Pose far = fk_tcp(m, JointArray{0, 0, deg2rad(90.0), 0, 0, 0});
  far.t.z() += 0.001;  // z_B: along the stretched arm
  ASSERT_EQ(solve_ik(m, far, JointArray{}, r), IkStatus::kUnreachable);
  EXPECT_TRUE(r.candidates.empty());
}

TEST(Ik, NoValidCandidateWhenOnlyOutsideRanges) {
  const ArmModel m = c3_default_model();
  // Wrist centre straight below the J2 axis and close to the base: needs J3 folded beyond
  // its range (q3 < -51 deg or > 225 deg) on every branch.
  JointArray q{0, 0, deg2rad(-120.0), 0, 0.5, 0};
  IkResult r;
  ASSERT_EQ(solve_ik(m, fk_tcp(m, q), JointArray{}, r), IkStatus::kNoValidCandidate);
  EXPECT_EQ(r.n_valid, 0);
  EXPECT_FALSE(r.candidates.empty());
  for (const IkCandidate& c : r.candidates) {
    EXPECT_FALSE(c.valid);
    EXPECT_NE(c.violations, 0);
  }
}

TEST(Ik, InvalidInputIsRefusedAndClearsTheResult) {
  const ArmModel m = c3_default_model();
  IkResult r;
  ASSERT_EQ(solve_ik(m, fk_tcp(m, JointArray{0, 0, 0, 0, 0.5, 0}), JointArray{}, r), IkStatus::kOk);
  Pose bad = fk_tcp(m, JointArray{});
  bad.t.x() = std::nan("");
  EXPECT_EQ(solve_ik(m, bad, JointArray{}, r), IkStatus::kInvalidInput);
  EXPECT_TRUE(r.candidates.empty());
  EXPECT_EQ(r.status, IkStatus::kInvalidInput);
  bad = fk_tcp(m, JointArray{});
  bad.R.col(1) *= 1.01;  // not orthonormal
  EXPECT_EQ(solve_ik(m, bad, JointArray{}, r), IkStatus::kInvalidInput);
  bad = fk_tcp(m, JointArray{});
  bad.R.col(0) = -bad.R.col(0);  // a reflection
  EXPECT_EQ(solve_ik(m, bad, JointArray{}, r), IkStatus::kInvalidInput);
  EXPECT_EQ(solve_ik(m, fk_tcp(m, JointArray{}), JointArray{INFINITY, 0, 0, 0, 0, 0}, r),
            IkStatus::kInvalidInput);
  EXPECT_STREQ(to_string(IkStatus::kUnreachable), "unreachable");
}

TEST(Ik, ToolOffsetIsInvertedExactly) {
  ArmModel m = c3_default_model();
  m.tool = Pose{rotation_exp(Vec3(0.1, 0.5, -0.2)), Vec3(0.02, -0.01, 0.11)};
  JointSampler s(m, 11);
  IkResult r;
  for (int n = 0; n < 3000; ++n) {
    const JointArray q = s();
    const Pose target = fk_tcp(m, q);
    ASSERT_EQ(solve_ik(m, target, q, r), IkStatus::kOk);
    bool found = false;
    for (const IkCandidate& c : r.candidates) {
      EXPECT_LT(pos_err(fk_tcp(m, c.q), target), 1e-9);
      EXPECT_LT(rot_err(fk_tcp(m, c.q), target), 1e-9);
      found = found || max_abs_diff(c.q, q) < 1e-7;
    }
    const SingularityMeasures sm = singularity_measures(m, q);
    if (sm.min() > 1e-6) {
      EXPECT_TRUE(found);
    }
  }
}

TEST(Ik, DoesNotAllocate) {
  const ArmModel m = c3_default_model();
  JointSampler s(m, 13);
  IkResult r;
  for (int n = 0; n < 200; ++n) {
    const JointArray q = s();
    const Pose t = fk_tcp(m, q);
    c3::test::NoAllocGuard g;
    (void)solve_ik(m, t, q, r);
    (void)branch_of(m, q);
  }
}

}  // namespace
