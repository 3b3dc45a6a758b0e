// SimBus: a plant model behind the ServoBus interface, for host simulation and tests.
//
// The bus (issue 11, ADR 0086): with exchange_period_ticks = N > 1 the plant is the deployed
// topology. The bus samples the caller's setpoint at each SYNC (every N ticks of the
// caller's clock, on a grid fixed by the first write); the drive takes it at the next SYNC
// as the end of its next interpolation segment, one exchange period long (0x60C2), from
// where its demand stands, linear (CiA 402 CSP) or cubic (Hermite, with the setpoint
// velocities); feedback is sampled at each SYNC too (the TPDOs). N = 1 is the ideal bus:
// every tick's setpoint is the demand at once and feedback is fresh every tick.
//
// Per joint: the demand reaches the servo after a transport delay (ticks of the caller's
// clock), then a second-order position loop
//     qdd = w^2 (q_sp - q) - 2 zeta w qd   (+ velocity feed-forward term kv * w * qd_sp)
// with velocity and acceleration saturation, integrated semi-implicitly on every
// write_setpoints(); feedback is quantised to the encoder resolution. Injectable: a drive
// fault on one joint, frozen feedback (no new samples), and delay spikes (extra transport
// delay for a while). Power on takes enable_delay_s; the drive holds its actual position
// as target when it is enabled (no jump). quick_stop() follows the ServoBus contract: the
// arm's joints decelerate at quick_stop_decel (ignoring the setpoints), then the arm goes
// off; power reads kDisabling meanwhile, request_power(false) changes nothing and
// request_power(true) is refused (kFault) until the ramp has ended.
//
// With io_node, a simulated safety I/O node: its input byte (set_io_inputs, any thread) is
// sampled at each SYNC into Feedback::io; set_io_lost makes it a silent node; the outputs
// written in Setpoints::io_outputs are readable (io_outputs).
//
// With grippers, a simulated pneumatic gripper per arm: its jaws travel between open (0)
// and closed (1) in gripper_stroke_s toward Setpoints::grip_close, whatever the arm's power
// (the valve, not the drives, moves them), sampled at each SYNC into Feedback::grip. With
// gripper_electric, an electric one instead (ADR 0103): the jaws travel between the open
// and the closed width of `electric` at its profile speed (the ramps neglected).
//
// Units: rad, rad/s, s, ns. RT safety: read_feedback/write_setpoints/request_power/
// quick_stop/fault_reset are noexcept and allocation-free (storage is inline). The
// injection calls are for tests and the simulation driver; call them from the thread that
// steps the bus (or between steps).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <string_view>

#include "c3/core/config.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/hal/electric_gripper.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

inline constexpr std::size_t kSimDelayTicksMax = 1024;  // 102 ms at 10 kHz

// How the simulated drive interpolates between the CSP targets it receives at each SYNC.
enum class DriveInterpolation : std::uint8_t {
  kLinear = 0,  // CiA 402 linear interpolation (0x60C0 = 0): constant velocity per segment
  kCubic,       // cubic Hermite through the targets and their setpoint velocities
};
const char* to_string(DriveInterpolation i) noexcept;
// "linear" / "cubic"; false when unknown.
bool parse_drive_interpolation(std::string_view s, DriveInterpolation& out) noexcept;

struct SimBusConfig {
  std::int64_t period_ns = cfg::kRtPeriodNs;             // the caller's tick (sizes the delay line)
  std::array<double, kin::kJoints> transport_delay_s{};  // per joint, default 0.0005 s
  double natural_freq_hz = 40.0;                         // position loop bandwidth
  double damping = 1.0;                                  // critically damped by default
  double velocity_feedforward = 1.0;                     // 0..1: use of the setpoint velocity
  std::array<double, kin::kJoints> max_velocity{};       // rad/s, default Table 4.1 speeds
  std::array<double, kin::kJoints> max_accel{};          // rad/s^2, default 4x qd_max / 0.1 s
  std::array<double, kin::kJoints> quick_stop_decel{};   // rad/s^2, default max_accel
  std::uint32_t encoder_counts_per_rev = 1U << 17;       // quantisation of the feedback
  double enable_delay_s = 0.05;
  std::array<double, kin::kJoints> initial_q{};  // rad, where the arms are at start
  // Ticks of period_ns per setpoint exchange (SYNC); 1: the ideal bus. The app sets it from
  // bus.exchange_period_ticks, so the simulated plant runs the deployed topology.
  std::int32_t exchange_period_ticks = 1;
  DriveInterpolation interpolation = DriveInterpolation::kLinear;
  // A simulated safety I/O node (the app sets it from safety_io.enabled): its inputs are
  // sampled at each SYNC, like the drives' feedback, starting from io_initial_inputs.
  bool io_node = false;
  std::uint8_t io_initial_inputs = 0;
  // Simulated grippers (the app sets it from gripper.enabled) and their stroke time.
  bool grippers = false;
  double gripper_stroke_s = 0.15;
  // Electric grippers (the app sets them from gripper.kind and the gripper.* widths).
  bool gripper_electric = false;
  ElectricGripperConfig electric;
  SimBusConfig() noexcept;
  // The ranges of kSimBusParams, then the derived fields (period, per-joint delays and
  // limits, start pose) and the loop bandwidth against the tick rate.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// The SimBus plant's parameters: offline (the simulation report only, ADR 0072).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kSimBusParams{
    params::number<&SimBusConfig::natural_freq_hz>("sim.natural_freq_hz", "Hz", params::closed(0.1, 1000.0), "servo position loop bandwidth (second-order model)").offline(),
    params::number<&SimBusConfig::damping>("sim.damping", "", params::closed(0.05, 5.0), "servo damping ratio").offline(),
    params::number<&SimBusConfig::velocity_feedforward>("sim.velocity_feedforward", "", params::closed(0.0, 1.0), "use of the setpoint velocity as feed-forward").offline(),
    params::integer<&SimBusConfig::encoder_counts_per_rev>("sim.encoder_counts_per_rev", "counts", params::closed(16, 1 << 30), "feedback quantisation").offline(),
    params::number<&SimBusConfig::enable_delay_s>("sim.enable_delay_ms", "ms", params::closed(0.0, 10000.0), "servo-on takes this long").scaled(params::kMs).offline(),
    params::number<&SimBusConfig::gripper_stroke_s>("sim.gripper_stroke_ms", "ms", params::above(0.0, 10000.0), "a simulated gripper's jaws travel from open to closed (or back) in this time").scaled(params::kMs).offline(),
};
// clang-format on

class SimBus final : public ServoBus {
 public:
  explicit SimBus(const SimBusConfig& cfg) noexcept;

  BusStatus open() override;
  void close() override;
  BusStatus read_feedback(std::int64_t now_ns, Feedback& out) noexcept override;
  BusStatus write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept override;
  BusStatus request_power(kin::Arm arm, bool on) noexcept override;
  BusStatus quick_stop(kin::Arm arm) noexcept override;
  BusStatus disable_now(kin::Arm arm) noexcept override;
  BusStatus fault_reset() noexcept override;
  [[nodiscard]] std::int32_t exchange_period_ticks() const noexcept override {
    return cfg_.exchange_period_ticks;
  }
  [[nodiscard]] const char* name() const noexcept override { return "sim"; }

  // --- Injection -----------------------------------------------------------------------
  void inject_drive_fault(std::size_t joint) noexcept;  // that joint's arm goes to kFault
  void set_feedback_frozen(bool frozen) noexcept { frozen_ = frozen; }
  // Extra transport delay for every joint from now_ns for duration_s.
  void inject_delay_spike(std::int64_t now_ns, double extra_s, double duration_s) noexcept;
  // Teleports the plant (test set-up): position and velocity of every joint.
  void set_state(const std::array<double, kin::kJoints>& q) noexcept;
  // The simulated I/O node (io_node): its input byte, and whether it went silent (its
  // samples then read invalid). Any thread: seen at the next SYNC.
  void set_io_inputs(std::uint8_t bits) noexcept {
    io_inputs_.store(bits, std::memory_order_relaxed);
  }
  void set_io_lost(bool lost) noexcept { io_lost_.store(lost, std::memory_order_relaxed); }
  [[nodiscard]] std::uint8_t io_inputs() const noexcept {
    return io_inputs_.load(std::memory_order_relaxed);
  }
  // The output byte last written (lamps, valves). Any thread.
  [[nodiscard]] std::uint8_t io_outputs() const noexcept {
    return io_outputs_.load(std::memory_order_relaxed);
  }

  // --- Inspection (the plant's true, unquantised state) -------------------------------
  [[nodiscard]] const std::array<double, kin::kJoints>& true_q() const noexcept { return q_; }
  [[nodiscard]] const std::array<double, kin::kJoints>& true_qd() const noexcept { return qd_; }

 private:
  std::int32_t delay_ticks(std::size_t j, std::int64_t now_ns) const noexcept;
  // The exchange: whether now_ns starts a new SYNC period (fixes the grid on first use).
  [[nodiscard]] bool sync_due(std::int64_t now_ns, std::int64_t& last_index) noexcept;
  // At a SYNC: the target received one SYNC ago starts the next segment; this tick's
  // setpoint (or the actual position of an arm that is not on) travels to the drive.
  void exchange(std::int64_t now_ns, const Setpoints& sp) noexcept;
  // The drive's interpolated demand (position, velocity) of joint k at now_ns.
  void demand(std::size_t k, std::int64_t now_ns, double& q, double& qd) const noexcept;
  // An arm that is not driven holds its actual position: segment and target included.
  void hold_actual(std::size_t arm) noexcept;
  // This tick's demand into the transport delay line.
  void record_demand(std::int64_t now_ns, const Setpoints& sp) noexcept;
  // One step of the servo loops (and of quick stop ramps) over dt.
  void integrate(std::int64_t now_ns, double dt) noexcept;
  // The grippers' jaws over dt toward the command.
  void move_jaws(double dt) noexcept;

  SimBusConfig cfg_;
  bool open_ = false;
  std::array<double, kin::kJoints> q_{};
  std::array<double, kin::kJoints> qd_{};
  std::array<std::array<double, kin::kJoints>, kSimDelayTicksMax> hist_q_{};
  std::array<std::array<double, kin::kJoints>, kSimDelayTicksMax> hist_qd_{};
  std::array<bool, kSimDelayTicksMax> hist_active_{};
  std::uint64_t hist_head_ = 0;  // number of setpoints written
  std::array<PowerState, kin::kArms> power_{};
  std::array<std::int64_t, kin::kArms> power_change_ns_{};
  std::array<bool, kin::kArms> power_pending_on_{};
  std::array<bool, kin::kArms> power_pending_off_{};
  std::array<bool, kin::kArms> quick_stopping_{};  // on the quick stop ramp
  std::uint32_t faults_ = kFaultNone;
  std::array<std::uint32_t, kin::kJoints> joint_faults_{};
  bool frozen_ = false;
  Feedback last_{};
  std::uint64_t seq_ = 0;
  std::int64_t last_now_ns_ = 0;
  bool have_now_ = false;
  std::int64_t spike_until_ns_ = 0;
  double spike_extra_s_ = 0.0;
  std::int64_t now_ns_ = 0;
  // The exchange (N > 1): the SYNC grid, the target in flight, the drive's segment.
  std::int64_t exchange_ns_ = 0;  // N x period_ns
  std::int64_t sync_origin_ns_ = 0;
  bool have_origin_ = false;
  std::int64_t write_sync_ = -1;               // SYNC index of the last exchange (write side)
  std::int64_t feedback_sync_ = -1;            // SYNC index of the last feedback sample
  std::array<double, kin::kJoints> sent_q_{};  // sampled at the last SYNC, in flight
  std::array<double, kin::kJoints> sent_qd_{};
  std::array<double, kin::kJoints> seg_q0_{};  // the segment: from (q0, qd0) ...
  std::array<double, kin::kJoints> seg_qd0_{};
  std::array<double, kin::kJoints> seg_q1_{};  // ... to (q1, qd1) over exchange_ns_
  std::array<double, kin::kJoints> seg_qd1_{};
  std::int64_t seg_t0_ns_ = 0;
  std::atomic<std::uint8_t> io_inputs_{0};
  std::atomic<bool> io_lost_{false};
  std::atomic<std::uint8_t> io_outputs_{0};
  std::array<bool, kin::kArms> grip_close_{};
  std::array<double, kin::kArms> jaw_{};  // 0 open .. 1 closed
};

}  // namespace c3::hal
