#include "c3/hal/sim_bus.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "c3/kin/robot.hpp"

namespace c3::hal {
namespace {

constexpr std::array<double, kin::kJointsPerArm> kTable41DegS{450.0, 450.0, 514.0,
                                                              553.0, 553.0, 720.0};

}  // namespace

const char* to_string(DriveInterpolation i) noexcept {
  switch (i) {
    case DriveInterpolation::kLinear: return "linear";
    case DriveInterpolation::kCubic: return "cubic";
  }
  return "linear";
}

bool parse_drive_interpolation(std::string_view s, DriveInterpolation& out) noexcept {
  if (s == "linear") {
    out = DriveInterpolation::kLinear;
    return true;
  }
  if (s == "cubic") {
    out = DriveInterpolation::kCubic;
    return true;
  }
  return false;
}

SimBusConfig::SimBusConfig() noexcept {
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    const double vmax = kTable41DegS[k % kin::kJointsPerArm] * std::numbers::pi / 180.0;
    transport_delay_s[k] = 0.0005;
    max_velocity[k] = vmax;
    max_accel[k] = 4.0 * vmax / 0.1;
    quick_stop_decel[k] = max_accel[k];
  }
}

ConfigError SimBusConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kSimBusParams, *this); !e.ok()) {
    return e;
  }
  if (period_ns < cfg::kMinRtPeriodNs || period_ns > cfg::kMaxRtPeriodNs) {
    return ConfigError::bad("rt.period_ms", "outside the RT period range");
  }
  if (grippers && gripper_electric) {
    if (ConfigError e = electric.validate(); !e.ok()) {
      return e;
    }
  }
  const double max_delay =
      static_cast<double>(kSimDelayTicksMax - 1) * static_cast<double>(period_ns) * 1e-9;
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    if (!(transport_delay_s[k] >= 0.0 && transport_delay_s[k] <= max_delay)) {
      return ConfigError::bad("sim.transport_delay_ms", "must be in [0, 1023 periods]");
    }
    if (!(max_velocity[k] > 0.0) || !(max_accel[k] > 0.0) || !(quick_stop_decel[k] > 0.0) ||
        !std::isfinite(quick_stop_decel[k])) {
      return ConfigError::bad("SimBusConfig::max_velocity/max_accel/quick_stop_decel",
                              "must be finite and > 0");
    }
    if (!std::isfinite(initial_q[k])) {
      return ConfigError::bad("SimBusConfig::initial_q", "must be finite");
    }
  }
  if (!(natural_freq_hz < 0.25e9 / static_cast<double>(period_ns))) {
    return ConfigError::bad(params::key(kSimBusParams, "sim.natural_freq_hz"),
                            "must be well below the tick rate (< 1 / (4 rt.period_ms))");
  }
  if (exchange_period_ticks < 1) {
    return ConfigError::bad("bus.exchange_period_ticks", "must be >= 1");
  }
  return ConfigError::none();
}

SimBus::SimBus(const SimBusConfig& cfg) noexcept
    : cfg_(cfg),
      exchange_ns_(std::max<std::int64_t>(1, cfg.exchange_period_ticks) * cfg.period_ns),
      io_inputs_(cfg.io_initial_inputs) {
  set_state(cfg.initial_q);
}

BusStatus SimBus::open() {
  open_ = true;
  return BusStatus::kOk;
}

void SimBus::close() {
  power_.fill(PowerState::kOff);
  quick_stopping_.fill(false);
  open_ = false;
}

void SimBus::set_state(const std::array<double, kin::kJoints>& q) noexcept {
  q_ = q;
  qd_.fill(0.0);
  for (auto& h : hist_q_) {
    h = q;
  }
  for (auto& h : hist_qd_) {
    h.fill(0.0);
  }
  hist_active_.fill(false);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    hold_actual(a);
  }
}

void SimBus::hold_actual(std::size_t arm) noexcept {
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const std::size_t k = arm * kin::kJointsPerArm + j;
    sent_q_[k] = q_[k];
    seg_q0_[k] = q_[k];
    seg_q1_[k] = q_[k];
    sent_qd_[k] = 0.0;
    seg_qd0_[k] = 0.0;
    seg_qd1_[k] = 0.0;
  }
}

bool SimBus::sync_due(std::int64_t now_ns, std::int64_t& last_index) noexcept {
  if (cfg_.exchange_period_ticks <= 1) {
    return true;
  }
  if (!have_origin_) {
    sync_origin_ns_ = now_ns;
    have_origin_ = true;
  }
  const std::int64_t rel = now_ns - sync_origin_ns_;
  // floor(rel / exchange_ns_), also for a clock that steps back before the origin.
  const std::int64_t index = rel >= 0 ? rel / exchange_ns_ : -1 - (-rel - 1) / exchange_ns_;
  if (index == last_index) {
    return false;
  }
  last_index = index;
  return true;
}

void SimBus::demand(std::size_t k, std::int64_t now_ns, double& q, double& qd) const noexcept {
  const double period = static_cast<double>(exchange_ns_) * 1e-9;
  const double s = std::clamp(
      static_cast<double>(now_ns - seg_t0_ns_) / static_cast<double>(exchange_ns_), 0.0, 1.0);
  const double q0 = seg_q0_[k];
  const double q1 = seg_q1_[k];
  if (cfg_.interpolation == DriveInterpolation::kLinear) {
    q = q0 + (q1 - q0) * s;
    qd = s < 1.0 ? (q1 - q0) / period : 0.0;
    return;
  }
  // Cubic Hermite on s in [0, 1]: positions q0, q1, velocities (per s) v0 T, v1 T.
  const double v0 = seg_qd0_[k] * period;
  const double v1 = seg_qd1_[k] * period;
  const double s2 = s * s;
  const double s3 = s2 * s;
  q = (2.0 * s3 - 3.0 * s2 + 1.0) * q0 + (s3 - 2.0 * s2 + s) * v0 + (-2.0 * s3 + 3.0 * s2) * q1 +
      (s3 - s2) * v1;
  qd = ((6.0 * s2 - 6.0 * s) * q0 + (3.0 * s2 - 4.0 * s + 1.0) * v0 + (-6.0 * s2 + 6.0 * s) * q1 +
        (3.0 * s2 - 2.0 * s) * v1) /
       period;
}

void SimBus::exchange(std::int64_t now_ns, const Setpoints& sp) noexcept {
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    double q = 0.0;
    double qd = 0.0;
    demand(k, now_ns, q, qd);
    seg_q0_[k] = q;
    seg_qd0_[k] = qd;
    seg_q1_[k] = sent_q_[k];
    seg_qd1_[k] = sent_qd_[k];
  }
  seg_t0_ns_ = now_ns;
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    const std::size_t a = k / kin::kJointsPerArm;
    const bool on = sp.active[a] && power_[a] == PowerState::kOn;
    sent_q_[k] = on ? sp.q_rad[k] : q_[k];
    sent_qd_[k] = on ? sp.qd_rad_s[k] : 0.0;
  }
}

std::int32_t SimBus::delay_ticks(std::size_t j, std::int64_t now_ns) const noexcept {
  double d = cfg_.transport_delay_s[j];
  if (now_ns < spike_until_ns_) {
    d += spike_extra_s_;
  }
  const double ticks = d / (static_cast<double>(cfg_.period_ns) * 1e-9);
  return static_cast<std::int32_t>(
      std::clamp(std::lround(ticks), 0L, static_cast<long>(kSimDelayTicksMax - 1)));
}

BusStatus SimBus::read_feedback(std::int64_t now_ns, Feedback& out) noexcept {
  if (!open_) {
    return BusStatus::kNotOpen;
  }
  now_ns_ = now_ns;
  // Power transitions complete after the enable delay.
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const auto delay = static_cast<std::int64_t>(cfg_.enable_delay_s * 1e9);
    if (power_pending_on_[a] && now_ns - power_change_ns_[a] >= delay) {
      power_pending_on_[a] = false;
      power_[a] = PowerState::kOn;
    }
    if (power_pending_off_[a] && now_ns - power_change_ns_[a] >= delay / 2) {
      power_pending_off_[a] = false;
      power_[a] = PowerState::kOff;
    }
  }
  const bool sync = sync_due(now_ns, feedback_sync_);  // the TPDOs of this SYNC
  if (sync && cfg_.io_node) {
    last_.io.present = true;
    last_.io.valid = !io_lost_.load(std::memory_order_relaxed);
    if (last_.io.valid) {
      last_.io.inputs = io_inputs_.load(std::memory_order_relaxed);
    }
  }
  if (sync && cfg_.grippers) {
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      last_.grip[a] = GripperSample{true, jaw_[a]};
    }
  }
  if (sync && !frozen_) {
    const double res = 2.0 * std::numbers::pi / static_cast<double>(cfg_.encoder_counts_per_rev);
    last_.timestamp_ns = now_ns;
    last_.sample_seq = ++seq_;
    for (std::size_t k = 0; k < kin::kJoints; ++k) {
      last_.q_rad[k] = std::round(q_[k] / res) * res;
      last_.qd_rad_s[k] = qd_[k];
    }
  }
  last_.power = power_;
  last_.faults = faults_;
  last_.joint_faults = joint_faults_;
  out = last_;
  return faults_ != kFaultNone ? BusStatus::kFault : BusStatus::kOk;
}

void SimBus::record_demand(std::int64_t now_ns, const Setpoints& sp) noexcept {
  auto& slot_q = hist_q_[hist_head_ % kSimDelayTicksMax];
  auto& slot_qd = hist_qd_[hist_head_ % kSimDelayTicksMax];
  ++hist_head_;
  if (cfg_.exchange_period_ticks <= 1) {  // the ideal bus: this tick's setpoint at once
    for (std::size_t k = 0; k < kin::kJoints; ++k) {
      const std::size_t a = k / kin::kJointsPerArm;
      const bool on = sp.active[a] && power_[a] == PowerState::kOn;
      slot_q[k] = on ? sp.q_rad[k] : q_[k];
      slot_qd[k] = on ? sp.qd_rad_s[k] : 0.0;
    }
    return;
  }
  if (sync_due(now_ns, write_sync_)) {
    exchange(now_ns, sp);
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!(sp.active[a] && power_[a] == PowerState::kOn)) {
      hold_actual(a);
    }
  }
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    demand(k, now_ns, slot_q[k], slot_qd[k]);
  }
}

void SimBus::integrate(std::int64_t now_ns, double dt) noexcept {
  const double w = 2.0 * std::numbers::pi * cfg_.natural_freq_hz;
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    const std::size_t a = k / kin::kJointsPerArm;
    if (quick_stopping_[a]) {
      // The drive's own quick stop ramp, whatever the setpoints say.
      const double dv = cfg_.quick_stop_decel[k] * dt;
      const double v0 = qd_[k];
      qd_[k] = std::abs(v0) <= dv ? 0.0 : v0 - std::copysign(dv, v0);
      q_[k] += 0.5 * (v0 + qd_[k]) * dt;
      continue;
    }
    if (power_[a] != PowerState::kOn) {
      qd_[k] = 0.0;  // brakes hold an unpowered (or faulted) axis
      continue;
    }
    const auto d = static_cast<std::uint64_t>(delay_ticks(k, now_ns));
    const std::uint64_t idx = hist_head_ - 1 - std::min<std::uint64_t>(d, hist_head_ - 1);
    const double target = hist_q_[idx % kSimDelayTicksMax][k];
    const double vff = hist_qd_[idx % kSimDelayTicksMax][k] * cfg_.velocity_feedforward;
    double acc = w * w * (target - q_[k]) + 2.0 * cfg_.damping * w * (vff - qd_[k]);
    acc = std::clamp(acc, -cfg_.max_accel[k], cfg_.max_accel[k]);
    qd_[k] = std::clamp(qd_[k] + acc * dt, -cfg_.max_velocity[k], cfg_.max_velocity[k]);
    q_[k] += qd_[k] * dt;
  }
}

void SimBus::move_jaws(double dt) noexcept {
  if (!cfg_.grippers) {
    return;
  }
  // Pneumatic: the valve's stroke time; electric: the stroke at the profile speed.
  const double stroke_s = cfg_.gripper_electric ? cfg_.electric.stroke_s() : cfg_.gripper_stroke_s;
  const double step = dt / stroke_s;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    jaw_[a] = grip_close_[a] ? std::min(1.0, jaw_[a] + step) : std::max(0.0, jaw_[a] - step);
  }
}

BusStatus SimBus::write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept {
  if (!open_) {
    return BusStatus::kNotOpen;
  }
  for (std::size_t k = 0; k < kin::kJoints; ++k) {
    if (!std::isfinite(sp.q_rad[k]) || !std::isfinite(sp.qd_rad_s[k])) {
      return BusStatus::kInvalidArgument;
    }
  }
  io_outputs_.store(sp.io_outputs, std::memory_order_relaxed);
  double dt = static_cast<double>(cfg_.period_ns) * 1e-9;
  if (have_now_) {
    dt = std::clamp(static_cast<double>(now_ns - last_now_ns_) * 1e-9, 0.0, 0.01);
  }
  last_now_ns_ = now_ns;
  have_now_ = true;

  record_demand(now_ns, sp);
  integrate(now_ns, dt);
  grip_close_ = sp.grip_close;
  move_jaws(dt);
  // A quick stop is complete when every joint of the arm stands: then power off.
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!quick_stopping_[a]) {
      continue;
    }
    bool still = true;
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      still = still && qd_[a * kin::kJointsPerArm + j] == 0.0;
    }
    if (still) {
      quick_stopping_[a] = false;
      power_[a] = PowerState::kOff;
    }
  }
  return BusStatus::kOk;
}

BusStatus SimBus::request_power(kin::Arm arm, bool on) noexcept {
  if (!open_) {
    return BusStatus::kNotOpen;
  }
  const std::size_t a = kin::index(arm);
  if (power_[a] == PowerState::kFault) {
    return BusStatus::kFault;
  }
  if (quick_stopping_[a]) {
    // The quick stop runs to its end (servo_bus.hpp): off is already what it does.
    return on ? BusStatus::kFault : BusStatus::kOk;
  }
  power_change_ns_[a] = now_ns_;
  if (on) {
    if (power_[a] == PowerState::kOn) {
      return BusStatus::kOk;
    }
    // The drive takes its actual position as target (no jump on enable).
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const std::size_t k = kin::joint_index(arm, j);
      for (auto& h : hist_q_) {
        h[k] = q_[k];
      }
      for (auto& h : hist_qd_) {
        h[k] = 0.0;
      }
    }
    hold_actual(a);  // and so does its interpolator (the exchange, N > 1)
    power_[a] = PowerState::kEnabling;
    power_pending_on_[a] = true;
    power_pending_off_[a] = false;
  } else {
    if (power_[a] == PowerState::kOff) {
      return BusStatus::kOk;
    }
    power_[a] = PowerState::kDisabling;
    power_pending_off_[a] = true;
    power_pending_on_[a] = false;
  }
  return BusStatus::kOk;
}

BusStatus SimBus::quick_stop(kin::Arm arm) noexcept {
  if (!open_) {
    return BusStatus::kNotOpen;
  }
  const std::size_t a = kin::index(arm);
  if (power_[a] == PowerState::kFault || power_[a] == PowerState::kOff) {
    return BusStatus::kOk;  // brakes hold a faulted or unpowered axis already
  }
  // Enabling, on or disabling: ramp down from the current velocity, then off.
  quick_stopping_[a] = true;
  power_[a] = PowerState::kDisabling;
  power_pending_on_[a] = false;
  power_pending_off_[a] = false;
  return BusStatus::kOk;
}

BusStatus SimBus::disable_now(kin::Arm arm) noexcept {
  if (!open_) {
    return BusStatus::kNotOpen;
  }
  const std::size_t a = kin::index(arm);
  // Power off at once: integrate() then holds the axes with their brakes (velocity 0).
  quick_stopping_[a] = false;
  power_pending_on_[a] = false;
  power_pending_off_[a] = false;
  if (power_[a] != PowerState::kFault) {
    power_[a] = PowerState::kOff;
  }
  return BusStatus::kOk;
}

BusStatus SimBus::fault_reset() noexcept {
  if (!open_) {
    return BusStatus::kNotOpen;
  }
  faults_ = kFaultNone;
  joint_faults_.fill(kFaultNone);
  for (auto& p : power_) {
    if (p == PowerState::kFault) {
      p = PowerState::kOff;
    }
  }
  return BusStatus::kOk;
}

void SimBus::inject_drive_fault(std::size_t joint) noexcept {
  const std::size_t a = joint / kin::kJointsPerArm;
  power_[a] = PowerState::kFault;
  power_pending_on_[a] = false;
  power_pending_off_[a] = false;
  quick_stopping_[a] = false;  // the faulted drive's brake holds
  faults_ |= kFaultDrive;
  joint_faults_[joint] |= kFaultDrive;
}

void SimBus::inject_delay_spike(std::int64_t now_ns, double extra_s, double duration_s) noexcept {
  spike_extra_s_ = extra_s;
  spike_until_ns_ = now_ns + static_cast<std::int64_t>(duration_s * 1e9);
}

}  // namespace c3::hal
