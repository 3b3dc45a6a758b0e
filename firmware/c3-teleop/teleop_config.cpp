#include "teleop_config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <utility>

#include "c3/kin/cell.hpp"

namespace c3::teleop {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kMs = 1e-3;

std::optional<std::string> from_cstr(const char* e) {
  if (e == nullptr) {
    return std::nullopt;
  }
  return std::string(e);
}
std::optional<std::string> from_string(const std::string& e) {
  if (e.empty()) {
    return std::nullopt;
  }
  return e;
}

const char* plane_name(rt::ZonePlane p) {
  return p == rt::ZonePlane::kQ1Q2 ? "q1q2" : "q2q3";
}

// safety.zones.<arm>: an array of tables { plane = "q1q2"|"q2q3", vertices_deg = [[u, v], ...] }.
void bind_zones(app::ConfigSchema& s, const std::string& key,
                FixedVector<rt::Zone, cfg::kMaxZonesPerArm>* zones) {
  auto apply = [zones](const toml::node& n) -> std::optional<std::string> {
    const toml::array* arr = n.as_array();
    if (arr == nullptr) {
      return "expected an array of zone tables";
    }
    if (arr->empty()) {
      // Almost certainly a mistake, and a dangerous one: it removes every forbidden zone
      // of this arm. The zones are the cell's (docs/safety.md); list them.
      return "an empty list would remove every forbidden zone of this arm: list at least one "
             "zone";
    }
    FixedVector<rt::Zone, cfg::kMaxZonesPerArm> out;
    for (std::size_t i = 0; i < arr->size(); ++i) {
      const toml::table* t = arr->get(i)->as_table();
      const std::string where = "zone " + std::to_string(i) + ": ";
      if (t == nullptr) {
        return where + "expected a table {plane, vertices_deg}";
      }
      rt::Zone z;
      const auto plane = (*t)["plane"].value<std::string>();
      if (!plane || (*plane != "q1q2" && *plane != "q2q3")) {
        return where + "plane must be \"q1q2\" or \"q2q3\"";
      }
      z.plane = *plane == "q1q2" ? rt::ZonePlane::kQ1Q2 : rt::ZonePlane::kQ2Q3;
      const toml::array* vs = (*t)["vertices_deg"].as_array();
      if (vs == nullptr || vs->size() < 3) {
        return where + "vertices_deg must list at least 3 [u, v] points";
      }
      for (std::size_t k = 0; k < vs->size(); ++k) {
        const toml::array* pt = vs->get(k)->as_array();
        if (pt == nullptr || pt->size() != 2) {
          return where + "vertex " + std::to_string(k) + " must be [u_deg, v_deg]";
        }
        const auto u = pt->get(0)->value<double>();
        const auto v = pt->get(1)->value<double>();
        if (!u || !v || !std::isfinite(*u) || !std::isfinite(*v)) {
          return where + "vertex " + std::to_string(k) + " is not two finite numbers";
        }
        if (!z.vertices.push_back(rt::Point2{*u * kDeg, *v * kDeg})) {
          return where + "more than " + std::to_string(cfg::kMaxZoneVertices) + " vertices";
        }
      }
      for (const auto& [name, unused] : *t) {
        if (name.str() != "plane" && name.str() != "vertices_deg") {
          return where + "unknown key '" + std::string(name.str()) + "'";
        }
      }
      if (!out.push_back(z)) {
        return "more than " + std::to_string(cfg::kMaxZonesPerArm) + " zones";
      }
    }
    *zones = out;
    return std::nullopt;
  };
  auto current = [zones] {
    std::string out = "[";
    for (std::size_t i = 0; i < zones->size(); ++i) {
      const rt::Zone& z = (*zones)[i];
      out += std::string(i ? ",\n  " : "\n  ") + "{ plane = \"" + plane_name(z.plane) +
             "\", vertices_deg = [";
      for (std::size_t k = 0; k < z.vertices.size(); ++k) {
        char buf[64];
        std::snprintf(buf, sizeof(buf), "%s[%.3f, %.3f]", k ? ", " : "", z.vertices[k].u / kDeg,
                      z.vertices[k].v / kDeg);
        out += buf;
      }
      out += "] }";
    }
    return out + (zones->empty() ? "]" : "\n]");
  };
  s.custom(key, "zone[]",
           "forbidden joint-space polygons: [{plane = \"q1q2\"|\"q2q3\", vertices_deg = "
           "[[u, v], ...]}]",
           apply, current);
}

}  // namespace

std::string ReportConfig::validate() const {
  if (!(start_delay_s >= 0.1 && start_delay_s <= 10.0)) {
    return "report.start_delay_s: must be in [0.1, 10]";
  }
  if (!(sweep_omega_min_rad_s > 0.0 && sweep_omega_max_rad_s > sweep_omega_min_rad_s)) {
    return "report.sweep_omega_max_rad_s: must exceed sweep_omega_min_rad_s > 0";
  }
  if (sweep_points < 2) {
    return "report.sweep_points: must be >= 2";
  }
  const double nyquist = std::numbers::pi / sweep_frame_interval_s;
  if (sweep_omega_max_rad_s >= nyquist) {
    return "report.sweep_omega_max_rad_s: must stay below the frame rate's Nyquist "
           "frequency pi / sweep_frame_interval_s";
  }
  return {};
}

app::ConfigSchema build_schema(TeleopConfig& c) {
  app::ConfigSchema s;
  rt::ControllerConfig& k = c.controller;
  rt::IkStepConfig& ik = k.ik;
  rt::SafetyConfig& sf = k.safety;
  kin::MapperConfig& mp = ik.mapping;

  // --- rt: the RT core and its threads -------------------------------------------------
  s.integer_with(
      "rt.period_us", "us", "RT task period (interpolation, supervision, HAL I/O)", 20, 10000,
      [&k](std::int64_t v) { k.period_ns = v * 1000; }, [&k] { return k.period_ns / 1000; });
  s.custom(
      "rt.arms", "string[]", "arms under control: [\"left\", \"right\"] or a subset",
      [&k](const toml::node& n) -> std::optional<std::string> {
        const toml::array* arr = n.as_array();
        if (arr == nullptr) {
          return "expected an array of \"left\"/\"right\"";
        }
        if (arr->empty()) {
          return "must list at least one arm";
        }
        std::array<bool, cfg::kArms> on{false, false};
        for (std::size_t i = 0; i < arr->size(); ++i) {
          const auto v = arr->get(i)->value_exact<std::string>();
          if (!v || (*v != "left" && *v != "right")) {
            return "element " + std::to_string(i) + " must be \"left\" or \"right\"";
          }
          bool& arm = on[*v == "left" ? 0 : 1];
          if (arm) {
            return "element " + std::to_string(i) + ": \"" + *v + "\" is listed twice";
          }
          arm = true;
        }
        k.arm_enabled = on;
        return std::nullopt;
      },
      [&k] {
        std::string r = "[";
        if (k.arm_enabled[0])
          r += "\"left\"";
        if (k.arm_enabled[1])
          r += std::string(k.arm_enabled[0] ? ", " : "") + "\"right\"";
        return r + "]";
      });
  s.integer("rt.priority", &c.live.rt.priority, "", "RT task SCHED_FIFO priority", 1, 99)
      .integer("rt.cpu", &c.live.rt.cpu, "", "RT task CPU (-1: no pinning)", -1, 1023)
      .integer("rt.stack_bytes", &c.live.rt.stack_bytes, "bytes", "RT task stack (prefaulted)",
               64 * 1024, 64 * 1024 * 1024)
      .boolean("rt.lock_memory", &c.live.rt.lock_memory, "mlockall before the first tick")
      .boolean("rt.require_rt", &c.live.rt.require_rt,
               "refuse to start without SCHED_FIFO (else: run with normal scheduling, "
               "reported at start and in status)")
      .integer("rt.ik_priority", &c.live.ik_priority, "", "IK task SCHED_FIFO priority", 1, 98)
      .integer("rt.ik_cpu", &c.live.ik_cpu, "", "IK task CPU (-1: no pinning)", -1, 1023)
      .integer("rt.slip_max_consecutive", &k.slips.max_consecutive, "cycles",
               "missed releases in a row (a stall of this many periods) that make a Fault", 1, 1000)
      .integer("rt.slip_max_per_second", &k.slips.max_per_second, "cycles",
               "missed releases within one second that make a Fault", 1, 100000)
      .number("rt.stale_intervals", &k.stale_intervals, "frame intervals",
              "input is stale after this many measured frame intervals without a target", 1.0, 1.0,
              100.0)
      .number("rt.stale_min_ms", &k.stale_min_s, "ms", "lower clamp of the staleness timeout", kMs,
              1.0, 10000.0)
      .number("rt.stale_max_ms", &k.stale_max_s, "ms", "upper clamp of the staleness timeout", kMs,
              1.0, 10000.0)
      .number("rt.power_timeout_s", &k.power_timeout_s, "s",
              "servo on/off must complete within this", 1.0, 0.01, 60.0)
      .number("rt.feedback_timeout_ms", &k.feedback_timeout_s, "ms",
              "powered and no new feedback for this long: Fault", kMs, 0.5, 10000.0)
      .number("rt.following_error_max_deg", &k.following_error_max, "deg",
              "|q_act - q_cmd| beyond this while powered: Fault", kDeg, 0.1, 180.0)
      .integer("rt.status_every_ticks", &k.status_every_ticks, "ticks",
               "status snapshot refresh period", 1, 100000);

  // --- interp: cubic segments (seed 3.16-3.24, corrected a2) ---------------------------
  s.number("interp.min_segment_ms", &k.interp.min_segment_s, "ms",
           "a shorter frame interval is treated as this", kMs, 0.1, 1000.0)
      .number("interp.max_segment_ms", &k.interp.max_segment_s, "ms",
              "a longer frame interval (dropped frames) is spread over at most this", kMs, 0.1,
              5000.0)
      .numbers("interp.hold_decel_rad_s2", k.interp.hold_decel.data(), 6, "rad/s^2",
               "per joint: deceleration of the after-segment ramp", 1.0, 0.0, 1e5)
      .number("interp.accel_limit_fraction", &k.interp.accel_limit_fraction, "",
              "end-velocity shaping keeps the cubic's acceleration within this fraction of "
              "the supervisor's caps",
              1.0, 0.0, 1.0)
      .number("interp.vel_limit_fraction", &k.interp.vel_limit_fraction, "",
              "a segment's planned joint speed stays within this fraction of the "
              "supervisor's caps",
              1.0, 0.0, 1.0)
      .number("interp.max_stretch", &k.interp.max_stretch, "",
              "an infeasible segment is slowed down, all joints together, by up to this "
              "factor before catch-up tracking takes over (ADR 0046)",
              1.0, 1.0, 1000.0);

  // --- safety: the supervisor ---------------------------------------------------------
  s.numbers("safety.range_margin_deg", sf.range_margin.data(), 6, "deg",
            "per joint: margin inside Epson's range", kDeg, 0.0, 30.0)
      .numbers("safety.velocity_fraction", sf.velocity_fraction.data(), 6, "",
               "per joint: velocity cap as a fraction of Table 4.1's maximum speed", 1.0, 0.01, 1.0)
      .numbers("safety.accel_ramp_s", sf.accel_ramp_s.data(), 6, "s",
               "per joint: acceleration cap = max speed / this", 1.0, 0.005, 10.0)
      .number("safety.tcp_speed_max_m_s", &sf.tcp_speed_max, "m/s", "tool tip speed cap", 1.0, 0.01,
              10.0)
      .number("safety.tool_length_m", &sf.tool_length, "m", "flange to tool tip (capsules)", 1.0,
              0.0, 1.0)
      .number("safety.stop_decel_fraction", &sf.stop_decel_fraction, "",
              "controlled stop: deceleration as a fraction of the acceleration cap", 1.0, 0.05, 1.0)
      .number("safety.stop_jerk_time_s", &sf.stop_jerk_time_s, "s",
              "controlled stop: time to reach full deceleration (jerk limit)", 1.0, 0.001, 1.0)
      .number("safety.zone_margin_deg", &sf.zone_margin, "deg",
              "soft prediction margin around the forbidden zones", kDeg, 0.0, 30.0)
      .numbers("safety.capsule_radius_m", sf.capsule_radius.data(), sf.capsule_radius.size(), "m",
               "capsule radii: column, shoulder, upper arm, forearm, wrist, tool", 1.0, 0.0, 0.5)
      .number("safety.min_distance_m", &sf.min_distance, "m",
              "hard minimum distance between the two arms' surfaces", 1.0, 0.0, 1.0)
      .number("safety.distance_soft_margin_m", &sf.distance_soft_margin, "m",
              "extra distance for the soft (speed-dependent) prediction", 1.0, 0.0, 1.0)
      .numbers("safety.box_min_m", &sf.box_min.x, 3, "m", "cell box, lower corner (world)")
      .numbers("safety.box_max_m", &sf.box_max.x, 3, "m", "cell box, upper corner (world)")
      .number("safety.box_soft_margin_m", &sf.box_soft_margin, "m",
              "soft prediction margin inside the cell box", 1.0, 0.0, 1.0);
  bind_zones(s, "safety.zones.left", &sf.zones[0]);
  bind_zones(s, "safety.zones.right", &sf.zones[1]);

  // --- ik: the IK task ----------------------------------------------------------------
  s.integer("ik.confirm_frames", &ik.confirm_frames, "frames",
            "stable-hand confirmation before the clutch engages", 1, 1000)
      .number("ik.confirm_max_speed_mm_s", &ik.confirm_max_speed_mm_s, "mm/s",
              "the palm must be slower than this to engage", 1.0, 1.0, 10000.0)
      .number("ik.end_velocity_gain", &ik.end_velocity_gain, "",
              "gain on each segment's end velocity", 1.0, 0.0, 1.5)
      .number("ik.dls_weight", &ik.dls_weight, "",
              "end velocity: 0 = from consecutive targets, 1 = DLS from the palm velocity "
              "(seed 3.7), between: a blend (ADR 0045)",
              1.0, 0.0, 1.0)
      .number("ik.nominal_segment_ms", &ik.nominal_segment_s, "ms",
              "first segment's duration (no previous frame)", kMs, 1.0, 1000.0)
      .integer("ik.max_hold_failures", &ik.max_hold_failures, "frames",
               "consecutive IK failures held before the arm's target turns invalid", 0, 10000)
      .number("ik.catch_up_segment_s", &ik.catch_up_segment_s, "s",
              "horizon for a target no branch reaches within one frame", 1.0, 0.01, 10.0)
      .number("ik.capture_tolerance_m", &ik.capture_tolerance_m, "m",
              "the clutch accepts a TCP this far outside its safe box", 1.0, 0.0, 0.5);
  s.custom(
      "ik.min_confidence", "float", "hands below this tracker confidence count as absent",
      [&ik](const toml::node& n) -> std::optional<std::string> {
        const auto v = n.value<double>();
        if (!v || !(*v >= 0.0 && *v <= 1.0)) {
          return "expected a number in [0, 1]";
        }
        ik.min_confidence = static_cast<float>(*v);
        return std::nullopt;
      },
      [&ik] { return std::to_string(ik.min_confidence); });

  // --- mapping: hand -> robot (seed 3.4-3.5) -------------------------------------------
  s.choice("mapping.mode", &mp.mode,
           {{"mirror", kin::MapMode::kMirror}, {"direct", kin::MapMode::kDirect}},
           "mirror: operator faces the robot, right hand drives the left arm; direct: right "
           "drives right");
  const char* side[2] = {"left", "right"};
  for (std::size_t a = 0; a < 2; ++a) {
    const std::string hb = std::string("mapping.interaction_box.") + side[a];
    s.numbers(hb + ".lo_mm", mp.interaction_box_mm[a].lo.data(), 3, "mm",
              std::string(side[a]) + " hand's interaction box, lower corner (device frame)")
        .numbers(hb + ".hi_mm", mp.interaction_box_mm[a].hi.data(), 3, "mm",
                 std::string(side[a]) + " hand's interaction box, upper corner (device frame)");
    const std::string sb = std::string("mapping.safe_box.") + side[a];
    s.numbers(sb + ".lo_m", mp.safe_box[a].lo.data(), 3, "m",
              std::string(side[a]) + " arm's safe box, lower corner (arm base frame)")
        .numbers(sb + ".hi_m", mp.safe_box[a].hi.data(), 3, "m",
                 std::string(side[a]) + " arm's safe box, upper corner (arm base frame)");
  }
  s.boolean("mapping.orientation_enabled", &mp.orientation_enabled,
            "follow the palm's orientation (false: keep the reference orientation)")
      .number("mapping.orientation_scale", &mp.orientation_scale, "",
              "gain on the palm's relative rotation angle", 1.0, 0.0, 2.0)
      .number("mapping.max_sample_gap_s", &mp.max_sample_gap_s, "s",
              "longer gaps give zero angular velocity", 1.0, 0.001, 1.0)
      .number("mapping.max_angular_rate_rad_s", &mp.max_angular_rate, "rad/s",
              "estimated hand rotation rates are clamped to this", 1.0, 0.01, 100.0);

  // --- selector / dls (kin) -----------------------------------------------------------
  s.number("selector.speed_fraction", &ik.selector.speed_fraction, "",
           "share of the joint speed limits a segment may plan with", 1.0, 0.01, 1.0)
      .number("selector.sum_weight", &ik.selector.sum_weight, "",
              "weight of the summed joint times against the slowest joint", 1.0, 0.0, 10.0)
      .number("selector.hysteresis_ms", &ik.selector.hysteresis_s, "ms",
              "absolute margin a new branch must win by", kMs, 0.0, 1000.0)
      .number("selector.hysteresis_ratio", &ik.selector.hysteresis_ratio, "",
              "relative margin a new branch must win by", 1.0, 0.0, 0.99)
      .number("dls.linear_speed_design_m_s", &ik.dls.linear_speed_design, "m/s",
              "fastest TCP speed teleoperation asks for (sets the damping thresholds)", 1.0, 0.01,
              10.0)
      .number("dls.angular_speed_design_rad_s", &ik.dls.angular_speed_design, "rad/s",
              "fastest TCP rotation rate teleoperation asks for", 1.0, 0.01, 50.0)
      .number("dls.char_length_m", &ik.dls.char_length, "m",
              "characteristic length weighting rotation against translation", 1.0, 0.01, 5.0)
      .boolean("dls.scale_to_limits", &ik.dls.scale_to_limits,
               "scale joint velocities into the speed limits, keeping their direction");

  // --- cell ---------------------------------------------------------------------------
  s.number("cell.separation_m", &ik.cell.separation, "m",
           "distance between the two J1 axes (assumption: 0.60 m)", 1.0, 0.2, 3.0)
      .number("cell.mount_z_m", &ik.cell.mount_z, "m", "world z of the mounting plates", 1.0, -5.0,
              5.0);

  // --- sim: the SimBus plant ----------------------------------------------------------
  s.number("sim.transport_delay_ms", &c.sim_transport_delay_s, "ms",
           "per joint: setpoint to drive transport delay", kMs, 0.0, 100.0)
      .number("sim.natural_freq_hz", &c.sim.natural_freq_hz, "Hz",
              "servo position loop bandwidth (second-order model)", 1.0, 0.1, 1000.0)
      .number("sim.damping", &c.sim.damping, "", "servo damping ratio", 1.0, 0.05, 5.0)
      .number("sim.velocity_feedforward", &c.sim.velocity_feedforward, "",
              "use of the setpoint velocity as feed-forward", 1.0, 0.0, 1.0)
      .integer("sim.encoder_counts_per_rev", &c.sim.encoder_counts_per_rev, "counts",
               "feedback quantisation", 16, 1LL << 30)
      .number("sim.enable_delay_s", &c.sim.enable_delay_s, "s", "servo-on takes this long", 1.0,
              0.0, 10.0)
      .integer("sim.exchange_period_ticks", &c.sim.exchange_period_ticks, "ticks",
               "setpoints reach the plant every N ticks", 1, 1000);

  // --- canopen ------------------------------------------------------------------------
  s.texts("canopen.interfaces", &c.canopen_interfaces,
          "SocketCAN interface per bus (default: can0 = left arm, can1 = right arm)")
      .text("canopen.log", &c.canopen_log,
            "candump -L log of every frame (empty: none); canplayer replays it")
      .number("canopen.bus_load_limit", &c.canopen.bus_load_limit, "",
              "refuse to start above this worst-case bus load", 1.0, 0.05, 1.0)
      .integer("canopen.sync_period_ticks", &c.canopen.timing.sync_period_ticks, "ticks",
               "SYNC + PDO exchange every N RT ticks", 1, 1000)
      .integer("canopen.heartbeat_timeout_ms", &c.canopen.timing.heartbeat_timeout_ms, "ms",
               "a drive heartbeat older than this is lost", 1, 60000)
      .integer("canopen.tpdo_miss_limit", &c.canopen.timing.tpdo_miss_limit, "cycles",
               "SYNC cycles without an on-time TPDO before a fault", 1, 1000)
      .number("canopen.tpdo_deadline_fraction", &c.canopen.timing.tpdo_deadline_fraction, "",
              "a TPDO is on time within this fraction of the SYNC period after its SYNC", 1.0, 0.05,
              1.0)
      .integer("canopen.drive_master_timeout_ms", &c.canopen.timing.drive_master_timeout_ms, "ms",
               "0x1016: a drive faults when the master's heartbeat is missing this long", 0, 60000)
      .integer("canopen.frozen_cycles", &c.canopen.monitor.frozen_cycles, "cycles",
               "feedback bit-identical this many SYNC cycles while the target moves: fault "
               "(0: off)",
               0, 100000);
  std::int64_t* step_ns = &c.canopen.power.step_timeout_ns;
  s.integer_with(
      "canopen.power_step_timeout_ms", "ms",
      "each CiA 402 power transition must show in the statusword within this", 1, 60000,
      [step_ns](std::int64_t v) { *step_ns = v * 1'000'000; },
      [step_ns] { return *step_ns / 1'000'000; });

  // --- input --------------------------------------------------------------------------
  comms::ValidatorConfig& v = c.input.validation;
  s.numbers("input.validation.position_min_mm", v.position_min_mm.data(), 3, "mm",
            "palm position box, lower corner (device frame)")
      .numbers("input.validation.position_max_mm", v.position_max_mm.data(), 3, "mm",
               "palm position box, upper corner (device frame)")
      .number("input.validation.max_speed_mm_s", &v.max_speed_mm_s, "mm/s",
              "bound on palm speed, reported and implied", 1.0, 1.0, 1e6)
      .number("input.validation.jump_slack_mm", &v.jump_slack_mm, "mm",
              "added to max speed x dt before a position change is a jump", 1.0, 0.0, 1e4)
      .number("input.validation.unit_tolerance", &v.unit_tolerance, "",
              "| |v| - 1 | allowed for normal and direction", 1.0, 0.0, 1.0)
      .number("input.validation.perpendicular_tolerance", &v.perpendicular_tolerance, "",
              "|normal . direction| allowed", 1.0, 0.0, 1.0)
      .number("input.validation.min_confidence", &v.min_confidence, "",
              "hands below this confidence are dropped (0: off)", 1.0, 0.0, 1.0)
      .integer("input.validation.min_interval_us", &v.min_interval_us, "us",
               "shortest accepted frame interval", 0, 1000000)
      .integer("input.validation.gap_interval_us", &v.gap_interval_us, "us",
               "a longer interval is a gap: hands are re-acquired", 1, 60000000)
      .integer("input.validation.max_jump_us", &v.max_jump_us, "us",
               "a longer interval (or a step back) is a clock jump", 1, 600000000)
      .number("input.validation.min_rate_hz", &v.min_rate_hz, "Hz", "smoothed frame rate floor",
              1.0, 0.0, 10000.0)
      .number("input.validation.max_rate_hz", &v.max_rate_hz, "Hz", "smoothed frame rate ceiling",
              1.0, 1.0, 100000.0)
      .integer("input.validation.rate_window", &v.rate_window, "frames",
               "smoothing of the rate estimate", 1, 10000)
      .integer("input.validation.resync_frames", &v.resync_frames, "frames",
               "consistent frames after which a jump is followed", 1, 1000)
      .integer("input.validation.max_source_lead_us", &v.max_source_lead_us, "us",
               "reject frames whose source clock ran ahead of their arrival by more than this "
               "within source_lead_window_us (faster than real time; 0: off)",
               0, 60000000)
      .integer("input.validation.source_lead_window_us", &v.source_lead_window_us, "us",
               "host-time window of the source-clock lead check", 10000, 600000000);
  comms::LeapClientConfig& lp = c.input.leap;
  s.text("input.leap.url", &lp.url, "Leap service WebSocket URL (leap:URL overrides it)")
      .boolean("input.leap.background", &lp.background, "ask for frames while not focused")
      .boolean("input.leap.focused", &lp.focused, "tell the service this client is focused")
      .integer("input.leap.connect_timeout_ms", &lp.connect_timeout_ms, "ms",
               "TCP connect + WebSocket handshake", 1, 600000)
      .integer("input.leap.stall_timeout_ms", &lp.stall_timeout_ms, "ms",
               "no frame for this long: stalled", 1, 600000)
      .integer("input.leap.stall_reconnect_ms", &lp.stall_reconnect_ms, "ms",
               "stalled this long: reconnect (0: never)", 0, 600000)
      .integer("input.leap.backoff_initial_ms", &lp.backoff_initial_ms, "ms",
               "first reconnect delay", 1, 600000)
      .integer("input.leap.backoff_max_ms", &lp.backoff_max_ms, "ms", "longest reconnect delay", 1,
               600000);
  s.boolean("input.replay.loop", &c.input.replay.loop, "replay: start again at the end")
      .number("input.replay.speed", &c.input.replay.speed, "",
              "replay: recorded timing divided by this", 1.0, 0.01, 100.0)
      .boolean("input.replay.fast", &c.input.replay.fast, "replay: as fast as possible");
  comms::UdpReceiverConfig& up = c.input.udp;
  s.text("input.udp.bind_address", &up.bind_address, "address to bind")
      .text("input.udp.key_file", &up.key_file, "pre-shared key file (mode 0600)")
      .texts("input.udp.allow", &up.allow, "source addresses/prefixes allowed to send")
      .integer("input.udp.sender_id", &up.sender_id, "", "the one sender id accepted", 0,
               0xFFFFFFFFLL)
      .integer("input.udp.max_clock_skew_ms", &up.max_clock_skew_ms, "ms",
               "|sender clock - ours| bound (0: off)", 0, 3600000)
      .integer("input.udp.stall_timeout_ms", &up.stall_timeout_ms, "ms",
               "no accepted datagram for this long: stalled", 1, 600000)
      .integer("input.shm.open_retry_ms", &c.input.shm.open_retry_ms, "ms",
               "wait between attempts to open the region", 1, 600000)
      .integer("input.shm.stall_timeout_ms", &c.input.shm.stall_timeout_ms, "ms",
               "no frame for this long: stalled", 1, 600000);

  // --- teleop (program) / report ------------------------------------------------------
  s.boolean("teleop.servo_on_at_start", &c.servo_on_at_start,
            "live: servo on as soon as the bus is up (else wait for c3-ctl servo-on)")
      .number("teleop.shutdown_timeout_s", &c.shutdown_timeout_s, "s",
              "SIGINT/SIGTERM: controlled stop and servo off must finish within this", 1.0, 0.1,
              60.0);
  ReportConfig& r = c.report;
  s.number("report.start_delay_s", &r.start_delay_s, "s",
           "simulated time from servo on to the first frame", 1.0, 0.1, 10.0)
      .number("report.tail_s", &r.tail_s, "s", "simulated time after the last frame", 1.0, 0.0,
              60.0)
      .number("report.max_simulated_s", &r.max_simulated_s, "s",
              "refuse a recording that needs more simulated time (each RT tick keeps a telemetry "
              "row in memory, about 6.5 MB per simulated second at 100 us)",
              1.0, 1.0, 3600.0)
      .number("report.latency_tolerance_mm", &r.latency_tolerance_mm, "mm",
              "latency: the commanded TCP has reached a frame's pose within this", 1.0, 0.001,
              100.0)
      .number("report.latency_window_s", &r.latency_window_s, "s",
              "latency: search horizon after each frame", 1.0, 0.01, 10.0)
      .integer("report.tick_csv_decimation", &r.tick_csv_decimation, "ticks",
               "ticks_<arm>.csv keeps every N-th tick", 1, 100000)
      .boolean("report.sweep", &r.sweep, "run the x-axis sine sweep (bandwidth)")
      .number("report.sweep_amplitude_mm", &r.sweep_amplitude_mm, "mm",
              "sine sweep: hand amplitude along the tracker's x", 1.0, 0.1, 100.0)
      .number("report.sweep_omega_min_rad_s", &r.sweep_omega_min_rad_s, "rad/s",
              "sine sweep: lowest frequency", 1.0, 0.01, 1e4)
      .number("report.sweep_omega_max_rad_s", &r.sweep_omega_max_rad_s, "rad/s",
              "sine sweep: highest frequency", 1.0, 0.01, 1e4)
      .integer("report.sweep_points", &r.sweep_points, "", "sine sweep: frequencies", 2, 200)
      .number("report.sweep_frame_interval_ms", &r.sweep_frame_interval_s, "ms",
              "sine sweep: synthetic tracker frame interval", kMs, 1.0, 100.0)
      .number("report.sweep_settle_s", &r.sweep_settle_s, "s",
              "sine sweep: settling time per frequency", 1.0, 0.0, 10.0)
      .number("report.sweep_measure_s", &r.sweep_measure_s, "s",
              "sine sweep: measuring time per frequency (at least 3 periods)", 1.0, 0.05, 60.0);

  // --- the struct-level names the modules' checks use, and the keys that set them -----
  for (const auto& [from, to] : std::initializer_list<std::pair<const char*, const char*>>{
           {"rt.stale_min_s", "rt.stale_min_ms"},
           {"rt.stale_max_s", "rt.stale_max_ms"},
           {"rt.slips.max_consecutive", "rt.slip_max_consecutive"},
           {"rt.slips.max_per_second", "rt.slip_max_per_second"},
           {"rt.feedback_timeout_s", "rt.feedback_timeout_ms"},
           {"rt.following_error_max", "rt.following_error_max_deg"},
           {"executive.period", "rt.period_us"},
           {"executive.priority", "rt.priority"},
           {"executive.cpu", "rt.cpu"},
           {"executive.stack_bytes", "rt.stack_bytes"},
           {"live.ik_priority", "rt.ik_priority"},
           {"interpolator.min_segment_s", "interp.min_segment_ms"},
           {"interpolator.max_segment_s", "interp.max_segment_ms"},
           {"interpolator.hold_decel", "interp.hold_decel_rad_s2"},
           {"interpolator.accel_limit_fraction", "interp.accel_limit_fraction"},
           {"interpolator.vel_limit_fraction", "interp.vel_limit_fraction"},
           {"interpolator.max_stretch", "interp.max_stretch"},
           {"safety.tcp_speed_max", "safety.tcp_speed_max_m_s"},
           {"safety.range_margin", "safety.range_margin_deg"},
           {"safety.min_distance", "safety.min_distance_m"},
           {"safety.capsule_radius", "safety.capsule_radius_m"},
           {"safety.box", "safety.box_min_m"},
           {"safety.tool_length", "safety.tool_length_m"},
           {"safety.zones", "safety.zones.left"},
           {"safety.period_s", "rt.period_us"},
           {"sim.period_ns", "rt.period_us"},
           {"sim.transport_delay_s", "sim.transport_delay_ms"},
           {"canopen.timing.rt_period_ns", "rt.period_us"},
           {"canopen.timing.sync_period_ticks", "canopen.sync_period_ticks"},
           {"canopen.timing.tpdo_deadline_fraction", "canopen.tpdo_deadline_fraction"},
           {"canopen.timing.tpdo_miss_limit", "canopen.tpdo_miss_limit"},
           {"canopen.timing.heartbeat_timeout_ms", "canopen.heartbeat_timeout_ms"},
           {"canopen.timing.drive_master_timeout_ms", "canopen.drive_master_timeout_ms"},
       }) {
    s.alias(from, to);
  }

  // --- whole-struct checks, after all keys ------------------------------------------
  s.validator("rt", [&k] { return from_cstr(k.validate()); })
      .validator("rt", [&c] { return from_cstr(c.live.validate()); })
      .validator("sim", [&c] { return from_cstr(c.sim.validate()); })
      .validator("input", [&c] { return from_string(c.input.validate()); })
      .validator("report", [&c] { return from_string(c.report.validate()); })
      .validator(
          "canopen",
          [&c]() -> std::optional<std::string> {
            if (c.canopen_interfaces.empty() || c.canopen_interfaces.size() > cfg::kMaxCanBuses) {
              return "canopen.interfaces: 1 to " + std::to_string(cfg::kMaxCanBuses) +
                     " interfaces";
            }
            if (c.canopen_interfaces.size() != c.canopen.buses.size()) {
              return "canopen.interfaces: the default topology has " +
                     std::to_string(c.canopen.buses.size()) + " buses";
            }
            return std::nullopt;
          })
      // What depends on several sections (finalize() derives it and checks the result), so
      // that its errors too name the key and the line.
      .validator("config", [&c] { return finalize(c); });
  return s;
}

std::optional<app::ConfigError> check_bus_timing(const TeleopConfig& c, std::string_view bus,
                                                 const app::ConfigSchema& schema) {
  const rt::ControllerConfig& k = c.controller;
  const double period_ms = static_cast<double>(k.period_ns) * 1e-6;
  const double timeout_ms = k.feedback_timeout_s * 1e3;
  char b[512];
  if (bus == "canopen") {
    // Feedback arrives once per SYNC, a TPDO up to tpdo_deadline_fraction of a period late:
    // two samples can be SYNC x (1 + fraction) apart.
    const hal::CanOpenTiming& t = c.canopen.timing;
    const double sync_ms = period_ms * t.sync_period_ticks;
    const double gap_ms = sync_ms * (1.0 + t.tpdo_deadline_fraction);
    if (!(gap_ms < timeout_ms)) {
      std::snprintf(b, sizeof(b),
                    "rt.period_us/canopen.sync_period_ticks/rt.feedback_timeout_ms: the SYNC "
                    "period is "
                    "rt.period_us x canopen.sync_period_ticks = %g us x %d = %g ms and a TPDO "
                    "may come canopen.tpdo_deadline_fraction = %g of it late, so feedback "
                    "samples can be %g ms apart, not less than rt.feedback_timeout_ms = %g ms: "
                    "every servo-on would fault (feedback_error). Lower "
                    "canopen.sync_period_ticks or raise rt.feedback_timeout_ms",
                    period_ms * 1e3, t.sync_period_ticks, sync_ms, t.tpdo_deadline_fraction, gap_ms,
                    timeout_ms);
      // rt.period_us, then canopen.sync_period_ticks, then rt.feedback_timeout_ms: the
      // first of them the file set gives the line.
      return schema.error_for(b, "canopen");
    }
  } else if (bus == "sim") {
    const double exchange_ms = period_ms * c.sim.exchange_period_ticks;
    if (!(exchange_ms < timeout_ms)) {
      std::snprintf(b, sizeof(b),
                    "rt.period_us/sim.exchange_period_ticks/rt.feedback_timeout_ms: the SimBus "
                    "exchanges every rt.period_us x sim.exchange_period_ticks = %g ms, not less "
                    "than rt.feedback_timeout_ms = %g ms: every servo-on would fault. Lower "
                    "sim.exchange_period_ticks or raise rt.feedback_timeout_ms",
                    exchange_ms, timeout_ms);
      return schema.error_for(b, "sim");
    }
  }
  return std::nullopt;
}

std::optional<std::string> finalize(TeleopConfig& c) {
  rt::ControllerConfig& k = c.controller;
  // One cell: the supervisor's arm mounts come from kin's cell (cell.* keys).
  if (const kin::ConfigError e = k.ik.cell.validate(); !e.ok()) {
    return std::string(e.key) + ": " + e.reason;
  }
  const kin::CellModel cell = kin::make_cell(k.ik.cell, k.safety.model);
  for (std::size_t a = 0; a < cfg::kArms; ++a) {
    const kin::Pose& p = cell.world_from_base[a];
    rt::Pose3 m;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        m.r[static_cast<std::size_t>(3 * i + j)] = p.R(i, j);
      }
    }
    m.t = rt::Vec3{p.t.x(), p.t.y(), p.t.z()};
    k.safety.mount[a] = m;
  }
  k.safety.period_s = static_cast<double>(k.period_ns) * 1e-9;
  c.live.rt.period_ns = k.period_ns;
  // The SimBus: the controller's tick, one delay for every joint, arms at the home pose.
  c.sim.period_ns = k.period_ns;
  c.sim.transport_delay_s.fill(c.sim_transport_delay_s);
  const rt::JointVec home = rt::default_home_q();
  for (std::size_t a = 0; a < cfg::kArms; ++a) {
    for (std::size_t j = 0; j < cfg::kJointsPerArm; ++j) {
      c.sim.initial_q[cfg::joint_index(static_cast<cfg::Arm>(a), j)] = home[j];
    }
  }
  // CANopen: interfaces, log path and the RT period.
  for (std::size_t b = 0; b < c.canopen.buses.size() && b < c.canopen_interfaces.size(); ++b) {
    c.canopen.buses[b].interface = c.canopen_interfaces[b];
  }
  c.canopen.log.path = c.canopen_log;
  c.canopen.timing.rt_period_ns = k.period_ns;
  if (const char* e = k.validate()) {
    return std::string(e);
  }
  if (const char* e = c.sim.validate()) {
    return std::string(e);
  }
  if (const hal::ConfigError e = c.canopen.validate(); !e.ok()) {
    return "canopen." + e.message();
  }
  return std::nullopt;
}

}  // namespace c3::teleop
