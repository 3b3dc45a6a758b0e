#include "c3/hal/mock_bus.hpp"

#include "c3/kin/robot.hpp"

namespace c3::hal {

MockBus::MockBus() noexcept {
  fb_.power.fill(PowerState::kOff);
}

BusStatus MockBus::open() {
  ++calls_.open;
  return BusStatus::kOk;
}

void MockBus::close() {
  ++calls_.close;
}

BusStatus MockBus::read_feedback(std::int64_t now_ns, Feedback& out) noexcept {
  ++calls_.read_feedback;
  last_ns_ = now_ns;
  if (!frozen_) {
    fb_.timestamp_ns = now_ns;
    ++fb_.sample_seq;
  }
  out = fb_;
  return st_read_;
}

BusStatus MockBus::write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept {
  ++calls_.write_setpoints;
  last_ns_ = now_ns;
  last_sp_ = sp;
  last_write_ns_ = now_ns;
  if (follow_setpoints && !frozen_) {
    for (std::size_t k = 0; k < kin::kJoints; ++k) {
      const std::size_t a = k / kin::kJointsPerArm;
      if (sp.active[a] && fb_.power[a] == PowerState::kOn) {
        fb_.q_rad[k] = sp.q_rad[k];
        fb_.qd_rad_s[k] = sp.qd_rad_s[k];
      }
    }
  }
  return st_write_;
}

BusStatus MockBus::request_power(kin::Arm arm, bool on) noexcept {
  ++calls_.request_power;
  power_hist_[power_hist_n_ % kPowerHistory] = PowerRequest{arm, on, last_ns_};
  ++power_hist_n_;
  if (st_power_ != BusStatus::kOk) {
    return st_power_;
  }
  PowerState& p = fb_.power[kin::index(arm)];
  if (p == PowerState::kFault) {
    return BusStatus::kFault;
  }
  if (quick_stopping_[kin::index(arm)]) {
    return on ? BusStatus::kFault : BusStatus::kOk;  // the quick stop runs to its end
  }
  if (auto_power) {
    p = on ? PowerState::kOn : PowerState::kOff;
  } else {
    p = on ? PowerState::kEnabling : PowerState::kDisabling;
  }
  return BusStatus::kOk;
}

BusStatus MockBus::quick_stop(kin::Arm arm) noexcept {
  ++calls_.quick_stop;
  const std::size_t a = kin::index(arm);
  power_hist_[power_hist_n_ % kPowerHistory] = PowerRequest{arm, false, last_ns_, true};
  ++power_hist_n_;
  ++quick_stops_[a];
  if (st_quick_stop_ != BusStatus::kOk) {
    return st_quick_stop_;
  }
  PowerState& p = fb_.power[a];
  if (p == PowerState::kFault || p == PowerState::kOff) {
    return BusStatus::kOk;
  }
  if (auto_power) {
    p = PowerState::kOff;
  } else {
    p = PowerState::kDisabling;
    quick_stopping_[a] = true;
  }
  return BusStatus::kOk;
}

BusStatus MockBus::disable_now(kin::Arm arm) noexcept {
  ++calls_.disable_now;
  const std::size_t a = kin::index(arm);
  power_hist_[power_hist_n_ % kPowerHistory] = PowerRequest{arm, false, last_ns_, false, true};
  ++power_hist_n_;
  quick_stopping_[a] = false;
  if (fb_.power[a] != PowerState::kFault) {
    fb_.power[a] = PowerState::kOff;
  }
  return BusStatus::kOk;
}

BusStatus MockBus::fault_reset() noexcept {
  ++calls_.fault_reset;
  if (st_fault_reset_ != BusStatus::kOk) {
    return st_fault_reset_;
  }
  fb_.faults = kFaultNone;
  fb_.joint_faults.fill(kFaultNone);
  for (auto& p : fb_.power) {
    if (p == PowerState::kFault) {
      p = PowerState::kOff;
    }
  }
  return BusStatus::kOk;
}

}  // namespace c3::hal
