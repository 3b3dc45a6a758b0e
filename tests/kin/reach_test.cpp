// The reach analysis (kin/reach.hpp) with the supervisor's clearance (rt/clearance.hpp): the
// default safe boxes lie in each arm's usable workspace, a model that shrinks the workspace
// makes that check fail, and the analysis is deterministic and mirror-symmetric.
#include <algorithm>

#include <gtest/gtest.h>

#include "c3/kin/kin.hpp"
#include "c3/rt/clearance.hpp"
#include "c3/rt/controller.hpp"

namespace {

using namespace c3::kin;
namespace rt = c3::rt;

// The problem c3-kin reach solves, from the default controller configuration.
ReachProblem default_problem(const rt::ControllerConfig& k, const rt::ArmClearance& clear,
                             Arm arm) {
  ReachProblem pb;
  pb.model = k.safety.model;
  pb.arm = arm;
  pb.home = rt::default_home_q();
  pb.config.tilt_max = k.ik.mapping.tilt_max;
  pb.config.thresholds = warning_thresholds(pb.model, k.ik.dls, k.ik.warn_limit_margin);
  pb.config.cone_limit_margin =
      *std::max_element(k.safety.range_margin.begin(), k.safety.range_margin.end());
  pb.config.aspect = Vec3(160.0, 240.0, 240.0);  // the default interaction box's, base axes
  pb.clearance = [&clear](Arm a, const JointArray& q) { return clear.check(a, q); };
  return pb;
}

struct Fixture {
  rt::ControllerConfig k = rt::default_controller_config();
  rt::ArmClearance clear{k.safety, {rt::default_home_q(), rt::default_home_q()}};
};

TEST(Reach, DefaultSafeBoxesAreUsableEverywhere) {
  const Fixture f;
  for (const Arm a : {Arm::kLeft, Arm::kRight}) {
    const ReachProblem pb = default_problem(f.k, f.clear, a);
    const Box& box = f.k.ik.mapping.safe_box[index(a)];
    EXPECT_TRUE(box.contains(fk_tcp(pb.model, pb.home).t));
    // 20 mm apart (the analysis's grid step): corners, faces, edges and the inside, each at
    // the home orientation and over the tilt cone.
    const BoxCheck c = check_box(pb, box, 0.02);
    EXPECT_EQ(c.points, 10U * 14U * 7U);
    EXPECT_EQ(c.failed, 0U) << "reasons " << static_cast<int>(c.reasons);
  }
}

TEST(Reach, ShrunkWorkspaceFailsTheCheck) {
  // J5 two-thirds of its range: the cone's tilt (q5 = 90 +- 30 deg at home) comes within the
  // range margin of its end, so the default box is no longer usable.
  Fixture f;
  f.k.safety.model.limits.q_max[4] = deg2rad(118.0);
  const rt::ArmClearance clear(f.k.safety, {rt::default_home_q(), rt::default_home_q()});
  const ReachProblem pb = default_problem(f.k, clear, Arm::kLeft);
  const BoxCheck c = check_box(pb, f.k.ik.mapping.safe_box[0], 0.02);
  EXPECT_GT(c.failed, 0U);
  EXPECT_NE(c.reasons & kReachLimit, 0);
  EXPECT_NE(c.reasons & kReachCone, 0);
  // A cell box whose floor is above the box's lowest points.
  Fixture g;
  g.k.safety.box_min.z = -0.75;
  const rt::ArmClearance low(g.k.safety, {rt::default_home_q(), rt::default_home_q()});
  const BoxCheck d =
      check_box(default_problem(g.k, low, Arm::kRight), g.k.ik.mapping.safe_box[1], 0.02);
  EXPECT_GT(d.failed, 0U);
  EXPECT_NE(d.reasons & kReachCellBox, 0);
}

TEST(Reach, AnalysisIsDeterministicMirrorSymmetricAndHoldsTheHome) {
  const Fixture f;
  std::array<ArmReach, 2> r;
  for (const Arm a : {Arm::kLeft, Arm::kRight}) {
    ReachProblem pb = default_problem(f.k, f.clear, a);
    pb.config.step = 0.04;  // coarse: the grid's job, not the default boxes' (checked above)
    pb.config.half_extent = Vec3(0.16, 0.16, 0.16);
    r[index(a)] = analyse_reach(pb);
    const ArmReach again = analyse_reach(pb);
    EXPECT_EQ(again.reason, r[index(a)].reason);
    EXPECT_EQ(again.box_lo, r[index(a)].box_lo);
    EXPECT_EQ(again.box_hi, r[index(a)].box_hi);
    ASSERT_TRUE(r[index(a)].box_ok);
    EXPECT_TRUE(r[index(a)].box.contains(r[index(a)].home_tcp.t));
    EXPECT_GT(r[index(a)].box.size().minCoeff(), 0.0);
  }
  // The right arm's base frame mirrors the left's in y_B (the cell, the zones and the home
  // pose are mirror-symmetric), so the boxes mirror too.
  EXPECT_NEAR(r[0].box.lo.y(), -r[1].box.hi.y(), 1e-12);
  EXPECT_NEAR(r[0].box.hi.y(), -r[1].box.lo.y(), 1e-12);
  EXPECT_NEAR(r[0].box.lo.x(), r[1].box.lo.x(), 1e-12);
  EXPECT_NEAR(r[0].box.hi.z(), r[1].box.hi.z(), 1e-12);
}

TEST(Reach, ArmsInTheirDefaultBoxesKeepTheInterArmMargin) {
  // The mid-plane rule's promise, checked directly with the supervisor's capsules: both arms
  // on the inner faces of their boxes (where they come nearest), home orientation.
  const Fixture f;
  const rt::Supervisor& sup = f.clear.supervisor();
  const Box& lb = f.k.ik.mapping.safe_box[0];
  const Box& rb = f.k.ik.mapping.safe_box[1];
  const CellModel cell = make_cell(f.k.ik.cell, f.k.safety.model);
  const Pose home = fk_tcp(cell.model(Arm::kLeft), rt::default_home_q());
  const auto points_at = [&](Arm a, double x, double y, double z, rt::LinkPoints& out) {
    IkResult ik;
    ASSERT_EQ(solve_ik(cell.model(a), Pose{home.R, Vec3(x, y, z)}, rt::default_home_q(), ik),
              IkStatus::kOk);
    const auto it = std::find_if(ik.candidates.begin(), ik.candidates.end(),
                                 [](const IkCandidate& c) { return c.valid && c.branch == 0; });
    ASSERT_NE(it, ik.candidates.end());
    rt::link_points(f.k.safety.model, f.k.safety.mount[index(a)], f.k.safety.tool_length, it->q,
                    out);
  };
  double nearest = 1e9;
  for (const double x : {lb.lo.x(), lb.centre().x(), lb.hi.x()}) {
    for (const double z : {lb.lo.z(), lb.centre().z(), lb.hi.z()}) {
      rt::LinkPoints pl{};
      points_at(Arm::kLeft, x, lb.hi.y(), z, pl);  // left arm: +y_B is toward the right arm
      for (const double x2 : {rb.lo.x(), rb.hi.x()}) {
        for (const double z2 : {rb.lo.z(), rb.hi.z()}) {
          rt::LinkPoints pr{};
          points_at(Arm::kRight, x2, rb.lo.y(), z2, pr);
          nearest = std::min(nearest, sup.arm_distance(pl, pr));
        }
      }
    }
  }
  EXPECT_GE(nearest, f.clear.inter_arm_margin());
}

}  // namespace
