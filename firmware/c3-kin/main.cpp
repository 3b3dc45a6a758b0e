// c3-kin: forward and inverse kinematics of one Epson C3 arm, for people and scripts.
//
//   c3-kin fk Q1 Q2 Q3 Q4 Q5 Q6                  Epson joint angles, degrees
//   c3-kin ik X Y Z RX RY RZ [--seed Q1..Q6]     mm and degrees (Euler XYZ, seed eq. 3.5)
//   c3-kin urdf [--config FILE] [-o FILE] [--params FILE]   the dual-arm cell as URDF
//
// Poses are in the arm base frame unless --world --arm left|right (docs/kinematics.md
// draws both). Output: one JSON object on stdout (urdf: the URDF, docs/urdf.md). Exit
// status: 0 on success, 1 for bad arguments, a bad configuration file or an unwritable
// output (message on stderr), 3 when ik finds no valid solution or none the selector
// accepts (the JSON still says why).
#include <CLI/CLI.hpp>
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
  return run_ik(o);
}
