// Branch selection: speed weighting, reachability, hysteresis, statuses, continuity through
// a wrist singularity, and the allocation guard.
#include <cmath>

#include <gtest/gtest.h>

#include "c3/test/alloc_guard.hpp"

#include "kin_test_util.hpp"

namespace {

using namespace c3::kin;
using c3::Result;
using c3::kin::test::max_abs_diff;

IkCandidate cand(const JointArray& q, std::uint8_t branch, bool valid = true) {
  return IkCandidate{q, branch, static_cast<std::uint8_t>(valid ? 0 : 1), valid};
}

IkResult result_of(std::initializer_list<IkCandidate> cs) {
  IkResult r;
  for (const IkCandidate& c : cs) {
    EXPECT_TRUE(r.candidates.push_back(c));
    r.n_valid = static_cast<std::uint8_t>(r.n_valid + (c.valid ? 1 : 0));
  }
  r.status = r.n_valid > 0 ? IkStatus::kOk : IkStatus::kNoValidCandidate;
  return r;
}

TEST(Selector, ConfigValidation) {
  SelectorConfig c;
  EXPECT_TRUE(c.validate().ok());
  c.speed_fraction = 0.0;
  EXPECT_EQ(c.validate().key, "selector.speed_fraction");
  c = SelectorConfig{};
  c.speed_fraction = 1.5;
  EXPECT_EQ(c.validate().key, "selector.speed_fraction");
  c = SelectorConfig{};
  c.sum_weight = -1.0;
  EXPECT_EQ(c.validate().key, "selector.sum_weight");
  c = SelectorConfig{};
  c.hysteresis_s = std::nan("");
  EXPECT_EQ(c.validate().key, "selector.hysteresis_ms");
  c = SelectorConfig{};
  c.hysteresis_ratio = 1.0;
  EXPECT_EQ(c.validate().key, "selector.hysteresis_ratio");
}

TEST(Selector, WeighsJointSpeedNotPlainAngle) {
  const ArmModel m = c3_default_model();
  BranchSelector sel(m, SelectorConfig{});
  const JointArray now{};
  // A moves J1 (450 deg/s) by 0.10 rad: 12.7 ms. B moves J6 (720 deg/s) by 0.14 rad:
  // 11.1 ms. The seed's sum |dq| would pick A; the time-optimal cost picks B.
  const IkResult r = result_of({cand({0.10, 0, 0, 0, 0, 0}, 0), cand({0, 0, 0, 0, 0, 0.14}, 1)});
  const auto s = sel.select(r, now, 1.0);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value().index, 1U);
  EXPECT_NEAR(s.value().required_time, 0.14 / m.limits.qd_max[5], 1e-15);
  EXPECT_FALSE(s.value().branch_changed);
}

TEST(Selector, UnreachableIsAStatusAndKeepsState) {
  const ArmModel m = c3_default_model();
  SelectorConfig cfg;
  BranchSelector sel(m, cfg);
  const JointArray now{};
  ASSERT_TRUE(sel.select(result_of({cand({0.001, 0, 0, 0, 0, 0}, 2)}), now, 0.01).ok());
  EXPECT_EQ(sel.branch(), 2);
  // J1 by 0.1 rad needs 12.7 ms at full speed; a 10 ms segment at 2/3 speed allows 6.7 ms.
  const IkResult far = result_of({cand({0.1, 0, 0, 0, 0, 0}, 5), cand({0, 0, 0, 0.2, 0, 0}, 2)});
  const auto s = sel.select(far, now, 0.010);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error(), SelectStatus::kUnreachable);
  EXPECT_EQ(sel.diagnostics().n_valid, 2);
  EXPECT_EQ(sel.diagnostics().n_reachable, 0);
  EXPECT_NEAR(sel.diagnostics().fastest_time, 0.1 / m.limits.qd_max[0], 1e-15);
  EXPECT_EQ(sel.branch(), 2);  // unchanged
  // The same with a longer segment is reachable.
  EXPECT_TRUE(sel.select(far, now, 0.030).ok());
}

TEST(Selector, StatusesForBadInputAndNoValidCandidate) {
  const ArmModel m = c3_default_model();
  BranchSelector sel(m, SelectorConfig{});
  const IkResult ok = result_of({cand({0, 0, 0, 0, 0, 0}, 0)});
  EXPECT_EQ(sel.select(ok, JointArray{}, 0.0).error(), SelectStatus::kInvalidInput);
  EXPECT_EQ(sel.select(ok, JointArray{}, -1.0).error(), SelectStatus::kInvalidInput);
  EXPECT_EQ(sel.select(ok, JointArray{}, std::nan("")).error(), SelectStatus::kInvalidInput);
  EXPECT_EQ(sel.select(ok, JointArray{0, std::nan(""), 0, 0, 0, 0}, 0.01).error(),
            SelectStatus::kInvalidInput);
  const IkResult none = result_of({cand({0, 0, 0, 0, 0, 0}, 0, false)});
  EXPECT_EQ(sel.select(none, JointArray{}, 0.01).error(), SelectStatus::kNoValidCandidate);
  EXPECT_EQ(sel.select(IkResult{}, JointArray{}, 0.01).error(), SelectStatus::kNoValidCandidate);
  EXPECT_FALSE(sel.has_branch());
  EXPECT_STREQ(to_string(SelectStatus::kUnreachable), "no candidate reachable within the segment");
}

TEST(Selector, HysteresisHoldsTheBranchAgainstSmallAdvantages) {
  const ArmModel m = c3_default_model();
  SelectorConfig cfg;
  cfg.hysteresis_s = 0.002;
  cfg.hysteresis_ratio = 0.5;
  BranchSelector sel(m, cfg);
  const JointArray now{};
  const double w1 = m.limits.qd_max[0];  // rad/s; d = w1 * t gives t seconds on J1
  auto pair = [&](double ta, double tb) {
    return result_of({cand({ta * w1, 0, 0, 0, 0, 0}, 0), cand({-tb * w1, 0, 0, 0, 0, 0}, 3)});
  };
  // Frame 1: A (branch 0) is cheaper: taken.
  auto s = sel.select(pair(0.003, 0.004), now, 1.0);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value().branch, 0);
  // Frame 2: B is cheaper, but not by 2 ms and half: A stays.
  s = sel.select(pair(0.004, 0.003), now, 1.0);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value().branch, 0);
  EXPECT_TRUE(sel.diagnostics().held_by_hysteresis);
  EXPECT_FALSE(s.value().branch_changed);
  // Alternating small advantages never flip it.
  for (int i = 0; i < 20; ++i) {
    s = sel.select(i % 2 == 0 ? pair(0.0040, 0.0035) : pair(0.0035, 0.0040), now, 1.0);
    ASSERT_TRUE(s.ok());
    EXPECT_EQ(s.value().branch, 0);
  }
  // Frame 3: B is cheaper by more than both margins: switch, and say so.
  s = sel.select(pair(0.010, 0.001), now, 1.0);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value().branch, 3);
  EXPECT_TRUE(s.value().branch_changed);
  // The kept branch becoming invalid or unreachable releases it at once.
  s = sel.select(result_of({cand({0.001, 0, 0, 0, 0, 0}, 0), cand({0.5, 0, 0, 0, 0, 0}, 3)}), now,
                 0.01);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value().branch, 0);
  // reset() forgets; seed() imposes.
  sel.reset();
  EXPECT_FALSE(sel.has_branch());
  sel.seed(3);
  s = sel.select(pair(0.003, 0.004), now, 1.0);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value().branch, 3);
}

TEST(Selector, TheCheapestEquivalentWithinTheKeptBranch) {
  const ArmModel m = c3_default_model();
  BranchSelector sel(m, SelectorConfig{});
  const double tp = 2 * std::numbers::pi;
  const JointArray now{0, 0, 0, 0, 0, 3.0};
  const IkResult r = result_of({cand({0, 0, 0, 0, 0, 3.01 - tp}, 1), cand({0, 0, 0, 0, 0, 3.01}, 1),
                                cand({0, 0, 0, 0, 0, 3.01 + tp}, 1)});
  const auto s = sel.select(r, now, 0.01);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.value().index, 1U);
}

TEST(Selector, FollowsAPathThroughTheWristSingularityWithoutFlipping) {
  const ArmModel m = c3_default_model();
  BranchSelector sel(m, SelectorConfig{});
  const double dt = 0.010;
  JointArray q_cmd{0.2, -0.3, 0.4, 0.5, 0.2, -0.4};
  sel.seed(branch_of(m, q_cmd));
  IkResult r;
  int changes = 0;
  for (int k = 0; k <= 200; ++k) {
    // q5 sweeps +0.2 .. -0.2 rad through 0 (frame 100 is exactly on the singularity),
    // J4 and J1 move too.
    const double s = static_cast<double>(k) / 200.0;
    const JointArray q{0.2 + 0.1 * s, -0.3, 0.4, 0.5 + 0.3 * s, 0.2 - 0.4 * s, -0.4 + 0.2 * s};
    ASSERT_EQ(solve_ik(m, fk_tcp(m, q), q_cmd, r), IkStatus::kOk);
    Result<Selection, SelectStatus> sel_r = SelectStatus::kInvalidInput;
    {
      c3::test::NoAllocGuard g;
      sel_r = sel.select(r, q_cmd, dt);
    }
    ASSERT_TRUE(sel_r.ok()) << "k=" << k << " " << to_string(sel_r.error());
    changes += sel_r.value().branch_changed ? 1 : 0;
    // Continuous: no joint jumps; it tracks the path that generated the targets.
    for (std::size_t i = 0; i < kDof; ++i) {
      EXPECT_LE(std::abs(sel_r.value().q[i] - q_cmd[i]), 0.01) << "k=" << k << " joint " << i;
    }
    if (k == 100) {
      // On the singularity J4 stays where it was and J6 takes up the difference.
      EXPECT_NEAR(sel_r.value().q[3], q_cmd[3], 1e-12);
      EXPECT_LT(c3::kin::test::pos_err(fk_tcp(m, sel_r.value().q), fk_tcp(m, q)), 1e-12);
      EXPECT_LT(c3::kin::test::rot_err(fk_tcp(m, sel_r.value().q), fk_tcp(m, q)), 1e-12);
    } else {
      EXPECT_LT(max_abs_diff(sel_r.value().q, q), 1e-6) << "k=" << k;
    }
    q_cmd = sel_r.value().q;
  }
  EXPECT_EQ(changes, 1);  // the flip label changes once, where q5 changes sign
}

}  // namespace
