#include "teleop_config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <utility>

#include "c3/hal/sizes.hpp"
#include "c3/kin/cell.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/sizes.hpp"

namespace c3::teleop {
namespace {

constexpr double kDeg = params::kDeg;

const char* plane_name(rt::ZonePlane p) {
  return p == rt::ZonePlane::kQ1Q2 ? "q1q2" : "q2q3";
}

// safety.zones.<arm>: an array of tables { plane = "q1q2"|"q2q3", vertices_deg = [[u, v], ...] }.
void bind_zones(app::ConfigSchema& s, const std::string& key,
                FixedVector<rt::Zone, rt::kMaxZonesPerArm>* zones) {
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
    FixedVector<rt::Zone, rt::kMaxZonesPerArm> out;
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
          return where + "more than " + std::to_string(rt::kMaxZoneVertices) + " vertices";
        }
      }
      for (const auto& [name, unused] : *t) {
        if (name.str() != "plane" && name.str() != "vertices_deg") {
          return where + "unknown key '" + std::string(name.str()) + "'";
        }
      }
      if (!out.push_back(z)) {
        return "more than " + std::to_string(rt::kMaxZonesPerArm) + " zones";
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

// rt.arms: a list of "left" / "right", each at most once.
void bind_arms(app::ConfigSchema& s, rt::ControllerConfig& k) {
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
        std::array<bool, kin::kArms> on{false, false};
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
        if (k.arm_enabled[0]) {
          r += "\"left\"";
        }
        if (k.arm_enabled[1]) {
          r += std::string(k.arm_enabled[0] ? ", " : "") + "\"right\"";
        }
        return r + "]";
      });
}

// --- the schema, one section at a time ------------------------------------------------

void bind_rt(app::ConfigSchema& s, TeleopConfig& c) {
  s.bind(rt::kControllerParams, c.controller);
  bind_arms(s, c.controller);
  s.bind(rt::kExecutiveParams, c.live.rt).bind(rt::kLiveParams, c.live);
  s.bind(rt::kInterpolatorParams, c.controller.interp);
  s.bind(rt::kSafetyIoParams, c.controller.io);
  s.bind(rt::kGripperParams, c.controller.gripper);
  s.bind(kUiParams, c.ui);
  s.choice("gripper.input", &c.controller.gripper.input,
           {{"grab", rt::GripInput::kGrab}, {"pinch", rt::GripInput::kPinch}},
           "the hand's strength that closes the gripper: grab (a fist) or pinch (thumb and "
           "index finger)");
  s.choice("gripper.kind", &c.controller.gripper.kind,
           {{"pneumatic", rt::GripKind::kPneumatic}, {"electric", rt::GripKind::kElectric}},
           "pneumatic: a valve bit of the safety I/O node (gripper.*_valve_bit); electric: a "
           "CiA 402 drive per arm in profile position mode (canopen.gripper_*_node_id, "
           "gripper.*_width_mm; --bus canopen or sim)");
  s.bind(hal::kElectricGripperParams, c.controller.gripper.electric);
}

void bind_safety(app::ConfigSchema& s, rt::SafetyConfig& sf) {
  s.bind(rt::kSafetyParams, sf);
  bind_zones(s, "safety.zones.left", &sf.zones[0]);
  bind_zones(s, "safety.zones.right", &sf.zones[1]);
}

void bind_ik(app::ConfigSchema& s, rt::IkStepConfig& ik) {
  s.bind(rt::kIkStepParams, ik);
  s.choice("mapping.mode", &ik.mapping.mode,
           {{"mirror", kin::MapMode::kMirror}, {"direct", kin::MapMode::kDirect}},
           "mirror: operator faces the robot, right hand drives the left arm; direct: right "
           "drives right");
  s.bind(kin::kMapperParams, ik.mapping)
      .bind(kin::kSelectorParams, ik.selector)
      .bind(kin::kDlsParams, ik.dls)
      .bind(kin::kCellParams, ik.cell);
}

void bind_buses(app::ConfigSchema& s, TeleopConfig& c) {
  s.bind(hal::kSimBusParams, c.sim);
  s.bind(hal::kCanOpenParams, c.canopen);
}

void bind_input(app::ConfigSchema& s, comms::InputConfig& in) {
  s.bind(comms::kValidatorParams, in.validation)
      .bind(comms::kLeapParams, in.leap)
      .bind(comms::kReplayParams, in.replay)
      .bind(comms::kUdpParams, in.udp)
      .bind(comms::kShmParams, in.shm);
}

// Whole-struct checks, after all keys. finalize() derives what depends on several sections
// and validates the result, so that its errors too name the key and the line; the offline
// parts (SimBus, report) come after it, on the derived values.
void add_validators(app::ConfigSchema& s, TeleopConfig& c) {
  using Scope = params::Scope;
  s.validator([&c] { return c.controller.validate(); })
      .validator([&c] { return c.live.validate(); })
      .validator([&c] { return c.input.validate(); })
      .validator([&c] { return c.dds.validate(); })
      .validator([&c] { return c.ui.validate(); })
      .validator([&c] {
        // A build without DDS (C3_WITH_DDS=OFF, the static VM guest) knows the keys and
        // refuses to be asked for DDS, before anything opens.
        if (!C3_HAVE_DDS && c.dds.enabled) {
          return ConfigError::bad(params::key(comms::kDdsParams, "dds.enabled"),
                                  "this c3-teleop was built without DDS (C3_WITH_DDS=OFF)");
        }
        return ConfigError::none();
      })
      .validator([&c] { return params::check_ranges(kTeleopParams, c); })
      .validator([&c]() -> ConfigError {
        constexpr std::string_view kKey = params::key(kTeleopParams, "canopen.interfaces");
        if (c.canopen_interfaces.empty() || c.canopen_interfaces.size() > hal::kMaxCanBuses) {
          return ConfigError::bad(kKey,
                                  "1 to " + std::to_string(hal::kMaxCanBuses) + " interfaces");
        }
        if (c.canopen_interfaces.size() != c.canopen.buses.size()) {
          return ConfigError::bad(kKey, "the default topology has " +
                                            std::to_string(c.canopen.buses.size()) + " buses");
        }
        return ConfigError::none();
      })
      .validator([&c] { return finalize(c); })
      .validator([&c] { return c.sim.validate(); }, Scope::kOffline)
      .validator([&c] { return c.report.validate(); }, Scope::kOffline);
}

}  // namespace

ConfigError ReportConfig::validate() const {
  if (ConfigError e = params::check_ranges(kReportParams, *this); !e.ok()) {
    return e;
  }
  constexpr std::string_view kMax = params::key(kReportParams, "report.sweep_omega_max_rad_s");
  if (!(sweep_omega_max_rad_s > sweep_omega_min_rad_s)) {
    return ConfigError::bad(kMax, "must exceed report.sweep_omega_min_rad_s");
  }
  const double nyquist = std::numbers::pi / sweep_frame_interval_s;
  if (sweep_omega_max_rad_s >= nyquist) {
    return ConfigError::bad(kMax,
                            "must stay below the frame rate's Nyquist frequency pi / "
                            "report.sweep_frame_interval_ms");
  }
  return ConfigError::none();
}

app::ConfigSchema build_schema(TeleopConfig& c, bool offline) {
  app::ConfigSchema s;
  s.offline(offline);
  bind_rt(s, c);
  bind_safety(s, c.controller.safety);
  bind_ik(s, c.controller.ik);
  bind_buses(s, c);
  bind_input(s, c.input);
  s.bind(comms::kDdsParams, c.dds);
  s.bind(kTeleopParams, c);
  s.bind(kReportParams, c.report);
  add_validators(s, c);
  return s;
}

std::optional<ConfigError> check_bus_grippers(const TeleopConfig& c, std::string_view bus,
                                              const app::ConfigSchema& schema) {
  const rt::GripperConfig& g = c.controller.gripper;
  if (g.enabled && g.kind == rt::GripKind::kElectric && bus != "canopen" && bus != "sim") {
    return schema.resolve(
        ConfigError::bad("gripper.kind",
                         "\"electric\" grippers are CiA 402 drives on the CANopen bus: --bus "
                         "canopen (or sim, which simulates them), not --bus " +
                             std::string(bus)));
  }
  return std::nullopt;
}

std::optional<ConfigError> check_bus_timing(const TeleopConfig& c, std::string_view bus,
                                            const app::ConfigSchema& schema) {
  const rt::ControllerConfig& k = c.controller;
  const double period_ms = static_cast<double>(k.period_ns) * 1e-6;
  const double timeout_ms = k.feedback_timeout_s * 1e3;
  // The error is about three keys: it names the first of them the file set (else the
  // period), so that its line points at the file.
  constexpr std::array<std::string_view, 3> kKeys{
      params::key(rt::kControllerParams, "rt.period_ms"),
      params::key(hal::kCanOpenParams, "bus.exchange_period_ticks"),
      params::key(rt::kControllerParams, "rt.feedback_timeout_ms")};
  std::string_view key = kKeys[0];
  for (std::string_view kk : kKeys) {
    if (schema.line_of(kk) > 0) {
      key = kk;
      break;
    }
  }
  char b[512];
  // Feedback arrives once per exchange; on CANopen a TPDO up to tpdo_deadline_fraction of
  // a SYNC period late, so two samples can be SYNC x (1 + fraction) apart. The SimBus
  // samples feedback at each SYNC of the same exchange period (ADR 0086).
  const hal::CanOpenTiming& t = c.canopen.timing;
  const double exchange_ms = period_ms * t.sync_period_ticks;
  if (bus == "canopen") {
    const double gap_ms = exchange_ms * (1.0 + t.tpdo_deadline_fraction);
    if (!(gap_ms < timeout_ms)) {
      std::snprintf(b, sizeof(b),
                    "the SYNC period is rt.period_ms x bus.exchange_period_ticks = %g ms x %d = "
                    "%g ms and a TPDO may come canopen.tpdo_deadline_fraction = %g of it late, "
                    "so feedback samples can be %g ms apart, not less than "
                    "rt.feedback_timeout_ms = %g ms: every servo-on would fault "
                    "(feedback_error). Lower bus.exchange_period_ticks or raise "
                    "rt.feedback_timeout_ms",
                    period_ms, t.sync_period_ticks, exchange_ms, t.tpdo_deadline_fraction, gap_ms,
                    timeout_ms);
      return schema.resolve(ConfigError::bad(key, b));
    }
  } else if (bus == "sim") {
    if (!(exchange_ms < timeout_ms)) {
      std::snprintf(b, sizeof(b),
                    "the bus exchanges every rt.period_ms x bus.exchange_period_ticks = %g ms, "
                    "not less than rt.feedback_timeout_ms = %g ms: every servo-on would fault. "
                    "Lower bus.exchange_period_ticks or raise rt.feedback_timeout_ms",
                    exchange_ms, timeout_ms);
      return schema.resolve(ConfigError::bad(key, b));
    }
  }
  return std::nullopt;
}

ConfigError finalize(TeleopConfig& c) {
  rt::ControllerConfig& k = c.controller;
  // One cell: the supervisor's arm mounts come from kin's cell (cell.* keys).
  if (ConfigError e = k.ik.cell.validate(); !e.ok()) {
    return e;
  }
  const kin::CellModel cell = kin::make_cell(k.ik.cell, k.safety.model);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const kin::Pose& p = cell.world_from_base[a];
    rt::Pose3 m;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        m.r[3 * static_cast<std::size_t>(i) + static_cast<std::size_t>(j)] = p.R(i, j);
      }
    }
    m.t = c3::Vec3{p.t.x(), p.t.y(), p.t.z()};
    k.safety.mount[a] = m;
  }
  k.safety.period_s = static_cast<double>(k.period_ns) * 1e-9;
  c.live.rt.period_ns = k.period_ns;
  // One confidence threshold: the validator drops the hands below it, and the IK step
  // counts them as absent (input.validation.min_confidence).
  k.ik.min_confidence = static_cast<float>(c.input.validation.min_confidence);
  // The SimBus: the controller's tick, one delay for every joint, arms at sim.start_*_deg,
  // and the one exchange period, so that the simulated plant is the deployed topology
  // (ADR 0086).
  c.sim.period_ns = k.period_ns;
  c.sim.transport_delay_s.fill(c.sim_transport_delay_s);
  c.sim.exchange_period_ticks = c.canopen.timing.sync_period_ticks;
  // A simulated safety I/O node when the controller acts on one, at rest and healthy.
  c.sim.io_node = k.io.enabled;
  c.sim.io_initial_inputs = rt::healthy_inputs(k.io);
  c.sim.grippers = k.gripper.enabled;
  c.canopen.io.enabled = k.io.enabled;  // the CiA 401 node on the CANopen bus
  // Electric grippers: one drive per arm on the CANopen bus, simulated alike by the SimBus.
  const bool electric = k.gripper.enabled && k.gripper.kind == rt::GripKind::kElectric;
  c.canopen.grippers.enabled = electric;
  c.canopen.grippers.drive = k.gripper.electric;
  c.sim.gripper_electric = electric;
  c.sim.electric = k.gripper.electric;
  if (!hal::parse_drive_interpolation(c.sim_drive_interpolation, c.sim.interpolation)) {
    return ConfigError::bad(params::key(kTeleopParams, "sim.drive_interpolation"),
                            "'" + c.sim_drive_interpolation + "' is not linear or cubic");
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      c.sim.initial_q[kin::joint_index(static_cast<kin::Arm>(a), j)] = c.sim_start_q[a][j];
    }
  }
  // CANopen: interfaces, log path and the RT period.
  for (std::size_t b = 0; b < c.canopen.buses.size() && b < c.canopen_interfaces.size(); ++b) {
    c.canopen.buses[b].interface = c.canopen_interfaces[b];
  }
  c.canopen.log.path = c.canopen_log;
  c.canopen.timing.rt_period_ns = k.period_ns;
  if (ConfigError e = k.validate(); !e.ok()) {
    return e;
  }
  return c.canopen.validate();
}

}  // namespace c3::teleop
