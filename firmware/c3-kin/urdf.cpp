#include "urdf.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

#include "c3/kin/c3_model.hpp"
#include "c3/kin/fk.hpp"
#include "c3/rt/geometry.hpp"

namespace c3::urdf {
namespace {

constexpr double kHalfPi = std::numbers::pi / 2.0;
constexpr std::array<kin::Arm, kin::kArms> kArmList{kin::Arm::kLeft, kin::Arm::kRight};

// The link that carries each capsule (rt::CapsuleIndex order): the column is fixed to the
// base; the shoulder offset turns with J1, the upper arm with J2, the forearm with J3; the
// wrist capsule (wrist centre -> flange) turns with J5, the tool with J6.
constexpr std::array<std::size_t, rt::kCapsuleCount> kCapsuleLink{0, 1, 2, 3, 5, 6};
constexpr std::array<const char*, rt::kCapsuleCount> kCapsuleName{
    "base_column", "shoulder", "upper_arm", "forearm", "wrist", "tool"};

// cos and sin, exact at the multiples of pi/2 (so that structural zeros stay zeros).
double exact_cos(double a) {
  if (a == 0.0) {
    return 1.0;
  }
  if (a == kHalfPi || a == -kHalfPi) {
    return 0.0;
  }
  return std::cos(a);
}
double exact_sin(double a) {
  if (a == 0.0) {
    return 0.0;
  }
  if (a == kHalfPi) {
    return 1.0;
  }
  if (a == -kHalfPi) {
    return -1.0;
  }
  return std::sin(a);
}

kin::Mat3 rot_x(double a) {
  const double c = exact_cos(a);
  const double s = exact_sin(a);
  kin::Mat3 r;
  r << 1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c;
  return r;
}
kin::Mat3 rot_y(double a) {
  const double c = exact_cos(a);
  const double s = exact_sin(a);
  kin::Mat3 r;
  r << c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c;
  return r;
}
kin::Mat3 rot_z(double a) {
  const double c = exact_cos(a);
  const double s = exact_sin(a);
  kin::Mat3 r;
  r << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return r;
}

// TransZ(d) TransX(a) RotX(alpha): the fixed part of a DH row.
kin::Pose dh_row_pose(const kin::DhRow& row) {
  return kin::Pose{rot_x(row.alpha), kin::Vec3{row.a, 0.0, row.d}};
}

// The shortest decimal that reads back as the same double ("0.1", not "0.10000000000000001").
std::string num(double v) {
  if (v == 0.0) {
    return "0";  // also for -0
  }
  char buf[40];
  for (int precision = 15; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof(buf), "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) {
      break;
    }
  }
  return buf;
}

std::string triple(const kin::Vec3& v) {
  return num(v.x()) + " " + num(v.y()) + " " + num(v.z());
}

std::string origin_xml(const kin::Pose& p) {
  return "<origin xyz=\"" + triple(p.t) + "\" rpy=\"" + triple(rpy_from_rotation(p.R)) + "\"/>";
}

kin::Vec3 to_eigen(const c3::Vec3& v) {
  return kin::Vec3{v.x, v.y, v.z};
}

}  // namespace

std::string arm_prefix(kin::Arm a) {
  return a == kin::Arm::kLeft ? "left" : "right";
}

std::string joint_name(kin::Arm a, std::size_t j) {
  return arm_prefix(a) + "_joint_" + std::to_string(j + 1);
}

std::string link_name(kin::Arm a, std::size_t k) {
  return k == 0 ? arm_prefix(a) + "_base_link" : arm_prefix(a) + "_link_" + std::to_string(k);
}

kin::Vec3 rpy_from_rotation(const kin::Mat3& r) {
  const double cp = std::hypot(r(0, 0), r(1, 0));
  const double pitch = std::atan2(-r(2, 0), cp);
  if (cp < 1e-12) {
    // Gimbal lock: only roll - yaw (pitch = +pi/2) or roll + yaw (-pi/2) is defined.
    return kin::Vec3{std::atan2(-r(1, 2), r(1, 1)), pitch, 0.0};
  }
  return kin::Vec3{std::atan2(r(2, 1), r(2, 2)), pitch, std::atan2(r(1, 0), r(0, 0))};
}

kin::Mat3 rotation_from_rpy(const kin::Vec3& rpy) {
  return rot_z(rpy.z()) * rot_y(rpy.y()) * rot_x(rpy.x());
}

kin::Pose joint_origin(const kin::ArmModel& m, std::size_t j) {
  kin::Pose turn{rot_z(m.mapping.offset[j]), kin::Vec3::Zero()};
  if (j == 0) {
    return turn;
  }
  return dh_row_pose(kin::dh_table(m.dim)[j - 1]) * turn;
}

kin::Pose tool0_origin(const kin::ArmModel& m) {
  return dh_row_pose(kin::dh_table(m.dim)[kin::kDof - 1]);
}

kin::Pose flange_origin(const kin::ArmModel& m) {
  return tool0_origin(m) * kin::Pose{rot_y(-kHalfPi), kin::Vec3::Zero()};
}

std::array<LinkCapsule, rt::kCapsuleCount> arm_capsules(const rt::ControllerConfig& c) {
  const kin::ArmModel& m = c.safety.model;
  // Any pose will do: every end point is rigid in its link (the tests check random ones).
  // All theta = 0 and the base frame keep the numbers free of rounding (0.25, not
  // 0.25000000000000006).
  const kin::JointArray q = kin::epson_from_dh(m.mapping, kin::JointArray{});
  rt::LinkPoints pts{};
  rt::link_points(m, rt::Pose3{}, c.safety.tool_length, q, pts);
  const kin::ArmKinematics k = kin::fk_all(m, q);
  const kin::JointArray theta = kin::dh_from_epson(m.mapping, q);
  std::array<LinkCapsule, rt::kCapsuleCount> out{};
  for (std::size_t i = 0; i < rt::kCapsuleCount; ++i) {
    const std::size_t link = kCapsuleLink[i];
    // <arm>_link_k is DH frame k-1 turned by theta_k about its z (the base for k = 0).
    const kin::Pose link_from_base =
        (link == 0 ? kin::Pose{}
                   : k.frame[link - 1] * kin::Pose{rot_z(theta[link - 1]), kin::Vec3::Zero()})
            .inverse();
    out[i] =
        LinkCapsule{link, link_from_base * to_eigen(pts[i]), link_from_base * to_eigen(pts[i + 1]),
                    c.safety.capsule_radius[i], kCapsuleName[i]};
  }
  return out;
}

namespace {

// The <collision> and <visual> elements of one capsule: a cylinder between the end points
// and a sphere on each (one sphere when they coincide; nothing for radius 0). The same
// shapes are the collision and the visual geometry (so that RViz shows them).
std::string capsule_xml(const LinkCapsule& cap, const std::string& arm) {
  struct Shape {
    std::string name;
    kin::Vec3 xyz;
    kin::Vec3 rpy;
    std::string geometry;
  };
  if (!(cap.radius > 0.0)) {
    return {};
  }
  const std::string name = arm + "_" + cap.name;
  const std::string r = num(cap.radius);
  const kin::Vec3 axis = cap.b - cap.a;
  const double length = axis.norm();
  std::vector<Shape> shapes;
  if (length > 1e-12) {
    // The cylinder's axis is its frame's z, its origin the centre: z = Rz(yaw) Ry(pitch) e_z.
    const kin::Vec3 rpy{0.0, std::atan2(std::hypot(axis.x(), axis.y()), axis.z()),
                        std::atan2(axis.y(), axis.x())};
    shapes.push_back({name + "_cylinder", 0.5 * (cap.a + cap.b), rpy,
                      "<cylinder radius=\"" + r + "\" length=\"" + num(length) + "\"/>"});
  }
  shapes.push_back(
      {name + "_sphere_a", cap.a, kin::Vec3::Zero(), "<sphere radius=\"" + r + "\"/>"});
  if (length > 1e-12) {
    shapes.push_back(
        {name + "_sphere_b", cap.b, kin::Vec3::Zero(), "<sphere radius=\"" + r + "\"/>"});
  }
  std::string out;
  for (const std::string element : {"collision", "visual"}) {
    const std::string material =
        element == "visual" ? "<material name=\"c3_" + arm + "\"/>" : std::string();
    for (const Shape& s : shapes) {
      out += "    <" + element + " name=\"" + s.name + "\"><origin xyz=\"" + triple(s.xyz) +
             "\" rpy=\"" + triple(s.rpy) + "\"/>" + "<geometry>" + s.geometry + "</geometry>" +
             material + "</" + element + ">\n";
    }
  }
  return out;
}

std::string link_xml(const std::string& name, const std::string& body) {
  return body.empty() ? "  <link name=\"" + name + "\"/>\n"
                      : "  <link name=\"" + name + "\">\n" + body + "  </link>\n";
}

std::string fixed_joint_xml(const std::string& name, const std::string& parent,
                            const std::string& child, const kin::Pose& origin) {
  return "  <joint name=\"" + name + "\" type=\"fixed\"><parent link=\"" + parent +
         "\"/><child link=\"" + child + "\"/>" + origin_xml(origin) + "</joint>\n";
}

std::string revolute_joint_xml(const rt::ControllerConfig& c, kin::Arm a, std::size_t j) {
  const kin::ArmModel& m = c.safety.model;
  const rt::JointCaps caps = rt::derive_caps(c.safety);
  return "  <joint name=\"" + joint_name(a, j) + "\" type=\"revolute\"><parent link=\"" +
         link_name(a, j) + "\"/><child link=\"" + link_name(a, j + 1) + "\"/>" +
         origin_xml(joint_origin(m, j)) + "<axis xyz=\"0 0 " + num(m.mapping.sign[j]) +
         "\"/><limit lower=\"" + num(m.limits.q_min[j]) + "\" upper=\"" + num(m.limits.q_max[j]) +
         "\" velocity=\"" + num(caps.v_max[j]) + "\" effort=\"" + num(kPlaceholderEffortNm) +
         "\"/></joint>\n";
}

// One arm: its base link on base_link, six revolute joints, the flange, tool0 and tcp.
std::string arm_xml(const rt::ControllerConfig& c, kin::Arm a) {
  const kin::ArmModel& m = c.safety.model;
  const kin::CellModel cell = kin::make_cell(c.ik.cell, m);
  const std::string arm = arm_prefix(a);
  const std::array<LinkCapsule, rt::kCapsuleCount> caps = arm_capsules(c);
  std::string out = "  <!-- " + arm + " arm -->\n";
  for (std::size_t k = 0; k <= kin::kDof; ++k) {
    std::string body;
    for (const LinkCapsule& cap : caps) {
      if (cap.link == k) {
        body += capsule_xml(cap, arm);
      }
    }
    out += link_xml(link_name(a, k), body);
    out += k == 0 ? fixed_joint_xml(arm + "_base_joint", "base_link", link_name(a, 0), cell.base(a))
                  : revolute_joint_xml(c, a, k - 1);
  }
  const std::string link6 = link_name(a, kin::kDof);
  out += link_xml(arm + "_flange", "");
  out += fixed_joint_xml(arm + "_link_6_to_flange", link6, arm + "_flange", flange_origin(m));
  out += link_xml(arm + "_tool0", "");
  out += fixed_joint_xml(arm + "_flange_to_tool0", arm + "_flange", arm + "_tool0",
                         flange_origin(m).inverse() * tool0_origin(m));
  out += link_xml(arm + "_tcp", "");
  out += fixed_joint_xml(arm + "_tool0_to_tcp", arm + "_tool0", arm + "_tcp", m.tool);
  return out;
}

}  // namespace

std::string make_urdf(const rt::ControllerConfig& c) {
  std::string out =
      "<?xml version=\"1.0\"?>\n"
      "<!-- Generated by `c3-kin urdf` from the kin model (DH table, q <-> theta mapping,\n"
      "     joint ranges), the cell config (cell.*) and the supervisor's config (safety.*).\n"
      "     Do not edit: regenerate (docs/urdf.md). Units: m, rad, rad/s; effort is a\n"
      "     placeholder. Joint angles are Epson's q. Each collision capsule of the\n"
      "     supervisor is a cylinder and two spheres (URDF has no capsule). -->\n"
      "<robot name=\"c3_cell\">\n"
      "  <material name=\"c3_left\"><color rgba=\"0.95 0.55 0.1 1\"/></material>\n"
      "  <material name=\"c3_right\"><color rgba=\"0.1 0.45 0.9 1\"/></material>\n";
  out += link_xml("world", "");
  out += link_xml("base_link", "");
  out += fixed_joint_xml("world_to_base_link", "world", "base_link", kin::Pose{});
  for (kin::Arm a : kArmList) {
    out += arm_xml(c, a);
  }
  return out + "</robot>\n";
}

namespace {

std::string list(const kin::JointArray& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < v.size(); ++i) {
    out += (i == 0 ? "" : ", ") + num(v[i]);
  }
  return out + "]";
}

std::string pose_yaml(const kin::Pose& p) {
  const kin::Vec3 rpy = rpy_from_rotation(p.R);
  return "{xyz: [" + num(p.t.x()) + ", " + num(p.t.y()) + ", " + num(p.t.z()) + "], rpy: [" +
         num(rpy.x()) + ", " + num(rpy.y()) + ", " + num(rpy.z()) + "]}";
}

std::string joints_yaml(const rt::ControllerConfig& c) {
  const kin::ArmModel& m = c.safety.model;
  const rt::JointCaps caps = rt::derive_caps(c.safety);
  std::string out = "  joints:\n";
  for (kin::Arm a : kArmList) {
    out += "    " + arm_prefix(a) + ": [";
    for (std::size_t j = 0; j < kin::kDof; ++j) {
      out += (j == 0 ? "" : ", ") + joint_name(a, j);
    }
    out += "]\n";
  }
  kin::JointArray margin{};
  for (std::size_t j = 0; j < kin::kDof; ++j) {
    margin[j] = c.safety.range_margin[j];
  }
  out += "    lower: " + list(m.limits.q_min) + "  # joint ranges (URDF limits)\n";
  out += "    upper: " + list(m.limits.q_max) + "\n";
  out += "    velocity: " + list(caps.v_max) + "  # supervisor caps (URDF limits)\n";
  out += "    velocity_catalogue: " + list(m.limits.qd_max) + "  # seed Table 4.1\n";
  out += "    range_margin: " + list(margin) + "  # supervisor: kept inside the range\n";
  out += "    effort_placeholder: " + num(kPlaceholderEffortNm) + "  # N m, not a rating\n";
  return out;
}

}  // namespace

std::string make_params_yaml(const rt::ControllerConfig& c) {
  const kin::ArmModel& m = c.safety.model;
  const kin::CellModel cell = kin::make_cell(c.ik.cell, m);
  std::string out =
      "# Generated by `c3-kin urdf` from the same data as the URDF (docs/urdf.md); do not\n"
      "# edit: regenerate. Units: m, rad, rad/s. Joint angles are Epson's q; DH theta =\n"
      "# sign * q + offset. xacro: ${xacro.load_yaml('c3_cell.yaml')}.\n"
      "robot_name: c3_cell\n"
      "cell:\n";
  out += "  separation: " + num(c.ik.cell.separation) + "  # between the J1 axes\n";
  out += "  mount_z: " + num(c.ik.cell.mount_z) + "  # world z of the mounting plates\n";
  out += "  world_from_base:  # <arm>_base_joint\n";
  for (kin::Arm a : kArmList) {
    out += "    " + arm_prefix(a) + ": " + pose_yaml(cell.base(a)) + "\n";
  }
  out += "arm:\n  dh:  # standard DH rows: RotZ(theta) TransZ(d) TransX(a) RotX(alpha)\n";
  for (const kin::DhRow& row : kin::dh_table(m.dim)) {
    out += "    - {a: " + num(row.a) + ", alpha: " + num(row.alpha) + ", d: " + num(row.d) + "}\n";
  }
  out +=
      "  mapping: {sign: " + list(m.mapping.sign) + ", offset: " + list(m.mapping.offset) + "}\n";
  out += "  tool: " + pose_yaml(m.tool) + "  # tool0 -> tcp\n";
  out += joints_yaml(c);
  out += "safety:\n  tool_length: " + num(c.safety.tool_length) +
         "  # flange to tool tip (tool capsule)\n  capsules:\n";
  for (const LinkCapsule& cap : arm_capsules(c)) {
    out += "    - {name: " + std::string(cap.name) + ", link: " +
           (cap.link == 0 ? std::string("base_link") : "link_" + std::to_string(cap.link)) +
           ", radius: " + num(cap.radius) + "}\n";
  }
  return out;
}

}  // namespace c3::urdf
