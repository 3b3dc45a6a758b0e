// MockBus: a ServoBus for unit tests. Records every call (counts, last arguments, a short
// history of power requests), returns injected statuses, serves injected feedback, and by
// default behaves like an ideal drive (feedback = last setpoint, power follows requests at
// once) so a controller can be driven without a plant. Every call can be made to fail
// with an injected status (read, write, power request, quick stop, fault reset); a failed
// call changes nothing but the call records (a failed write still records its setpoints).
// quick_stop() follows the ServoBus contract: it is recorded in the power history (quick_stop =
// true); with auto_power the arm is off at once, else it reads kDisabling until the test sets the
// power, and meanwhile request_power(false) is recorded but changes nothing and request_power(true)
// is refused (kFault).
//
// RT safety: the ServoBus methods are noexcept and allocation-free. Injection methods are
// for the test thread (between steps).
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

struct MockCalls {
  std::uint64_t open = 0;
  std::uint64_t close = 0;
  std::uint64_t read_feedback = 0;
  std::uint64_t write_setpoints = 0;
  std::uint64_t request_power = 0;
  std::uint64_t quick_stop = 0;
  std::uint64_t disable_now = 0;
  std::uint64_t fault_reset = 0;
};

struct PowerRequest {
  kin::Arm arm = kin::Arm::kLeft;
  bool on = false;
  std::int64_t at_ns = 0;    // the last read/write time seen before the call
  bool quick_stop = false;   // a quick_stop() call (on = false)
  bool disable_now = false;  // a disable_now() call (on = false)
};

class MockBus final : public ServoBus {
 public:
  MockBus() noexcept;

  BusStatus open() override;
  void close() override;
  BusStatus read_feedback(std::int64_t now_ns, Feedback& out) noexcept override;
  BusStatus write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept override;
  BusStatus request_power(kin::Arm arm, bool on) noexcept override;
  BusStatus quick_stop(kin::Arm arm) noexcept override;
  // Recorded in the power history (disable_now = true); the arm is off at once.
  BusStatus disable_now(kin::Arm arm) noexcept override;
  BusStatus fault_reset() noexcept override;
  [[nodiscard]] std::int32_t exchange_period_ticks() const noexcept override {
    return exchange_ticks;
  }
  [[nodiscard]] const char* name() const noexcept override { return "mock"; }

  // --- Behaviour -----------------------------------------------------------------------
  bool follow_setpoints = true;     // feedback q := last active setpoint (ideal drive)
  bool auto_power = true;           // request_power completes at once
  std::int32_t exchange_ticks = 1;  // what exchange_period_ticks() reports

  // --- Injection -----------------------------------------------------------------------
  void set_status_read(BusStatus s) noexcept { st_read_ = s; }
  void set_status_write(BusStatus s) noexcept { st_write_ = s; }
  // request_power returns s and changes nothing (the call is still recorded).
  void set_status_power(BusStatus s) noexcept { st_power_ = s; }
  // quick_stop returns s and changes nothing (the call is still recorded and counted).
  void set_status_quick_stop(BusStatus s) noexcept { st_quick_stop_ = s; }
  // fault_reset returns s and clears nothing.
  void set_status_fault_reset(BusStatus s) noexcept { st_fault_reset_ = s; }
  void inject_faults(std::uint32_t bus_faults) noexcept { fb_.faults |= bus_faults; }
  // Also ends a quick stop in progress (the test decides when the ramp is over).
  void set_power(kin::Arm arm, PowerState p) noexcept {
    fb_.power[kin::index(arm)] = p;
    quick_stopping_[kin::index(arm)] = false;
  }
  void set_positions(const std::array<double, kin::kJoints>& q) noexcept { fb_.q_rad = q; }
  void freeze(bool frozen) noexcept { frozen_ = frozen; }  // sample_seq stops advancing
  // The safety I/O node's sample served from now on (present, valid, input byte). The outputs
  // written are in last_setpoints().io_outputs.
  void set_io(bool present, bool valid, std::uint8_t inputs) noexcept {
    fb_.io.present = present;
    fb_.io.valid = valid;
    fb_.io.inputs = inputs;
  }

  // --- Inspection ----------------------------------------------------------------------
  [[nodiscard]] const MockCalls& calls() const noexcept { return calls_; }
  [[nodiscard]] const Setpoints& last_setpoints() const noexcept { return last_sp_; }
  [[nodiscard]] std::int64_t last_write_ns() const noexcept { return last_write_ns_; }
  [[nodiscard]] const Feedback& feedback() const noexcept { return fb_; }
  static constexpr std::size_t kPowerHistory = 16;
  [[nodiscard]] const std::array<PowerRequest, kPowerHistory>& power_history() const noexcept {
    return power_hist_;
  }
  [[nodiscard]] std::size_t power_history_size() const noexcept { return power_hist_n_; }
  [[nodiscard]] std::uint64_t quick_stops(kin::Arm arm) const noexcept {
    return quick_stops_[kin::index(arm)];
  }
  [[nodiscard]] bool quick_stopping(kin::Arm arm) const noexcept {
    return quick_stopping_[kin::index(arm)];
  }

 private:
  MockCalls calls_{};
  Feedback fb_{};
  Setpoints last_sp_{};
  std::int64_t last_write_ns_ = 0;
  std::int64_t last_ns_ = 0;
  BusStatus st_read_ = BusStatus::kOk;
  BusStatus st_write_ = BusStatus::kOk;
  BusStatus st_power_ = BusStatus::kOk;
  BusStatus st_quick_stop_ = BusStatus::kOk;
  BusStatus st_fault_reset_ = BusStatus::kOk;
  bool frozen_ = false;
  std::array<PowerRequest, kPowerHistory> power_hist_{};
  std::size_t power_hist_n_ = 0;
  std::array<std::uint64_t, kin::kArms> quick_stops_{};
  std::array<bool, kin::kArms> quick_stopping_{};
};

}  // namespace c3::hal
