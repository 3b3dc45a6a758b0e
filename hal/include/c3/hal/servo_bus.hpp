// ServoBus: the controller's only way to the joints' servo drives.
//
// Implementations: CanOpenBus (CiA 402 over SocketCAN), SimBus (plant model for host
// simulation), MockBus (records calls, injects faults; unit tests).
//
// Life cycle (ros2_control style): open()/close() are non-RT and may block (boot, SDO
// configuration). Everything else is RT-safe: it never allocates, throws, locks or
// blocks, and is called only from the RT task.
//
// Per RT tick the RT task calls, in this order:
//   read_feedback(now)        newest joint positions, power states and faults
//   write_setpoints(now, sp)  the supervised setpoints of this tick
// The bus decides what reaches the wire and when: CanOpenBus exchanges PDOs every
// exchange_period_ticks() ticks (CAN cannot carry 12 axes at 10 kHz), SimBus integrates
// its plant every tick.
//
// Units: rad, rad/s, ns (CLOCK_MONOTONIC or simulated time, as the caller's clock).
// Errors: BusStatus values; persistent conditions are reported as BusFault bits in
// Feedback::faults, which the state machine reacts to (docs/safety.md).
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

enum class [[nodiscard]] BusStatus : std::uint8_t{
    kOk = 0,
    kNotOpen,          // open() has not succeeded
    kInvalidArgument,  // non-finite setpoint, bad arm index
    kTimeout,          // a non-RT operation (boot, SDO) timed out
    kTxOverrun,        // transmit queue full (ENOBUFS): a setpoint was not sent
    kIoError,          // socket or device error
    kFault,            // the bus or a drive is in fault; see Feedback::faults
    kUnsupported,      // the implementation does not offer this operation
};

const char* to_string(BusStatus s) noexcept;

// Fault bits, latched until fault_reset() succeeds. One bit per documented fault.
enum BusFault : std::uint32_t {
  kFaultNone = 0,
  kFaultDrive = 1U << 0,            // a drive's statusword reports Fault
  kFaultEmergency = 1U << 1,        // EMCY message received
  kFaultHeartbeatLost = 1U << 2,    // a node's heartbeat timed out
  kFaultFeedbackMissing = 1U << 3,  // expected TPDO/feedback missing or late
  kFaultFollowingError = 1U << 4,   // drive reports following error
  kFaultBusOff = 1U << 5,           // CAN controller bus-off
  kFaultTxOverrun = 1U << 6,        // ENOBUFS / transmit queue overrun
  kFaultRxOverflow = 1U << 7,       // receive queue dropped frames
  kFaultBusError = 1U << 8,         // CAN error frames (error passive, ACK, controller)
  kFaultFeedbackFrozen = 1U << 9,   // feedback did not change while motion was commanded
  kFaultPowerTimeout = 1U << 10,    // servo on/off did not complete in time
  kFaultProtocol = 1U << 11,        // unexpected or malformed frame from a drive
  kFaultWarning = 1U << 12,         // drive warning bit (informational, not a stop)
};

enum class PowerState : std::uint8_t {
  kOff = 0,    // drives not enabled (CiA 402: switch on disabled / ready / switched on)
  kEnabling,   // servo on in progress
  kOn,         // operation enabled, following setpoints
  kDisabling,  // servo off in progress
  kFault,      // a drive of this arm is in fault
};

const char* to_string(PowerState s) noexcept;

// The cell's safety I/O node as the bus last heard it (CiA 401: digital inputs 0x6000:01
// in its TPDO1; SimBus and MockBus: a simulated node). The RT task makes sense of the bits
// (rt/safety_io.hpp); the bus only says whether they can be trusted.
struct SafetyIoSample {
  bool present = false;     // the bus has an I/O node
  bool valid = false;       // the node is operational and its inputs are fresh
  std::uint8_t inputs = 0;  // digital inputs, 8 bits (0x6000:01)
};

// One arm's gripper jaws as the bus last heard them (SimBus: a simulated gripper; CanOpenBus:
// an electric gripper's drive, ADR 0103; a bus without jaw sensors: not present).
// A gripper's faults are its own: they are not in Feedback::faults, so they never stop or
// move an arm (the controller reports them; docs/safety.md).
struct GripperSample {
  bool present = false;          // the bus senses this gripper's jaws
  double closed_fraction = 0.0;  // 0 fully open .. 1 fully closed (on a part: where it stops)
  bool valid = true;             // its node is heard and enabled (false: the fraction is stale)
  std::uint32_t faults = 0;      // BusFault bits of the gripper's node, latched like a drive's
};

struct Feedback {
  std::int64_t timestamp_ns = 0;                // time of the newest sample
  std::uint64_t sample_seq = 0;                 // increments when new feedback arrived
  std::array<double, kin::kJoints> q_rad{};     // actual joint positions (Epson q)
  std::array<double, kin::kJoints> qd_rad_s{};  // actual velocities (0 if unknown)
  std::array<PowerState, kin::kArms> power{};
  std::uint32_t faults = kFaultNone;                       // BusFault bits, bus-wide, latched
  std::array<std::uint32_t, kin::kJoints> joint_faults{};  // per-joint BusFault bits
  SafetyIoSample io{};
  std::array<GripperSample, kin::kArms> grip{};
};

struct Setpoints {
  std::array<double, kin::kJoints> q_rad{};     // position setpoints (Epson q)
  std::array<double, kin::kJoints> qd_rad_s{};  // velocity feed-forward
  std::array<bool, kin::kArms> active{};        // false: hold, do not send for this arm
  std::uint8_t io_outputs = 0;                  // the I/O node's digital outputs (0x6200:01)
  std::array<bool, kin::kArms> grip_close{};    // each arm's gripper commanded closed
};

class ServoBus {
 public:
  ServoBus() = default;
  ServoBus(const ServoBus&) = delete;
  ServoBus& operator=(const ServoBus&) = delete;
  virtual ~ServoBus() = default;

  // Non-RT. Bring the bus up to the point where drives can be enabled. May block.
  virtual BusStatus open() = 0;
  // Non-RT. Disable the drives (if on) and release the bus.
  virtual void close() = 0;

  // RT-safe. See the file comment for the calling order.
  virtual BusStatus read_feedback(std::int64_t now_ns, Feedback& out) noexcept = 0;
  virtual BusStatus write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept = 0;

  // RT-safe requests; completion is seen in Feedback::power.
  // Servo on: the drive takes its actual position as target first (no jump). Servo off:
  // a normal disable (CiA 402 0x0007 -> 0x0006: the drive stops on its profile and holds).
  // While a quick stop of this arm is in progress (see quick_stop), request_power(false)
  // changes nothing (kOk) and request_power(true) is refused (kFault).
  virtual BusStatus request_power(kin::Arm arm, bool on) noexcept = 0;
  // A complete stop-then-power-off request (stop category 1; the e-stop's and every
  // Fault's reaction): the arm's drives decelerate on their own quick-stop ramp (CiA 402
  // quick stop 0x0002, ramp 0x6085) and are switched off (0x0000) once they stand still,
  // or after a bounded time, which is then a fault (kFaultPowerTimeout where the
  // implementation supervises it). Feedback::power reads kDisabling during the ramp and
  // kOff (or kFault) after it. A later request_power(false) must not turn it into a normal
  // disable; calling quick_stop again does not restart it. Also valid on an arm in fault.
  virtual BusStatus quick_stop(kin::Arm arm) noexcept = 0;
  // Stop category 0 (an e-stop configured so, rt.estop_category = 0): power is removed
  // from the arm's drives at once, without a ramp, and the brakes stop it (CiA 402 disable
  // voltage 0x0000 at the next exchange). Feedback::power reads kOff once every drive
  // reports it (kDisabling until then). It overrides a quick stop in progress; a later
  // quick_stop or request_power(false) does not turn it into a ramp, and request_power(true)
  // is refused (kFault) until the arm is off. Also valid on an arm in fault.
  virtual BusStatus disable_now(kin::Arm arm) noexcept = 0;
  // Clear latched faults and reset faulted drives (CiA 402 fault reset).
  virtual BusStatus fault_reset() noexcept = 0;

  // Setpoints reach the drives every this many RT ticks (1 = every tick).
  [[nodiscard]] virtual std::int32_t exchange_period_ticks() const noexcept = 0;
  [[nodiscard]] virtual const char* name() const noexcept = 0;
};

}  // namespace c3::hal
