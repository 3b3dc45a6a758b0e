// c3-kin: forward and inverse kinematics of one Epson C3 arm, for people and scripts.
//
//   c3-kin fk Q1 Q2 Q3 Q4 Q5 Q6                  Epson joint angles, degrees
//   c3-kin ik X Y Z RX RY RZ [--seed Q1..Q6]     mm and degrees (Euler XYZ, seed eq. 3.5)
//   c3-kin urdf [--config FILE] [-o FILE] [--params FILE]   the dual-arm cell as URDF
//   c3-kin reach [--step M] [--half-extent M]    each arm's usable workspace and derived
//                                                box (kin/reach.hpp), default config
//
// Poses are in the arm base frame unless --world --arm left|right (docs/kinematics.md
// draws both). Output: one JSON object on stdout (urdf: the URDF, docs/urdf.md). Exit
// status: 0 on success, 1 for bad arguments, a bad configuration file or an unwritable
// output (message on stderr), 3 when ik finds no valid solution or none the selector
// accepts (the JSON still says why).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "c3/kin/kin.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/clearance.hpp"
#include "c3/rt/controller.hpp"

#include "teleop_config.hpp"
#include "urdf.hpp"

namespace {

using c3::kin::deg2rad;
using c3::kin::rad2deg;
using json = nlohmann::ordered_json;  // NOLINT(readability-identifier-naming): keys in order
namespace kin = c3::kin;

constexpr int kExitBadArgs = 1;
constexpr int kExitNoSolution = 3;

struct Options {
  std::vector<double> values;  // the six positional numbers
  std::vector<double> seed_deg;
  bool world = false;
  std::string arm;
  double separation = kin::CellConfig{}.separation;
  double duration = 1.0;
  // urdf
  std::string config;         // c3-teleop's TOML file; empty: the defaults
  std::string output = "-";   // the URDF; "-": stdout
  std::string params_output;  // the YAML parameters; empty: none
};

// `c3-kin reach`: the grid and how the default boxes are made from the derived ones.
struct ReachOptions {
  double step = 0.02;         // m
  double half_extent = 0.40;  // m, per axis around the home TCP
  double inset = 0.010;       // m, safety margin per face (ADR 0090)
  double round = 0.005;       // m
  bool cone = true;
};

json vec3_json(const kin::Vec3& v, double scale) {
  return json::array({v.x() * scale, v.y() * scale, v.z() * scale});
}

json rotation_json(const kin::Mat3& rot) {
  json rows = json::array();
  for (int r = 0; r < 3; ++r) {
    rows.push_back(json::array({rot(r, 0), rot(r, 1), rot(r, 2)}));
  }
  return rows;
}

json joints_deg_json(const kin::JointArray& q) {
  json a = json::array();
  for (double v : q) {
    a.push_back(rad2deg(v));
  }
  return a;
}

json pose_json(const kin::Pose& p) {
  return json{{"position_mm", vec3_json(p.t, 1000.0)},
              {"rotation", rotation_json(p.R)},
              {"euler_xyz_deg", vec3_json(kin::euler_xyz_from_rotation(p.R), rad2deg(1.0))}};
}

json measures_json(const kin::SingularityMeasures& s) {
  return json{{"wrist", s.wrist},
              {"elbow", s.elbow},
              {"shoulder", s.shoulder},
              {"r_wc_mm", s.r_wc * 1000.0}};
}

json branch_json(std::uint8_t b) {
  return json{{"bits", b},
              {"shoulder", (b & kin::kBranchBack) != 0 ? "back" : "front"},
              {"elbow", (b & kin::kBranchElbowB) != 0 ? "B" : "A"},
              {"wrist", (b & kin::kBranchFlip) != 0 ? "flip" : "noflip"}};
}

bool all_finite(const std::vector<double>& v) {
  for (double x : v) {
    if (!std::isfinite(x)) {
      return false;
    }
  }
  return true;
}

kin::JointArray joints_from_deg(const std::vector<double>& d) {
  kin::JointArray q{};
  for (std::size_t i = 0; i < kin::kDof; ++i) {
    q[i] = deg2rad(d[i]);
  }
  return q;
}

int fail(const std::string& msg) {
  std::cerr << "c3-kin: " << msg << "\n";
  return kExitBadArgs;
}

struct Frame {
  kin::Pose world_from_base;  // identity in the base frame
  json describe;
};

// Builds the cell and the frame the user speaks in; empty message on success.
std::string make_frame(const Options& o, kin::CellModel& cell, Frame& f) {
  kin::CellConfig cc;
  cc.separation = o.separation;
  if (const c3::ConfigError e = cc.validate(); !e.ok()) {
    return std::string("--separation: ") + e.reason;
  }
  cell = kin::make_cell(cc, kin::c3_default_model());
  if (!o.world) {
    if (!o.arm.empty()) {
      return "--arm needs --world (poses are in the arm base frame otherwise)";
    }
    f.world_from_base = kin::Pose{};
    f.describe = json{{"frame", "base"}};
    return {};
  }
  if (o.arm != "left" && o.arm != "right") {
    return "--world needs --arm left|right";
  }
  const c3::kin::Arm a = o.arm == "left" ? c3::kin::Arm::kLeft : c3::kin::Arm::kRight;
  f.world_from_base = cell.base(a);
  f.describe = json{{"frame", "world"}, {"arm", o.arm}, {"separation_m", o.separation}};
  return {};
}

int run_fk(const Options& o) {
  if (o.values.size() != kin::kDof || !all_finite(o.values)) {
    return fail("fk needs six finite joint angles in degrees: Q1 Q2 Q3 Q4 Q5 Q6");
  }
  kin::CellModel cell;
  Frame f;
  if (const std::string e = make_frame(o, cell, f); !e.empty()) {
    return fail(e);
  }
  const kin::ArmModel& m = cell.arm[0];
  const kin::JointArray q = joints_from_deg(o.values);
  const kin::ArmKinematics k = kin::to_world(kin::fk_all(m, q), f.world_from_base);
  json out = f.describe;
  out["q_deg"] = joints_deg_json(q);
  out["within_limits"] = kin::within_limits(m.limits, q);
  out["flange"] = pose_json(k.flange());
  out["wrist_centre_mm"] = vec3_json(k.wrist_centre(), 1000.0);
  out["singularity"] = measures_json(kin::singularity_measures(m, q));
  std::cout << out.dump(2) << "\n";
  return 0;
}

int run_ik(const Options& o) {
  if (o.values.size() != kin::kDof || !all_finite(o.values)) {
    return fail("ik needs six finite numbers: X Y Z (mm) RX RY RZ (deg, Euler XYZ)");
  }
  if (!o.seed_deg.empty() && (o.seed_deg.size() != kin::kDof || !all_finite(o.seed_deg))) {
    return fail("--seed needs six finite joint angles in degrees");
  }
  if (!std::isfinite(o.duration) || o.duration <= 0.0) {
    return fail("--duration must be a positive number of seconds");
  }
  kin::CellModel cell;
  Frame f;
  if (const std::string e = make_frame(o, cell, f); !e.empty()) {
    return fail(e);
  }
  const kin::ArmModel& m = cell.arm[0];
  const kin::Vec3 p_mm(o.values[0], o.values[1], o.values[2]);
  const kin::Vec3 e_deg(o.values[3], o.values[4], o.values[5]);
  const kin::Pose target_user{kin::rotation_from_euler_xyz(e_deg * deg2rad(1.0)), p_mm * 1e-3};
  const kin::Pose target_base = f.world_from_base.inverse() * target_user;
  const kin::JointArray seed = o.seed_deg.empty() ? kin::JointArray{} : joints_from_deg(o.seed_deg);

  kin::IkResult r;
  const kin::IkStatus st = kin::solve_ik(m, target_base, seed, r);
  json out = f.describe;
  out["target"] =
      json{{"position_mm", vec3_json(p_mm, 1.0)}, {"euler_xyz_deg", vec3_json(e_deg, 1.0)}};
  out["seed_deg"] = joints_deg_json(seed);
  out["status"] = kin::to_string(st);
  json singular = json::array();
  if ((r.singular & kin::kSingularWrist) != 0) {
    singular.push_back("wrist");
  }
  if ((r.singular & kin::kSingularElbow) != 0) {
    singular.push_back("elbow");
  }
  if ((r.singular & kin::kSingularShoulder) != 0) {
    singular.push_back("shoulder");
  }
  out["singular"] = singular;
  out["candidates"] = r.candidates.size();
  json sols = json::array();
  for (std::size_t i = 0; i < r.candidates.size(); ++i) {
    const kin::IkCandidate& c = r.candidates[i];
    if (!c.valid) {
      continue;
    }
    sols.push_back(json{{"index", i},
                        {"q_deg", joints_deg_json(c.q)},
                        {"branch", branch_json(c.branch)},
                        {"singularity", measures_json(kin::singularity_measures(m, c.q))}});
  }
  out["solutions"] = sols;

  kin::BranchSelector sel(m, kin::SelectorConfig{});
  if (!o.seed_deg.empty()) {
    sel.seed(kin::branch_of(m, seed));
  }
  const auto s = sel.select(r, seed, o.duration);
  out["selection"] = json{{"duration_s", o.duration},
                          {"status", kin::to_string(s.ok() ? kin::SelectStatus::kOk : s.error())}};
  if (s.ok()) {
    const kin::Selection& v = s.value();
    out["selected"] = json{{"index", v.index},
                           {"q_deg", joints_deg_json(v.q)},
                           {"branch", branch_json(v.branch)},
                           {"required_time_s", v.required_time},
                           {"cost_s", v.cost}};
  } else {
    out["selected"] = nullptr;
    out["selection"]["fastest_time_s"] = sel.diagnostics().fastest_time;
  }
  std::cout << out.dump(2) << "\n";
  return s.ok() ? 0 : kExitNoSolution;
}

// Writes `text` to `path` ("-": stdout); empty message on success.
std::string write_text(const std::string& path, const std::string& text) {
  if (path == "-") {
    std::cout << text;
    std::cout.flush();
    return std::cout ? std::string() : "cannot write to stdout";
  }
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
  f.close();
  return f ? std::string() : "cannot write '" + path + "'";
}

// The URDF (and the YAML parameters) of the cell c3-teleop would run with `--config`.
int run_urdf(const Options& o) {
  // As c3-teleop on real drives: the offline keys (sim.*, report.*) do not describe the
  // robot, so they are neither applied nor checked, and not warned about either.
  auto cfg = std::make_unique<c3::teleop::TeleopConfig>();
  c3::app::ConfigSchema schema = c3::teleop::build_schema(*cfg, false);
  std::optional<c3::ConfigError> e =
      o.config.empty() ? schema.validate() : schema.load_file(o.config);
  if (e) {
    return fail("bad configuration: " + e->to_string());
  }
  if (const c3::ConfigError f = c3::teleop::finalize(*cfg); !f.ok()) {
    return fail("bad configuration: " + f.to_string());
  }
  if (!o.params_output.empty()) {
    if (const std::string w =
            write_text(o.params_output, c3::urdf::make_params_yaml(cfg->controller));
        !w.empty()) {
      return fail(w);
    }
  }
  if (const std::string w = write_text(o.output, c3::urdf::make_urdf(cfg->controller));
      !w.empty()) {
    return fail(w);
  }
  return 0;
}

// --- reach ---------------------------------------------------------------------------

json box_json(const kin::Box& b) {
  return json{{"lo_m", vec3_json(b.lo, 1.0)},
              {"hi_m", vec3_json(b.hi, 1.0)},
              {"size_m", vec3_json(b.size(), 1.0)}};
}

json reach_config_json(const kin::ReachConfig& c, const ReachOptions& ro, double margin) {
  json bits = json::object();
  for (const kin::ReachBit b : kin::kReachBits) {
    bits[kin::to_string(b)] = static_cast<int>(b);
  }
  return json{{"step_m", c.step},
              {"half_extent_m", vec3_json(c.half_extent, 1.0)},
              {"tilt_max_deg", rad2deg(c.tilt_max)},
              {"cone_tilts", c.cone_tilts},
              {"cone_azimuths", c.cone_azimuths},
              {"aspect", vec3_json(c.aspect, 1.0)},
              {"thresholds",
               {{"wrist", c.thresholds.wrist},
                {"elbow", c.thresholds.elbow},
                {"shoulder", c.thresholds.shoulder},
                {"limit_margin_deg", rad2deg(c.thresholds.limit_margin)},
                {"cone_limit_margin_deg", rad2deg(c.cone_limit_margin)}}},
              {"inter_arm_margin_m", margin},
              {"inset_m", ro.inset},
              {"round_m", ro.round},
              {"bits", bits}};
}

kin::ReachProblem reach_problem(const c3::rt::ControllerConfig& k, kin::Arm arm,
                                const c3::rt::ArmClearance& clear, const ReachOptions& ro) {
  kin::ReachProblem pb;
  pb.model = k.safety.model;
  pb.arm = arm;
  pb.home = c3::rt::default_home_q();
  pb.config.step = ro.step;
  pb.config.half_extent = kin::Vec3::Constant(ro.half_extent);
  pb.config.tilt_max = ro.cone ? k.ik.mapping.tilt_max : 0.0;
  pb.config.thresholds = kin::warning_thresholds(pb.model, k.ik.dls, k.ik.warn_limit_margin);
  pb.config.cone_limit_margin =
      *std::max_element(k.safety.range_margin.begin(), k.safety.range_margin.end());
  // The proportions the interaction box maps onto (base axis i <- device axis j).
  const kin::CellModel cell = kin::make_cell(k.ik.cell, k.safety.model);
  const kin::Mat3 axes = kin::base_from_device(k.ik.mapping.mode, cell.base(arm));
  const kin::Vec3 hand =
      k.ik.mapping.interaction_box_mm[kin::index(kin::hand_for_arm(k.ik.mapping.mode, arm))].size();
  for (int i = 0; i < 3; ++i) {
    Eigen::Index j = 0;
    axes.row(i).cwiseAbs().maxCoeff(&j);
    pb.config.aspect[i] = hand[j];
  }
  pb.clearance = [&clear](kin::Arm a, const kin::JointArray& q) { return clear.check(a, q); };
  return pb;
}

json reach_arm_json(const kin::ReachProblem& pb, const kin::ArmReach& r, const ReachOptions& ro,
                    const kin::Box& configured) {
  const kin::BoxCheck chk = kin::check_box(pb, configured, 0.5 * ro.step);
  json reasons = json::array();
  for (const std::uint8_t b : r.reason) {
    reasons.push_back(static_cast<int>(b));
  }
  json box = box_json(r.box);
  box["ok"] = r.box_ok;
  box["checks"] = r.box_checks;
  json conf = box_json(configured);
  conf["points"] = chk.points;
  conf["failed"] = chk.failed;
  conf["reasons"] = static_cast<int>(chk.reasons);
  return json{{"arm", r.arm == kin::Arm::kLeft ? "left" : "right"},
              {"home_q_deg", joints_deg_json(pb.home)},
              {"home_tcp_m", vec3_json(r.home_tcp.t, 1.0)},
              {"home_branch", static_cast<int>(r.home_branch)},
              {"grid",
               {{"origin_m", vec3_json(r.grid.origin, 1.0)},
                {"step_m", r.grid.step},
                {"n", r.grid.n},
                {"index", "(i * n[1] + j) * n[2] + k"}}},
              {"usable_count", r.usable_count},
              {"reason", reasons},
              {"derived_box", box},
              {"default_from_derived", box_json(kin::inset_box(r.box, ro.inset, ro.round))},
              {"configured_box", conf}};
}

int run_reach(const ReachOptions& ro) {
  if (!(ro.step >= 0.001) || !(ro.half_extent >= ro.step) || !(ro.half_extent <= 2.0) ||
      !(ro.inset >= 0.0) || !(ro.round > 0.0)) {
    return fail(
        "reach needs --step >= 0.001, step <= --half-extent <= 2, --inset >= 0, "
        "--round > 0 (m)");
  }
  const c3::rt::ControllerConfig k = c3::rt::default_controller_config();
  const c3::rt::JointVec home = c3::rt::default_home_q();
  const c3::rt::ArmClearance clear(k.safety, {home, home});
  const kin::CellModel cell = kin::make_cell(k.ik.cell, k.safety.model);
  json arms = json::array();
  json scale = json::array();
  kin::ReachConfig shown;
  for (const kin::Arm a : {kin::Arm::kLeft, kin::Arm::kRight}) {
    const kin::ReachProblem pb = reach_problem(k, a, clear, ro);
    shown = pb.config;
    const kin::ArmReach r = kin::analyse_reach(pb);
    arms.push_back(reach_arm_json(pb, r, ro, k.ik.mapping.safe_box[kin::index(a)]));
    const kin::HandMapper hm(k.ik.mapping, cell, a);
    scale.push_back(vec3_json(hm.scale(), 1.0));
  }
  json out;
  out["config"] = reach_config_json(shown, ro, clear.inter_arm_margin());
  out["arms"] = arms;
  out["configured_scale"] = scale;  // k per device axis (x, y, z) of the configured boxes
  std::cout << out.dump() << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Forward and inverse kinematics of one Epson C3 arm (JSON on stdout).\n"
      "Joint angles are Epson's (degrees); positions mm; orientations Euler XYZ (deg).\n"
      "Exit: 0 ok, 1 bad arguments, 3 no (selectable) IK solution."};
  app.require_subcommand(1);
  Options o;
  auto add_frame = [&o](CLI::App* sub) {
    sub->add_flag("--world", o.world, "Poses in the cell's world frame (needs --arm)");
    sub->add_option("--arm", o.arm, "Which arm's base for --world")
        ->check(CLI::IsMember({"left", "right"}));
    sub->add_option("--separation", o.separation, "Distance between the J1 axes (m)");
  };
  CLI::App* fk = app.add_subcommand("fk", "Flange pose of joint angles Q1..Q6 (deg)");
  fk->add_option("q", o.values, "Q1 Q2 Q3 Q4 Q5 Q6 (deg)")->required()->expected(6);
  add_frame(fk);
  CLI::App* ik = app.add_subcommand("ik", "Every valid IK solution and the selected one");
  ik->add_option("pose", o.values, "X Y Z (mm) RX RY RZ (deg)")->required()->expected(6);
  ik->add_option("--seed", o.seed_deg, "Current joints Q1..Q6 (deg); default all zero")
      ->expected(6);
  ik->add_option("--duration", o.duration,
                 "Segment the selection must reach the solution in (s); default 1");
  add_frame(ik);
  CLI::App* urdf = app.add_subcommand(
      "urdf", "The dual-arm cell as URDF (joint names <arm>_joint_1..6, Epson q; docs/urdf.md)");
  urdf->add_option("-c,--config", o.config,
                   "c3-teleop's TOML configuration (cell.*, safety.*); default: the defaults");
  urdf->add_option("-o,--output", o.output, "URDF file; default '-' (stdout)");
  urdf->add_option("--params", o.params_output,
                   "Also write the numbers as YAML (for xacro) to this file");
  ReachOptions ro;
  CLI::App* reach = app.add_subcommand(
      "reach", "Each arm's usable workspace at the home orientation and its derived box");
  reach->add_option("--step", ro.step, "Grid step (m); default 0.02");
  reach->add_option("--half-extent", ro.half_extent,
                    "Grid half-size around the home TCP per axis (m); default 0.40");
  reach->add_option("--inset", ro.inset,
                    "Margin per face from a derived box to its default (m); default 0.010");
  reach->add_option("--round", ro.round, "Default boxes on multiples of this (m); default 0.005");
  reach->add_flag("!--no-cone", ro.cone, "Check the home orientation only, not the tilt cone");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitBadArgs;
  }
  if (fk->parsed()) {
    return run_fk(o);
  }
  if (urdf->parsed()) {
    return run_urdf(o);
  }
  if (reach->parsed()) {
    return run_reach(ro);
  }
  return run_ik(o);
}
