// c3-kin's URDF (firmware/c3-kin/urdf.hpp) read back by the ROS tools' own parsers: urdfdom
// (names, limits, collision shapes) and kdl_parser (FK). KDL's FK of the parsed URDF must
// agree with kin's FK, and its collision shapes with the supervisor's capsules, on random
// poses of both arms, for the default cell and for a configured one.
#include "urdf.hpp"

#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <map>
#include <numbers>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "c3/kin/cell.hpp"
#include "c3/kin/fk.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/geometry.hpp"

namespace {

namespace kin = c3::kin;
namespace rt = c3::rt;
using c3::urdf::joint_name;
using c3::urdf::link_name;

constexpr int kPoses = 1000;      // random poses per arm and configuration
constexpr double kTolM = 1e-9;    // position (m)
constexpr double kTolRad = 1e-9;  // orientation (rad)
constexpr std::array<kin::Arm, 2> kArms{kin::Arm::kLeft, kin::Arm::kRight};

// The default controller, and one with another cell, tool, capsules and speed caps: the
// URDF must follow the configuration, not the defaults.
rt::ControllerConfig configured() {
  rt::ControllerConfig c = rt::default_controller_config();
  c.ik.cell.separation = 0.90;
  c.ik.cell.mount_z = 0.25;
  c.safety.model.tool =
      kin::Pose{Eigen::AngleAxisd(0.3, kin::Vec3(1.0, 2.0, -0.5).normalized()).toRotationMatrix(),
                kin::Vec3(0.01, -0.02, 0.12)};
  c.safety.tool_length = 0.15;
  c.safety.capsule_radius = {0.1, 0.09, 0.07, 0.06, 0.05, 0.04};
  c.safety.velocity_fraction = {0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
  const kin::CellModel cell = kin::make_cell(c.ik.cell, c.safety.model);
  for (std::size_t a = 0; a < kin::kArms; ++a) {  // as c3-teleop's finalize() does
    const kin::Pose& p = cell.world_from_base[a];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        c.safety.mount[a].r[static_cast<std::size_t>(3 * i + j)] = p.R(i, j);
      }
    }
    c.safety.mount[a].t = c3::Vec3{p.t.x(), p.t.y(), p.t.z()};
  }
  // The other tool moves the home TCP: the safe boxes move with it, or an arm brought home
  // could not engage (validate() refuses that).
  const kin::Vec3 shift = kin::fk_tcp(c.safety.model, c.home.q[0]).t -
                          kin::fk_tcp(kin::c3_default_model(), c.home.q[0]).t;
  for (auto& b : c.ik.mapping.safe_box) {
    b.lo += shift;
    b.hi += shift;
  }
  EXPECT_TRUE(c.validate().ok()) << c.validate().message();
  return c;
}

std::array<rt::ControllerConfig, 2> configs() {
  return {rt::default_controller_config(), configured()};
}

kin::JointArray random_q(const kin::JointLimits& lim, std::mt19937& rng) {
  kin::JointArray q{};
  for (std::size_t j = 0; j < kin::kDof; ++j) {
    q[j] = std::uniform_real_distribution<double>(lim.q_min[j], lim.q_max[j])(rng);
  }
  return q;
}

kin::Pose from_kdl(const KDL::Frame& f) {
  kin::Pose p;
  for (int i = 0; i < 3; ++i) {
    p.t(i) = f.p(i);
    for (int j = 0; j < 3; ++j) {
      p.R(i, j) = f.M(i, j);
    }
  }
  return p;
}

// Rotation angle between two orientations (rad).
double angle_between(const kin::Mat3& a, const kin::Mat3& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

struct Fk {
  KDL::Chain chain;
  std::unique_ptr<KDL::ChainFkSolverPos_recursive> solver;
  kin::Pose at(const kin::JointArray& q) const {
    KDL::JntArray jq(chain.getNrOfJoints());
    for (unsigned j = 0; j < chain.getNrOfJoints(); ++j) {
      jq(j) = q[j];
    }
    KDL::Frame f;
    EXPECT_GE(solver->JntToCart(jq, f), 0);
    return from_kdl(f);
  }
};

Fk chain_to(const KDL::Tree& tree, const std::string& tip) {
  Fk fk;
  EXPECT_TRUE(tree.getChain("world", tip, fk.chain)) << tip;
  fk.solver = std::make_unique<KDL::ChainFkSolverPos_recursive>(fk.chain);
  return fk;
}

TEST(Urdf, NamesLimitsAndTreeFollowTheModel) {
  for (const rt::ControllerConfig& c : configs()) {
    const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(c3::urdf::make_urdf(c));
    ASSERT_TRUE(model != nullptr);
    EXPECT_EQ(model->getName(), "c3_cell");
    EXPECT_EQ(model->getRoot()->name, "world");
    ASSERT_TRUE(model->getLink("base_link") != nullptr);
    const rt::JointCaps caps = rt::derive_caps(c.safety);
    for (kin::Arm a : kArms) {
      for (const char* frame : {"_flange", "_tool0", "_tcp"}) {
        EXPECT_TRUE(model->getLink(c3::urdf::arm_prefix(a) + frame) != nullptr) << frame;
      }
      for (std::size_t j = 0; j < kin::kDof; ++j) {
        const urdf::JointConstSharedPtr jt = model->getJoint(joint_name(a, j));
        ASSERT_TRUE(jt != nullptr) << joint_name(a, j);
        EXPECT_EQ(jt->type, urdf::Joint::REVOLUTE);
        EXPECT_EQ(jt->parent_link_name, link_name(a, j));
        EXPECT_EQ(jt->child_link_name, link_name(a, j + 1));
        ASSERT_TRUE(jt->limits != nullptr);
        EXPECT_DOUBLE_EQ(jt->limits->lower, c.safety.model.limits.q_min[j]);
        EXPECT_DOUBLE_EQ(jt->limits->upper, c.safety.model.limits.q_max[j]);
        EXPECT_DOUBLE_EQ(jt->limits->velocity, caps.v_max[j]);
        EXPECT_DOUBLE_EQ(jt->limits->effort, c3::urdf::kPlaceholderEffortNm);
      }
    }
    EXPECT_EQ(model->joints_.size(), 1U + 2U * (1U + 6U + 3U));
  }
  EXPECT_EQ(joint_name(kin::Arm::kRight, 5), "right_joint_6");
  EXPECT_EQ(link_name(kin::Arm::kLeft, 0), "left_base_link");
}

// The acceptance test of the URDF: KDL's FK of the parsed file is kin's FK (tool0 = kin's
// flange, tcp = kin's TCP, flange = ROS-Industrial's: x along kin's flange z).
TEST(Urdf, KdlFkOfTheUrdfIsKinFk) {
  std::mt19937 rng(13);
  double max_pos = 0.0;
  double max_rot = 0.0;
  kin::Mat3 ros_flange_from_tool0;
  ros_flange_from_tool0 << 0, 0, 1, 0, 1, 0, -1, 0, 0;  // x_flange = z_tool0
  for (const rt::ControllerConfig& c : configs()) {
    KDL::Tree tree;
    ASSERT_TRUE(kdl_parser::treeFromString(c3::urdf::make_urdf(c), tree));
    const kin::CellModel cell = kin::make_cell(c.ik.cell, c.safety.model);
    for (kin::Arm a : kArms) {
      const std::string arm = c3::urdf::arm_prefix(a);
      const Fk tool0 = chain_to(tree, arm + "_tool0");
      const Fk tcp = chain_to(tree, arm + "_tcp");
      const Fk flange = chain_to(tree, arm + "_flange");
      ASSERT_EQ(tool0.chain.getNrOfJoints(), 6U);
      const kin::ArmModel& m = cell.model(a);
      for (int n = 0; n < kPoses; ++n) {
        const kin::JointArray q = random_q(m.limits, rng);
        const kin::Pose want_flange = cell.base(a) * kin::fk_flange(m, q);
        const kin::Pose want_tcp = cell.base(a) * kin::fk_tcp(m, q);
        const kin::Pose got_tool0 = tool0.at(q);
        const kin::Pose got_tcp = tcp.at(q);
        const kin::Pose got_flange = flange.at(q);
        max_pos =
            std::max({max_pos, (got_tool0.t - want_flange.t).norm(),
                      (got_tcp.t - want_tcp.t).norm(), (got_flange.t - want_flange.t).norm()});
        max_rot = std::max(
            {max_rot, angle_between(got_tool0.R, want_flange.R),
             angle_between(got_tcp.R, want_tcp.R),
             angle_between(got_flange.R, want_flange.R * ros_flange_from_tool0.transpose())});
      }
    }
  }
  std::printf(
      "URDF vs kin FK, %d poses x 2 arms x 2 configs: max position error %.3g m, "
      "max orientation error %.3g rad\n",
      kPoses, max_pos, max_rot);
  EXPECT_LT(max_pos, kTolM);
  EXPECT_LT(max_rot, kTolRad);
}

// Every capsule of the supervisor is a cylinder and two spheres on the right link.
TEST(Urdf, CollisionShapesAreTheSupervisorsCapsules) {
  std::mt19937 rng(1313);
  double max_err = 0.0;
  for (const rt::ControllerConfig& c : configs()) {
    const std::string xml = c3::urdf::make_urdf(c);
    const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
    ASSERT_TRUE(model != nullptr);
    KDL::Tree tree;
    ASSERT_TRUE(kdl_parser::treeFromString(xml, tree));
    for (kin::Arm a : kArms) {
      const std::array caps = c3::urdf::arm_capsules(c);
      for (int n = 0; n < kPoses / 10; ++n) {
        const kin::JointArray q = random_q(c.safety.model.limits, rng);
        rt::LinkPoints pts{};
        rt::link_points(c.safety.model, c.safety.mount[kin::index(a)], c.safety.tool_length, q,
                        pts);
        for (std::size_t i = 0; i < rt::kCapsuleCount; ++i) {
          const std::string link = link_name(a, caps[i].link);
          const kin::Pose world_from_link = chain_to(tree, link).at(q);
          std::map<std::string, const urdf::Collision*> shapes;
          for (const urdf::CollisionSharedPtr& col : model->getLink(link)->collision_array) {
            shapes[col->name] = col.get();
          }
          const std::string name = c3::urdf::arm_prefix(a) + "_" + caps[i].name;
          ASSERT_EQ(shapes.count(name + "_cylinder"), 1U) << name;
          const auto centre = [&](const urdf::Collision* col) {
            const urdf::Vector3& p = col->origin.position;
            return world_from_link * kin::Vec3(p.x, p.y, p.z);
          };
          const kin::Vec3 pa(pts[i].x, pts[i].y, pts[i].z);
          const kin::Vec3 pb(pts[i + 1].x, pts[i + 1].y, pts[i + 1].z);
          const urdf::Collision* cyl = shapes[name + "_cylinder"];
          const auto* g = dynamic_cast<const urdf::Cylinder*>(cyl->geometry.get());
          ASSERT_TRUE(g != nullptr);
          const urdf::Rotation& r = cyl->origin.rotation;
          const kin::Vec3 axis =
              world_from_link.R * (Eigen::Quaterniond(r.w, r.x, r.y, r.z) * kin::Vec3::UnitZ());
          max_err = std::max({max_err, (centre(shapes[name + "_sphere_a"]) - pa).norm(),
                              (centre(shapes[name + "_sphere_b"]) - pb).norm(),
                              (centre(cyl) - 0.5 * (pa + pb)).norm(),
                              std::fabs(g->length - (pb - pa).norm()),
                              (axis * g->length - (pb - pa)).norm()});
          EXPECT_DOUBLE_EQ(g->radius, c.safety.capsule_radius[i]);
          const auto* s =
              dynamic_cast<const urdf::Sphere*>(shapes[name + "_sphere_b"]->geometry.get());
          ASSERT_TRUE(s != nullptr);
          EXPECT_DOUBLE_EQ(s->radius, c.safety.capsule_radius[i]);
        }
      }
    }
  }
  std::printf("URDF capsules vs the supervisor's link points: max error %.3g m\n", max_err);
  EXPECT_LT(max_err, kTolM);
}

TEST(Urdf, RpyRoundTripsEveryRotationIncludingGimbalLock) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-std::numbers::pi, std::numbers::pi);
  for (int n = 0; n < 2000; ++n) {
    kin::Vec3 rpy(u(rng), u(rng) / 2.0, u(rng));
    if (n % 4 == 1) {
      rpy.y() = std::numbers::pi / 2.0;  // gimbal lock, both signs
    } else if (n % 4 == 2) {
      rpy.y() = -std::numbers::pi / 2.0;
    }
    const kin::Mat3 r = c3::urdf::rotation_from_rpy(rpy);
    const kin::Mat3 back = c3::urdf::rotation_from_rpy(c3::urdf::rpy_from_rotation(r));
    EXPECT_LT((back - r).cwiseAbs().maxCoeff(), 1e-12) << rpy.transpose();
  }
  // The URDF convention itself: fixed X, then Y, then Z.
  const kin::Mat3 r = c3::urdf::rotation_from_rpy(kin::Vec3(0.1, 0.2, 0.3));
  const kin::Mat3 want =
      (Eigen::AngleAxisd(0.3, kin::Vec3::UnitZ()) * Eigen::AngleAxisd(0.2, kin::Vec3::UnitY()) *
       Eigen::AngleAxisd(0.1, kin::Vec3::UnitX()))
          .toRotationMatrix();
  EXPECT_LT((r - want).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Urdf, ParamsYamlCarriesTheConfiguredNumbers) {
  const std::string y = c3::urdf::make_params_yaml(configured());
  EXPECT_NE(y.find("  separation: 0.9 "), std::string::npos) << y;
  EXPECT_NE(y.find("  mount_z: 0.25 "), std::string::npos) << y;
  EXPECT_NE(y.find("  tool_length: 0.15 "), std::string::npos) << y;
  EXPECT_NE(y.find("left: [left_joint_1, left_joint_2"), std::string::npos) << y;
}

}  // namespace
