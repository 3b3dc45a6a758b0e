#include "c3/hal/canopen/config.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <utility>

#include "c3/hal/canopen/protocol.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

namespace {

// Fields that are not TOML keys (the topology, set in code) are named by their path in
// CanOpenConfig; TOML keys by the key (kCanOpenParams).
ConfigError err(std::string_view key, const char* reason) {
  return ConfigError::bad(key, reason);
}

ConfigError err_at(const char* key, int index, std::string_view field, std::string reason) {
  return ConfigError::bad(
      std::string(key) + "[" + std::to_string(index) + "]." + std::string(field),
      std::move(reason));
}

}  // namespace

double JointScaling::counts_per_rad() const noexcept {
  return counts_per_rev * gear_ratio / (2.0 * std::numbers::pi);
}

ConfigError JointScaling::validate() const noexcept {
  if (!std::isfinite(counts_per_rev) || counts_per_rev < 1.0 || counts_per_rev > 1e9) {
    return err("scaling.counts_per_rev", "must be finite and 1..1e9");
  }
  if (!std::isfinite(gear_ratio) || gear_ratio <= 0.0 || gear_ratio > 1e5) {
    return err("scaling.gear_ratio", "must be finite and in (0, 1e5]");
  }
  if (direction != 1 && direction != -1) {
    return err("scaling.direction", "must be +1 or -1");
  }
  constexpr auto kMax = static_cast<std::int64_t>(std::numeric_limits<std::int32_t>::max());
  if (zero_offset_counts > kMax || zero_offset_counts < -kMax) {
    return err("scaling.zero_offset_counts", "must fit a 32-bit drive position");
  }
  // One joint revolution each way must be representable in the drive's 32-bit position.
  const double rev = counts_per_rev * gear_ratio;
  if (std::abs(static_cast<double>(zero_offset_counts)) + rev >= static_cast<double>(kMax)) {
    return err("scaling.counts_per_rev", "one joint revolution (x gear_ratio) exceeds int32");
  }
  return {};
}

bool joint_to_counts(const JointScaling& s, double q_rad, std::int32_t& counts) noexcept {
  if (!std::isfinite(q_rad)) {
    return false;
  }
  const double c = static_cast<double>(s.zero_offset_counts) +
                   static_cast<double>(s.direction) * q_rad * s.counts_per_rad();
  const double r = std::nearbyint(c);
  if (!(r >= static_cast<double>(std::numeric_limits<std::int32_t>::min()) &&
        r <= static_cast<double>(std::numeric_limits<std::int32_t>::max()))) {
    return false;
  }
  counts = static_cast<std::int32_t>(r);
  return true;
}

double counts_to_joint(const JointScaling& s, std::int64_t counts) noexcept {
  return static_cast<double>(s.direction) * static_cast<double>(counts - s.zero_offset_counts) /
         s.counts_per_rad();
}

namespace {

// The buses: count, interface names, bit rates.
ConfigError validate_buses(const CanOpenConfig& c) {
  if (c.buses.empty() || c.buses.size() > hal::kMaxCanBuses) {
    return err("buses", "must list 1..4 buses (hal::kMaxCanBuses)");
  }
  for (std::size_t b = 0; b < c.buses.size(); ++b) {
    const CanBusConfig& bc = c.buses[b];
    const int i = static_cast<int>(b);
    if (bc.interface.empty() || bc.interface.size() > 15) {
      return err_at("buses", i, "interface", "must be 1..15 characters (IFNAMSIZ)");
    }
    for (std::size_t o = 0; o < b; ++o) {
      if (c.buses[o].interface == bc.interface) {
        return err_at("buses", i, "interface", "used by two buses");
      }
    }
    if (bc.bitrate < 10'000 || bc.bitrate > 1'000'000) {
      return err_at("buses", i, "bitrate", "must be 10000..1000000 bit/s");
    }
    if (bc.fd && (bc.data_bitrate < bc.bitrate || bc.data_bitrate > 12'000'000)) {
      return err_at("buses", i, "data_bitrate", "must be bitrate..12000000 bit/s");
    }
  }
  return {};
}

// Each joint: its bus, a unique node id, its scaling.
ConfigError validate_joints(const CanOpenConfig& c) {
  for (std::size_t j = 0; j < c.joints.size(); ++j) {
    const JointBinding& jb = c.joints[j];
    const int i = static_cast<int>(j);
    if (jb.bus >= c.buses.size()) {
      return err_at("joints", i, "bus", "names a bus that is not configured");
    }
    if (!co::valid_node_id(jb.node_id)) {
      return err_at("joints", i, "node_id", "must be 1..127");
    }
    if (jb.node_id == c.timing.master_node_id) {
      return err_at("joints", i, "node_id", "equals timing.master_node_id");
    }
    for (std::size_t o = 0; o < j; ++o) {
      if (c.joints[o].bus == jb.bus && c.joints[o].node_id == jb.node_id) {
        return err_at("joints", i, "node_id", "used twice on the same bus");
      }
    }
    ConfigError se = jb.scaling.validate();
    if (!se.ok()) {
      return err_at("joints", i, se.key, std::move(se.reason));
    }
  }
  return {};
}

// The RT period, the declared ranges, the SYNC period and the heartbeats.
ConfigError validate_timing(const CanOpenConfig& c) {
  if (c.timing.rt_period_ns < cfg::kMinRtPeriodNs || c.timing.rt_period_ns > cfg::kMaxRtPeriodNs) {
    return err("rt.period_ms", "must be within cfg::kMinRtPeriodNs..kMaxRtPeriodNs");
  }
  if (ConfigError e = params::check_ranges(kCanOpenParams, c); !e.ok()) {
    return e;
  }
  if (!co::encode_interpolation_period(c.timing.sync_period_ns()).ok()) {
    return err(params::key(kCanOpenParams, "bus.exchange_period_ticks"),
               "the SYNC period cannot be written to 0x60C2 (value <= 255, exponent -6..-1)");
  }
  if (c.timing.sync_period_ns() < 250'000 || c.timing.sync_period_ns() > 100'000'000) {
    return err(params::key(kCanOpenParams, "bus.exchange_period_ticks"),
               "SYNC period must be 0.25..100 ms");
  }
  if (c.timing.drive_heartbeat_ms < 1) {
    return err("timing.drive_heartbeat_ms", "must be >= 1 ms");
  }
  if (c.timing.heartbeat_timeout_ms <= c.timing.drive_heartbeat_ms) {
    return err(params::key(kCanOpenParams, "canopen.heartbeat_timeout_ms"),
               "must exceed timing.drive_heartbeat_ms");
  }
  if (!co::valid_node_id(c.timing.master_node_id)) {
    return err("timing.master_node_id", "must be 1..127");
  }
  if (c.timing.drive_master_timeout_ms != 0 &&
      (c.timing.master_heartbeat_ms == 0 ||
       c.timing.drive_master_timeout_ms <= c.timing.master_heartbeat_ms)) {
    return err(params::key(kCanOpenParams, "canopen.drive_master_timeout_ms"),
               "needs timing.master_heartbeat_ms > 0 and must exceed it (or 0: off)");
  }
  return {};
}

// Boot timeouts, power-state timing, the feedback monitor and the frame log.
ConfigError validate_boot_power(const CanOpenConfig& c) {
  if (c.boot.bootup_timeout_ns <= 0 || c.boot.sdo_timeout_ns <= 0 ||
      c.boot.mode_check_timeout_ns <= 0 || c.boot.start_timeout_ns <= 0) {
    return err("boot", "every timeout must be > 0");
  }
  if (c.boot.sdo_retries < 0 || c.boot.sdo_retries > 10) {
    return err("boot.sdo_retries", "must be 0..10");
  }
  if (c.power.step_timeout_ns < c.timing.sync_period_ns() * 2) {
    return err(params::key(kCanOpenParams, "canopen.power_step_timeout_ms"),
               "must be at least two SYNC periods (bus.exchange_period_ticks x rt.period_ms)");
  }
  if (c.power.quick_stop_timeout_ns < c.timing.sync_period_ns() * 2) {
    return err("power.quick_stop_timeout_ns", "must be at least two SYNC periods");
  }
  if (!(c.power.standstill_velocity_rad_s > 0.0 && c.power.standstill_velocity_rad_s <= 1.0)) {
    return err("power.standstill_velocity_rad_s", "must be in (0, 1] rad/s");
  }
  if (c.power.standstill_samples < 1 || c.power.standstill_samples > 100) {
    return err("power.standstill_samples", "must be 1..100");
  }
  if (!std::isfinite(c.monitor.frozen_min_motion_rad) || c.monitor.frozen_min_motion_rad <= 0.0) {
    return err("monitor.frozen_min_motion_rad", "must be finite and > 0");
  }
  if (!c.log.path.empty() && (c.log.ring_capacity < 64 || c.log.ring_capacity > (1U << 22))) {
    return err("log.ring_capacity", "must be 64..4194304 frames");
  }
  return {};
}

// The safety I/O node: on an existing bus, with a node id no drive and not the master uses.
ConfigError validate_io_node(const CanOpenConfig& c) {
  if (!c.io.enabled) {
    return {};
  }
  if (c.io.bus >= c.buses.size()) {
    return ConfigError::bad(params::key(kCanOpenParams, "canopen.io_bus"),
                            "no such bus (" + std::to_string(c.buses.size()) + " configured)");
  }
  if (!co::valid_node_id(c.io.node_id) || c.io.node_id == c.timing.master_node_id) {
    return err(params::key(kCanOpenParams, "canopen.io_node_id"),
               "must be 1..127 and not the master's node id");
  }
  for (const JointBinding& jb : c.joints) {
    if (jb.bus == c.io.bus && jb.node_id == c.io.node_id) {
      return ConfigError::bad(
          params::key(kCanOpenParams, "canopen.io_node_id"),
          "node " + std::to_string(c.io.node_id) + " is a drive on the same bus");
    }
  }
  return {};
}

// Why arm a's gripper may not have node id `id` on bus `bus`, or nullptr.
const char* gripper_id_clash(const CanOpenConfig& c, std::size_t a) {
  const std::uint8_t id = c.grippers.node_id(a);
  const std::uint8_t bus = c.gripper_bus(a);
  if (id == c.timing.master_node_id) {
    return "is the master's node id";
  }
  for (const JointBinding& jb : c.joints) {
    if (jb.bus == bus && jb.node_id == id) {
      return "is a drive's node id on the same bus";
    }
  }
  if (c.io.enabled && c.io.bus == bus && c.io.node_id == id) {
    return "is the safety I/O node's (canopen.io_node_id) on the same bus";
  }
  if (a == 1 && c.gripper_bus(0) == bus && c.grippers.node_id(0) == id) {
    return "is the left gripper's on the same bus";
  }
  return nullptr;
}

// The electric grippers: their drive parameters, and node ids nobody else on the bus has.
ConfigError validate_grippers(const CanOpenConfig& c) {
  if (!c.grippers.enabled) {
    return {};
  }
  if (ConfigError e = c.grippers.drive.validate(); !e.ok()) {
    return e;
  }
  constexpr std::array<std::string_view, kin::kArms> kKeys{
      params::key(kCanOpenParams, "canopen.gripper_left_node_id"),
      params::key(kCanOpenParams, "canopen.gripper_right_node_id")};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!co::valid_node_id(c.grippers.node_id(a))) {
      return err(kKeys[a], "must be 1..127");
    }
    if (const char* why = gripper_id_clash(c, a)) {
      return ConfigError::bad(kKeys[a], "node " + std::to_string(c.grippers.node_id(a)) + " " +
                                            why + " (" + c.buses[c.gripper_bus(a)].interface + ")");
    }
  }
  return {};
}

}  // namespace

ConfigError CanOpenConfig::validate() const {
  for (auto* stage : {&validate_buses, &validate_joints, &validate_timing, &validate_boot_power,
                      &validate_io_node, &validate_grippers}) {
    if (ConfigError e = stage(*this); !e.ok()) {
      return e;
    }
  }
  return {};
}

CanOpenConfig make_default_canopen_config() {
  CanOpenConfig c;
  c.buses.resize(kin::kArms);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    c.buses[a].interface = "can" + std::to_string(a);
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      JointBinding& b = c.joints[kin::joint_index(static_cast<kin::Arm>(a), j)];
      b.bus = static_cast<std::uint8_t>(a);
      b.node_id = static_cast<std::uint8_t>(j + 1);
    }
  }
  return c;
}

}  // namespace c3::hal
