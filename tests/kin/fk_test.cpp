// FK, key points, world transforms, Jacobian (vs KDL and finite differences) and the
// singularity factorisation of det J.
#include <Eigen/LU>
#include <cmath>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

#include "kin_test_util.hpp"

#if C3_HAVE_KDL
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#endif

namespace {

using namespace c3::kin;
using c3::kin::test::JointSampler;

TEST(Fk, EpsonZeroPutsTheFlangeAt415_0_570) {
  const ArmModel m = c3_default_model();
  Pose f;
  {
    c3::test::NoAllocGuard g;
    f = fk_flange(m, JointArray{});
  }
  EXPECT_NEAR(f.t.x(), 0.415, 1e-15);
  EXPECT_NEAR(f.t.y(), 0.0, 1e-15);
  EXPECT_NEAR(f.t.z(), 0.570, 1e-15);
  // The flange looks forward along x_B (J6 axis along the forearm) at Epson zero.
  EXPECT_NEAR(f.R.col(2).x(), 1.0, 1e-15);
  const ArmKinematics k = fk_all(m, JointArray{});
  EXPECT_NEAR((k.at(KeyPoint::kColumnTop) - Vec3(0, 0, 0.32)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((k.at(KeyPoint::kShoulder) - Vec3(0.1, 0, 0.32)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((k.at(KeyPoint::kElbow) - Vec3(0.1, 0, 0.57)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((k.at(KeyPoint::kWrist) - Vec3(0.35, 0, 0.57)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((k.at(KeyPoint::kFlange) - Vec3(0.415, 0, 0.57)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((k.at(KeyPoint::kTcp) - k.at(KeyPoint::kFlange)).norm(), 0.0, 0.0);
}

TEST(Fk, JointSignsFollowTheBrochureDrawings) {
  // C3.md: +J2 tilts the upper arm back, +J3 tilts the forearm up (floor mount, z_B up).
  const ArmModel m = c3_default_model();
  const Vec3 e0 = fk_all(m, JointArray{}).at(KeyPoint::kElbow);
  const Vec3 e2 = fk_all(m, JointArray{0, 0.1, 0, 0, 0, 0}).at(KeyPoint::kElbow);
  EXPECT_LT(e2.x(), e0.x());  // back
  const Vec3 w0 = wrist_centre(m, JointArray{});
  const Vec3 w3 = wrist_centre(m, JointArray{0, 0, 0.1, 0, 0, 0});
  EXPECT_GT(w3.z(), w0.z());  // up
  // +J1 turns the arm counter-clockwise seen from above (toward +y_B).
  EXPECT_GT(wrist_centre(m, JointArray{0.1, 0, 0, 0, 0, 0}).y(), 0.0);
}

TEST(Fk, KeyPointsFrameConsistencyAndSegmentLengths) {
  const ArmModel m = c3_default_model();
  JointSampler s(m, 1);
  for (int n = 0; n < 200; ++n) {
    const JointArray q = s();
    const ArmKinematics k = fk_all(m, q);
    auto len = [&k](KeyPoint a, KeyPoint b) { return (k.at(b) - k.at(a)).norm(); };
    EXPECT_NEAR(len(KeyPoint::kBase, KeyPoint::kColumnTop), m.dim.d1, 1e-12);
    EXPECT_NEAR(len(KeyPoint::kColumnTop, KeyPoint::kShoulder), m.dim.a1, 1e-12);
    EXPECT_NEAR(len(KeyPoint::kShoulder, KeyPoint::kElbow), m.dim.a2, 1e-12);
    EXPECT_NEAR(len(KeyPoint::kElbow, KeyPoint::kWrist), m.dim.d4, 1e-12);
    EXPECT_NEAR(len(KeyPoint::kWrist, KeyPoint::kFlange), m.dim.d6, 1e-12);
    const Pose f = fk_flange(m, q);
    EXPECT_LT(c3::kin::test::pos_err(f, k.flange()), 1e-15);
    EXPECT_LT(c3::kin::test::rot_err(f, k.flange()), 1e-15);
    EXPECT_LT((wrist_centre(m, q) - k.wrist_centre()).norm(), 1e-15);
    for (const Pose& p : k.frame) {
      EXPECT_TRUE(is_rotation(p.R, 1e-12));
    }
  }
}

TEST(Fk, ToolOffsetAndWorldTransforms) {
  ArmModel m = c3_default_model();
  m.tool = Pose{rotation_exp(Vec3(0.0, 0.0, 0.3)), Vec3(0.01, -0.02, 0.12)};
  ASSERT_TRUE(m.validate().ok());
  const CellModel cell = make_cell(CellConfig{}, m);
  JointSampler s(m, 2);
  for (int n = 0; n < 100; ++n) {
    const JointArray q = s();
    const Pose f = fk_flange(m, q);
    const Pose t = fk_tcp(m, q);
    EXPECT_LT((t.t - (f.R * m.tool.t + f.t)).norm(), 1e-15);
    const ArmKinematics kb = fk_all(m, q);
    EXPECT_LT((kb.at(KeyPoint::kTcp) - t.t).norm(), 1e-15);
    for (c3::kin::Arm a : {c3::kin::Arm::kLeft, c3::kin::Arm::kRight}) {
      ArmKinematics kw;
      {
        c3::test::NoAllocGuard g;
        kw = fk_all_world(cell.model(a), cell.base(a), q);
      }
      for (std::size_t i = 0; i < kKeyPoints; ++i) {
        EXPECT_LT((kw.point[i] - cell.base(a) * kb.point[i]).norm(), 1e-15);
      }
      EXPECT_LT(c3::kin::test::pos_err(kw.tcp, cell.base(a) * kb.tcp), 1e-15);
    }
  }
}

TEST(Cell, CeilingMountAndSeparation) {
  CellConfig c;
  c.separation = 0.8;
  c.mount_z = 2.0;
  ASSERT_TRUE(c.validate().ok());
  const CellModel cell = make_cell(c, c3_default_model());
  const Pose& l = cell.base(c3::kin::Arm::kLeft);
  const Pose& r = cell.base(c3::kin::Arm::kRight);
  EXPECT_NEAR((l.t - Vec3(0, 0.4, 2.0)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((r.t - Vec3(0, -0.4, 2.0)).norm(), 0.0, 1e-15);
  // z_B points down, x_B forward, for both arms.
  EXPECT_NEAR((l.R.col(2) - Vec3(0, 0, -1)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((r.R.col(0) - Vec3(1, 0, 0)).norm(), 0.0, 1e-15);
  // Epson zero: the flange hangs 0.57 m below the plate, 0.415 m forward.
  const Pose f = cell.base(c3::kin::Arm::kLeft) * fk_flange(cell.model(c3::kin::Arm::kLeft), {});
  EXPECT_NEAR((f.t - Vec3(0.415, 0.4, 2.0 - 0.57)).norm(), 0.0, 1e-15);

  c.separation = 0.1;
  EXPECT_EQ(c.validate().key, "cell.separation_m");
  c.separation = std::nan("");
  EXPECT_EQ(c.validate().key, "cell.separation_m");
  c = CellConfig{};
  c.mount_z = INFINITY;
  EXPECT_EQ(c.validate().key, "cell.mount_z_m");
}

TEST(Jacobian, MatchesCentralFiniteDifferences) {
  const ArmModel m = c3_default_model();
  JointSampler s(m, 3);
  constexpr double h = 1e-6;
  for (int n = 0; n < 300; ++n) {
    const JointArray q = s();
    Mat6 J;
    {
      c3::test::NoAllocGuard g;
      J = jacobian(m, q);
    }
    for (std::size_t i = 0; i < kDof; ++i) {
      JointArray qp = q;
      JointArray qm = q;
      qp[i] += h;
      qm[i] -= h;
      const Pose tp = fk_tcp(m, qp);
      const Pose tm = fk_tcp(m, qm);
      const Vec3 v = (tp.t - tm.t) / (2 * h);
      const Vec3 w = rotation_log(tp.R * tm.R.transpose()) / (2 * h);
      const auto c = static_cast<Eigen::Index>(i);
      EXPECT_LT((J.block<3, 1>(0, c) - v).norm(), 1e-8) << "joint " << i;
      EXPECT_LT((J.block<3, 1>(3, c) - w).norm(), 1e-8) << "joint " << i;
    }
  }
}

TEST(Jacobian, DeterminantFactorisesIntoTheThreeMeasures) {
  // C3.md: |det J| = a2 d4 |cos q3| r_wc |sin q5|, with the DH mapping applied.
  const ArmModel m = c3_default_model();
  JointSampler s(m, 4);
  const double reach = m.dim.a1 + m.dim.a2 + m.dim.d4;
  for (int n = 0; n < 2000; ++n) {
    const JointArray q = s();
    const double det = std::abs(jacobian(m, q).determinant());
    const SingularityMeasures sm = singularity_measures(m, q);
    EXPECT_NEAR(det, sm.det_abs(m.dim), 1e-14 + 1e-11 * det);
    EXPECT_NEAR(sm.wrist, std::abs(std::sin(q[4])), 1e-15);
    EXPECT_NEAR(sm.elbow, std::abs(std::cos(q[2])), 1e-15);
    const Vec3 wc = wrist_centre(m, q);
    EXPECT_NEAR(sm.r_wc, std::hypot(wc.x(), wc.y()), 1e-15);
    EXPECT_NEAR(sm.shoulder, std::min(1.0, sm.r_wc / reach), 1e-15);
    EXPECT_GE(sm.min(), 0.0);
    EXPECT_LE(sm.min(), 1.0);
    // The determinant is the same at any reference point (tool or not).
  }
  // Each singularity of C3.md: the measure is zero and so is det J.
  const JointArray wrist{0.3, -0.4, 0.5, 0.6, 0.0, 0.7};
  const JointArray elbow{0.3, -0.4, deg2rad(90.0), 0.6, 0.5, 0.7};
  EXPECT_NEAR(singularity_measures(m, wrist).wrist, 0.0, 1e-15);
  EXPECT_NEAR(jacobian(m, wrist).determinant(), 0.0, 1e-15);
  EXPECT_NEAR(singularity_measures(m, elbow).elbow, 0.0, 1e-15);
  EXPECT_NEAR(jacobian(m, elbow).determinant(), 0.0, 1e-15);
  // Shoulder: q2 = 30 deg, q3 ~ 54 deg puts the wrist centre on the J1 axis; find q3.
  double lo = deg2rad(50.0);
  double hi = deg2rad(58.0);
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    const Vec3 wc = wrist_centre(m, JointArray{0, deg2rad(30.0), mid, 0, 0.5, 0});
    (wc.x() > 0 ? lo : hi) = mid;
  }
  const JointArray shoulder{0.2, deg2rad(30.0), lo, 0.1, 0.5, 0.3};
  EXPECT_NEAR(rad2deg(lo), 54.0, 1.0);
  EXPECT_LT(singularity_measures(m, shoulder).shoulder, 1e-12);
  EXPECT_LT(std::abs(jacobian(m, shoulder).determinant()), 1e-12);
}

#if C3_HAVE_KDL
TEST(Kdl, FkAndJacobianAgreeTo1e12) {
  ArmModel m = c3_default_model();
  for (int with_tool = 0; with_tool < 2; ++with_tool) {
    if (with_tool == 1) {
      m.tool = Pose{rotation_exp(Vec3(0.2, -0.1, 0.4)), Vec3(0.03, 0.01, 0.15)};
    }
    const KDL::Chain chain = c3::kin::test::kdl_chain(m);
    KDL::ChainFkSolverPos_recursive fk(chain);
    KDL::ChainJntToJacSolver jac(chain);
    JointSampler s(m, 5 + static_cast<unsigned>(with_tool));
    for (int n = 0; n < 2000; ++n) {
      const JointArray q = s();
      const KDL::JntArray jq = c3::kin::test::kdl_joints(m, q);
      KDL::Frame f;
      ASSERT_GE(fk.JntToCart(jq, f), 0);
      const Pose ours = fk_tcp(m, q);
      const Pose ref = c3::kin::test::from_kdl(f);
      EXPECT_LT((ours.t - ref.t).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LT((ours.R - ref.R).cwiseAbs().maxCoeff(), 1e-12);
      // Every link frame too (KDL segment i ends at DH frame i+1).
      const ArmKinematics k = fk_all(m, q);
      for (int seg = 1; seg <= 6; ++seg) {
        KDL::Frame fs;
        ASSERT_GE(fk.JntToCart(jq, fs, seg), 0);
        const Pose rs = c3::kin::test::from_kdl(fs);
        EXPECT_LT((k.frame[static_cast<std::size_t>(seg)].t - rs.t).cwiseAbs().maxCoeff(), 1e-12);
        EXPECT_LT((k.frame[static_cast<std::size_t>(seg)].R - rs.R).cwiseAbs().maxCoeff(), 1e-12);
      }
      KDL::Jacobian jk(static_cast<unsigned>(kDof));
      ASSERT_GE(jac.JntToJac(jq, jk), 0);
      const Mat6 J = jacobian(m, q);
      for (unsigned c = 0; c < kDof; ++c) {
        for (unsigned r = 0; r < 6; ++r) {
          // KDL columns are per theta; ours per Epson q = theta column * sign.
          EXPECT_NEAR(J(r, c), jk(r, c) * m.mapping.sign[c], 1e-12);
        }
      }
    }
  }
}
#endif

}  // namespace
