// Controller: the RT core as one object, bound to a ServoBus. It owns the state machine,
// the interpolators, the safety supervisor, the IK step, every hand-off (JointTarget queue,
// command queue, status and published-state seqlocks) and the telemetry/event rings.
//
// Two pure, allocation-free, noexcept steps carry all behaviour:
//   rt_step(now_ns, timing)   RT task, every period: commands -> feedback -> targets ->
//                             state machine -> interpolate / stop -> supervisor ->
//                             setpoints -> telemetry -> status
//   ik_process(frame, now_ns) IK task, per hand frame: clutch, mapping, IK, branch
//                             selection, end velocity for both arms -> JointTarget queue
// The same code runs live (LiveRuntime: RT thread on the periodic executive, IK thread on
// a FrameSource) and in simulated time (SimDriver). See docs/realtime.md.
//
// Control API (servo_on/off, move_home, estop, reset, inject_fault, status): callable from any
// non-RT thread; commands go through a lock-free queue (producers serialised by a spin flag on the
// non-RT side), status is a seqlock snapshot refreshed every status_every_ticks. The e-stop does
// not queue: it raises an atomic request that rt_step() reads first, so it can never be refused by
// a full queue and takes effect at the next tick whatever else is queued (ADR 0050). Every command
// gets an id; the RT task publishes its verdict per id (accepted, or refused with a CommandReason)
// in a lock-free ring of the last kOutcomesKept outcomes, which the caller polls with outcome()
// (ADR 0051).
//
// A Controller arms C3_ASSERT's latch mode for its lifetime (c3/core/assert.hpp): a failed
// assert anywhere in the process then takes its call site's fallback, and the next
// rt_step enters Fault (FaultReason::kAssert) with the site in the status (ADR 0075).
// Bus calls the bus refuses are counted (ControllerStatus::bus_refusals) and each has a
// reaction (docs/safety.md; ADR 0076).
//
// Units: rad, rad/s, m, s, ns. Errors: ControllerConfig::validate(); runtime faults are
// states (Fault + FaultReason), never exceptions.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "c3/comms/hand_frame.hpp"
#include "c3/core/assert.hpp"
#include "c3/core/config.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/kin/mapping.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/events.hpp"
#include "c3/rt/gripper.hpp"
#include "c3/rt/ik_step.hpp"
#include "c3/rt/interpolator.hpp"
#include "c3/rt/jog.hpp"
#include "c3/rt/joint_move.hpp"
#include "c3/rt/safety_io.hpp"
#include "c3/rt/seqlock.hpp"
#include "c3/rt/sizes.hpp"
#include "c3/rt/spsc_ring.hpp"
#include "c3/rt/state_machine.hpp"
#include "c3/rt/supervisor.hpp"
#include "c3/rt/types.hpp"

namespace c3::rt {

// Slip budget, in missed releases (periods the RT task did not run on time): a cycle that
// overran by k periods, or a thread stalled for k periods, counts k, so a long stall is a
// Fault at once however few wake-ups it took.
struct SlipBudget {
  int max_consecutive = 3;  // [1, 1000]: this many missed releases in a row -> Fault
  // [1, 100000]: more missed releases than this within the last second -> Fault. Counted
  // in 10 ms buckets over a window of 1.00-1.01 s (fixed storage, any count).
  int max_per_second = 20;
};

// Move-home (issue 10, ADR 0096): the pose the arms are brought to before teleoperation
// and how fast. Speeds are fractions of Table 4.1 (the model's qd_max), never above the
// supervisor's caps; accelerations fractions of the supervisor's acceleration caps.
struct HomeConfig {
  std::array<JointVec, kin::kArms> q{kin::default_teleop_home(), kin::default_teleop_home()};
  double speed_fraction = 0.25;  // (0, 0.25]: ISO 10218-1's reduced speed, in joint space
  double accel_fraction = 0.25;  // (0, 1]
  double jerk_time_s = 0.05;     // jerk = acceleration / this
};

struct ControllerConfig {
  std::int64_t period_ns = cfg::kRtPeriodNs;
  std::array<bool, kin::kArms> arm_enabled{true, true};
  InterpolatorConfig interp{};
  SafetyConfig safety{};  // period_s is overwritten from period_ns
  IkStepConfig ik{};
  // Input staleness: no JointTarget for stale_intervals x the measured frame interval
  // (clamped to [stale_min_s, stale_max_s]) stops teleoperation.
  double stale_intervals = 3.0;
  double stale_min_s = 0.020;
  double stale_max_s = 0.100;
  SlipBudget slips{};
  HomeConfig home{};
  JogConfig jog{};
  SafetyIoConfig io{};      // the cell's safety I/O node (safety_io.*)
  GripperConfig gripper{};  // the arms' grippers (gripper.*)
  // Stop category of every e-stop (the command and the safety input, IEC 60204-1): 1 = the
  // drives' quick stop ramp, then power off; 0 = power off at once, the brakes stop the arm.
  // Every other Fault is category 1.
  std::int32_t estop_category = 1;
  double power_timeout_s = 3.0;             // servo on/off must complete within this
  double feedback_timeout_s = 0.020;        // powered and no new feedback sample for this long
  double following_error_max = 0.25;        // rad, |q_act - q_cmd| while powered
  std::int32_t status_every_ticks = 10;     // status snapshot refresh (1 ms at 10 kHz)
  std::uint32_t telemetry_every_ticks = 1;  // RT telemetry row decimation in the ring
  // The ranges of kControllerParams, the arms (rt.arms), the staleness clamp (min <= max),
  // then the interpolator's, the supervisor's, the IK step's and the safety I/O's validate(),
  // the grippers' (their valves on bits no lamp uses) and the jog's hold-to-run bound.
  [[nodiscard]] ConfigError validate() const noexcept;
};

namespace detail {
// Arm `Arm`'s home pose (home.left_deg / home.right_deg).
template <std::size_t Arm>
constexpr params::Param<ControllerConfig> home_pose(std::string_view key, std::string_view doc) {
  return params::numbers_at<ControllerConfig>(
             key, "deg", params::closed(-360.0, 360.0), doc, kin::kJointsPerArm,
             [](const ControllerConfig& c, std::size_t i) { return c.home.q[Arm][i]; },
             [](ControllerConfig& c, std::size_t i, double x) { c.home.q[Arm][i] = x; })
      .scaled(params::kDeg);
}
}  // namespace detail

// ControllerConfig's own parameters (rt.arms is bound by the app: a list of names).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kControllerParams{
    params::number<&ControllerConfig::period_ns>("rt.period_ms", "ms", params::closed(0.02, 10.0), "RT task period (interpolation, supervision, HAL I/O)").scaled(params::kMsToNs),
    params::integer<&ControllerConfig::slips, &SlipBudget::max_consecutive>("rt.slip_max_consecutive", "cycles", params::closed(1, 1000), "missed releases in a row (a stall of this many periods) that make a Fault"),
    params::integer<&ControllerConfig::slips, &SlipBudget::max_per_second>("rt.slip_max_per_second", "cycles", params::closed(1, 100000), "missed releases within one second that make a Fault"),
    params::number<&ControllerConfig::stale_intervals>("rt.stale_intervals", "frame intervals", params::closed(1.0, 50.0), "input is stale after this many measured frame intervals without a target"),
    params::number<&ControllerConfig::stale_min_s>("rt.stale_min_ms", "ms", params::above(0.0, 1000.0), "lower clamp of the staleness timeout").scaled(params::kMs),
    params::number<&ControllerConfig::stale_max_s>("rt.stale_max_ms", "ms", params::above(0.0, 1000.0), "upper clamp of the staleness timeout").scaled(params::kMs),
    params::number<&ControllerConfig::power_timeout_s>("rt.power_timeout_ms", "ms", params::closed(10.0, 60000.0), "servo on/off must complete within this").scaled(params::kMs),
    params::number<&ControllerConfig::feedback_timeout_s>("rt.feedback_timeout_ms", "ms", params::closed(0.5, 1000.0), "powered and no new feedback for this long: Fault").scaled(params::kMs),
    params::number<&ControllerConfig::following_error_max>("rt.following_error_max_deg", "deg", params::closed(0.1, 170.0), "|q_act - q_cmd| beyond this while powered: Fault").scaled(params::kDeg),
    params::integer<&ControllerConfig::estop_category>("rt.estop_category", "", params::closed(0, 1), "stop category of every e-stop, command or input: 1 = quick stop ramp, then power off; 0 = power off at once (brakes)"),
    params::integer<&ControllerConfig::status_every_ticks>("rt.status_every_ticks", "ticks", params::closed(1, 100000), "status snapshot refresh period"),
    detail::home_pose<0>("home.left_deg", "move-home: the left arm's home pose, J1..J6 (safe, its TCP in the safe box)"),
    detail::home_pose<1>("home.right_deg", "move-home: the right arm's home pose, J1..J6 (safe, its TCP in the safe box)"),
    params::number<&ControllerConfig::home, &HomeConfig::speed_fraction>("home.speed_fraction", "", params::above(0.0, 0.25), "move-home: joint speed as a fraction of Table 4.1's maximum (reduced speed)"),
    params::number<&ControllerConfig::home, &HomeConfig::accel_fraction>("home.accel_fraction", "", params::above(0.0, 1.0), "move-home: joint acceleration as a fraction of the supervisor's cap"),
    params::number<&ControllerConfig::home, &HomeConfig::jerk_time_s>("home.jerk_time_ms", "ms", params::closed(1.0, 1000.0), "move-home: time to reach full acceleration (jerk limit)").scaled(params::kMs),
    params::number<&ControllerConfig::jog, &JogConfig::joint_speed_fraction>("jog.joint_speed_fraction", "", params::above(0.0, 0.25), "jog: joint speed as a fraction of Table 4.1's maximum (reduced speed)"),
    params::number<&ControllerConfig::jog, &JogConfig::tcp_speed>("jog.tcp_speed_mm_s", "mm/s", params::above(0.0, 250.0), "jog: Cartesian speed, and the TCP speed no jog exceeds (ISO 10218-1 reduced speed: 250 mm/s at most)").scaled(params::kMilli),
    params::number<&ControllerConfig::jog, &JogConfig::angular_speed>("jog.angular_speed_deg_s", "deg/s", params::above(0.0, 90.0), "jog: Cartesian rotation rate").scaled(params::kDeg),
    params::number<&ControllerConfig::jog, &JogConfig::accel_fraction>("jog.accel_fraction", "", params::above(0.0, 1.0), "jog: joint acceleration as a fraction of the supervisor's cap"),
    params::number<&ControllerConfig::jog, &JogConfig::timeout_s>("jog.timeout_ms", "ms", params::closed(5.0, 80.0), "jog: no jog request for this long stops the arm (hold-to-run; with the stop it must fit in 100 ms)").scaled(params::kMs),
};
// clang-format on

// Default config with the default zones (add_default_zones) already filled in and the
// supervisor's mounts taken from kin's cell model.
ControllerConfig default_controller_config() noexcept;

// The start pose for both arms (Epson q, rad): kin::default_teleop_home(), (0, 0, 0, 0, 90,
// 0) deg: flange pointing along +z_B (down in the cell) at (0.350, 0, 0.635) m in the base
// frame, inside kin's default safe box, 90 deg from the wrist singularity.
JointVec default_home_q() noexcept;

struct FaultRecord {
  std::int64_t tick = 0;
  std::int64_t t_ns = 0;
  FaultReason reason = FaultReason::kNone;
  std::uint32_t bus_faults = 0;
};

struct TimingStats {
  std::int64_t period_ns = 0;
  std::int64_t wake_last_ns = 0;
  std::int64_t wake_max_ns = 0;
  double wake_mean_ns = 0.0;
  std::int64_t exec_last_ns = 0;
  std::int64_t exec_max_ns = 0;
  double exec_mean_ns = 0.0;
  std::uint64_t slips = 0;             // cycles that overran (late wake-ups or long steps)
  std::uint64_t missed_releases = 0;   // releases missed by them, in total (>= slips)
  std::int32_t consecutive_slips = 0;  // missed releases in a row, up to this tick
  std::int32_t slips_last_second = 0;  // missed releases within the last second
};

// Bus calls the RT task made and the bus refused (a status other than kOk), by operation.
// The reaction to each is in docs/safety.md ("When the bus refuses a call").
enum class BusOp : std::uint8_t { kWrite = 1, kPowerOn, kPowerOff, kQuickStop, kFaultReset };
struct BusRefusals {
  std::uint64_t write = 0;        // write_setpoints
  std::uint64_t power_on = 0;     // request_power(true): the servo-on is refused
  std::uint64_t power_off = 0;    // request_power(false): a quick stop is asked instead
  std::uint64_t quick_stop = 0;   // quick_stop: a normal disable is asked instead
  std::uint64_t fault_reset = 0;  // fault_reset: the reset is refused
};

struct ControllerStatus {
  std::int64_t tick = 0;
  std::int64_t t_ns = 0;
  State state = State::kServoOff;
  std::uint64_t epoch = 0;
  bool rt_scheduling = false;  // live runtime: SCHED_FIFO + mlockall active
  bool simulated = false;
  std::array<hal::PowerState, kin::kArms> power{};
  std::uint32_t bus_faults = 0;
  FaultReason last_fault = FaultReason::kNone;
  std::array<FaultRecord, rt::kStatusFaultsKept> faults{};  // newest at faults_count-1 % N
  std::uint32_t faults_count = 0;
  std::array<bool, kin::kArms> arm_following{};
  std::array<bool, kin::kArms> arm_homing{};  // in a move-home (or stopping out of one)
  std::array<bool, kin::kArms> arm_servo{};   // in the servo set (powered or powering up)
  std::array<ArmActivity, kin::kArms> arm_activity{};
  std::uint64_t homes_done = 0;
  std::uint64_t homes_aborted = 0;
  std::uint64_t jogs = 0;         // jogs started (a stream of requests from rest is one jog)
  SafetyIoView io{};              // the safety inputs as the RT task read them this tick
  bool grippers_enabled = false;  // gripper.enabled
  std::array<GripperView, kin::kArms> grippers{};  // each arm's gripper
  std::array<JointVec, kin::kArms> q_cmd{};
  std::array<JointVec, kin::kArms> q_act{};
  double min_distance = 0.0;
  std::uint64_t targets_taken = 0;
  std::uint64_t targets_wrong_epoch = 0;
  std::uint64_t stop_requests = 0;
  std::uint64_t stale_events = 0;
  std::uint64_t hand_lost_events = 0;
  std::uint64_t commands_accepted = 0;
  std::uint64_t commands_refused = 0;
  std::array<std::array<std::uint64_t, kSupervisorFlagCount>, kin::kArms>
      interventions{};  // by bit
  std::uint64_t rt_events_dropped = 0;
  std::uint64_t rt_telemetry_dropped = 0;
  std::uint64_t ik_frames = 0;
  std::uint64_t ik_frames_skipped = 0;
  std::uint64_t ik_failures = 0;
  // Per arm, the IK task's latest operator warnings (kin::ArmWarnings::packed()).
  std::array<std::uint16_t, kin::kArms> warnings{};
  std::uint64_t ik_events_dropped = 0;
  std::uint64_t ik_telemetry_dropped = 0;
  std::uint64_t targets_dropped = 0;
  BusRefusals bus_refusals{};
  AssertSite assert_site{};           // the last failed C3_ASSERT the RT task took (kAssert)
  std::uint64_t assert_failures = 0;  // failed C3_ASSERTs in this process, when last taken
  TimingStats timing{};
};

// What the executive measured about the cycle (live); zero in simulation.
struct TickTiming {
  std::int64_t wake_latency_ns = 0;
  std::int64_t prev_exec_ns = 0;  // execution time of the previous cycle
  bool slipped = false;           // the previous cycle ended after its next release
  std::int64_t late_ns = 0;       // by how much (ns)
  // Releases skipped because of it (the executive: (late_ns / period) + 1). A slipped
  // cycle counts at least 1 even if this is 0.
  std::int64_t missed_releases = 0;
};

class RingEventSink final : public EventSink {
 public:
  // A full ring drops the event and counts it (status: rt/ik_events_dropped); the RT task
  // must not wait for the logger.
  void emit(const Event& e) noexcept override { (void)ring.try_push(e); }
  SpscRing<Event, cfg::kEventRingCapacity> ring;
};

enum class CommandStatus : std::uint8_t { kOk = 0, kQueueFull };

// What submit() returns: whether the command reached the RT task's queue, and its id (the
// key of its outcome; 0 when it was not queued).
struct CommandTicket {
  CommandStatus status = CommandStatus::kOk;
  std::uint64_t id = 0;
};

// What Controller::move_home() did: refused before queueing (reason != kNone; nothing was
// queued, nothing moves), or queued (status kOk, id: the RT task's verdict follows as for
// any command). Units: s.
struct MoveRequest {
  CommandTicket ticket{};
  CommandReason reason = CommandReason::kNone;  // refused by the planner
  PoseCheck blocked{};                          // kPathBlocked: the first unsafe pose on the path
  double blocked_at = 0.0;  // kPathBlocked: where, as a fraction of the path [0, 1]
  double duration_s = 0.0;  // the planned move (queued)
};

// A move-home the control thread planned for the RT task (Controller::move_home).
struct HomePlan {
  std::uint64_t id = 0;  // the command it belongs to
  std::uint8_t arms = 0;
  std::array<JointMove, kin::kArms> move{};
};

// Frozen-feedback watchdog (a feedback stage, controller_stages.hpp): true once the
// powered controller saw no new feedback sample (sample_seq unchanged) for longer than the
// timeout. Unpowered, it only follows along. RT-safe.
class FeedbackWatchdog {
 public:
  [[nodiscard]] bool update(std::uint64_t sample_seq, std::int64_t now_ns, bool powered,
                            std::int64_t timeout_ns) noexcept;

 private:
  std::uint64_t last_seq_ = 0;
  std::int64_t last_change_ns_ = 0;
};

// The interpolator configuration a Controller with `c` runs each arm with: c.interp with
// its zero (default) caps derived from the supervisor's. Pure.
InterpolatorConfig interpolator_config(const ControllerConfig& c) noexcept;

class Controller {
 public:
  Controller(const ControllerConfig& cfg, hal::ServoBus& bus) noexcept;
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // --- RT task ------------------------------------------------------------------------
  void rt_step(std::int64_t now_ns, const TickTiming& timing = {}) noexcept;

  // --- IK task ------------------------------------------------------------------------
  // Processes one frame; pushes a JointTarget (counts a drop when the queue is full).
  void ik_process(const comms::HandFrame& frame, std::int64_t now_ns,
                  std::int64_t exec_ns = 0) noexcept;
  void ik_note_skipped(std::uint64_t n) noexcept {
    ik_skipped_.fetch_add(n, std::memory_order_relaxed);
  }
  // IK-task side: hands over a JointTarget computed elsewhere (tests, another solver).
  // Same single producer as ik_process(). False (and a counted drop) when the queue is full.
  bool submit_target(const JointTarget& t) noexcept { return targets_.try_push(t); }
  // What the RT task last published (state, epoch, commanded q); any thread.
  [[nodiscard]] RtPublished published() const noexcept { return published_.load(); }

  // --- Control API (any non-RT thread) ------------------------------------------------
  CommandStatus servo_on() noexcept { return command(CommandKind::kServoOn); }
  CommandStatus servo_off() noexcept { return command(CommandKind::kServoOff); }
  // Never kQueueFull: the e-stop bypasses the queue.
  CommandStatus estop() noexcept { return command(CommandKind::kEstop); }
  CommandStatus reset() noexcept { return command(CommandKind::kReset); }
  CommandStatus inject_fault() noexcept { return command(CommandKind::kInjectFault); }
  CommandStatus command(CommandKind k) noexcept { return submit(k).status; }
  // Queues k (kEstop: raises the e-stop request) and returns its id. Wait-free for the
  // e-stop; other kinds take a spin flag shared only with other non-RT callers.
  CommandTicket submit(CommandKind k) noexcept { return submit(k, kArmsBoth); }
  // The same for the arms `arms` (kArm*Bit) of servo-on / servo-off.
  CommandTicket submit(CommandKind k, std::uint8_t arms) noexcept;
  // Move-home of `arms` (kArm*Bit) to config().home.q, for the control thread (not RT; a
  // few ms). Refused here, with the reason, unless the RT task last published Standby with
  // those arms enabled and still; else it plans one synchronised jerk-limited move per arm
  // (JointMove) from the commanded pose at the reduced speed of config().home, checks the
  // path every kHomeCheckStep rad of the largest joint's travel with both arms (the other
  // at its commanded pose) against the hard limits everywhere and the soft margins from
  // the first pose clear of them on (an arm may leave a margin it rests in, never enter
  // one), and queues it. The RT task accepts it only if the arms are still where it was
  // planned from; the supervisor checks every tick of it, and a stop request, a servo-off
  // or leaving Standby stops it (kHomeAborted).
  MoveRequest move_home(std::uint8_t arms) noexcept;
  static constexpr double kHomeCheckStep = 0.005;  // rad
  static constexpr int kHomeCheckMaxPoses = 8192;
  // A jog request (jog.hpp) for the RT task, from the control thread: stored in arm
  // r.arm's slot with a new sequence number (returned; 0 and nothing stored when r is not
  // valid). The RT task decides on it at its next tick (jog_outcome) and, if accepted, moves
  // the arm until jog.timeout_ms pass without a newer request for that arm. Takes the spin
  // flag shared with submit().
  std::uint64_t jog(JogRequest r) noexcept;
  // The RT task's verdict on arm `arm`'s jog request `seq`: true once decided (or
  // superseded by a newer request of that arm, whose verdict `out` then holds).
  bool jog_outcome(std::uint8_t arm, std::uint64_t seq, CommandOutcome& out) const noexcept;
  // The RT task's verdict on command `id`: true and `out` filled once it decided, false
  // while it is still queued (or when kOutcomesKept newer commands have overwritten it).
  // An e-stop's outcome: see estop_taken().
  bool outcome(std::uint64_t id, CommandOutcome& out) const noexcept;
  // The newest e-stop the RT task has acted on (id 0: none yet). Every e-stop with an id
  // <= its id has been acted on (several requests between two ticks are taken together).
  [[nodiscard]] CommandOutcome estop_taken() const noexcept { return estop_ack_.load(); }
  static constexpr std::size_t kOutcomesKept = 64;
  [[nodiscard]] ControllerStatus status() const noexcept { return status_.load(); }
  void set_runtime_info(bool rt_scheduling, bool simulated) noexcept;

  // --- Consumers (one logger thread) --------------------------------------------------
  SpscRing<RtTelemetry, cfg::kTelemetryRingCapacity>& rt_telemetry() noexcept { return rt_tel_; }
  SpscRing<IkTelemetry, cfg::kIkTelemetryRingCapacity>& ik_telemetry() noexcept { return ik_tel_; }
  SpscRing<Event, cfg::kEventRingCapacity>& rt_events() noexcept { return rt_events_.ring; }
  SpscRing<Event, cfg::kEventRingCapacity>& ik_events() noexcept { return ik_events_.ring; }

  // --- Inspection (tests, same thread as rt_step) -------------------------------------
  [[nodiscard]] State state() const noexcept { return state_; }
  [[nodiscard]] const ControllerConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] const hal::Setpoints& last_setpoints() const noexcept { return sp_; }
  [[nodiscard]] std::int64_t tick() const noexcept { return tick_; }
  // The IK step (IK-thread state: read it from the IK thread, or when no IK thread runs).
  [[nodiscard]] const IkStep& ik() const noexcept { return ik_; }
  [[nodiscard]] FaultReason last_fault() const noexcept { return last_fault_; }
  [[nodiscard]] const ArmInterpolator& interpolator(std::size_t arm) const noexcept {
    return interp_[arm];
  }

 private:
  enum class ArmMode : std::uint8_t { kHold, kFollow, kStop, kMove, kJog };

  // rt_step's stages, in its order (the decisions are in controller_stages.hpp).
  void take_estop(std::int64_t now_ns) noexcept;
  void take_assert(std::int64_t now_ns) noexcept;
  void handle_commands(std::int64_t now_ns) noexcept;
  // The safety inputs of this tick's feedback: the view, an event per change, and the reset
  // button (a reset, if Fault and the inputs are healthy).
  void take_safety_io(std::int64_t now_ns) noexcept;
  // Reads feedback, runs the watchdog and the following-error check; true on a bus I/O error.
  bool read_feedback(std::int64_t now_ns) noexcept;
  bool check_stale(std::int64_t now_ns) noexcept;
  [[nodiscard]] StateInputs state_inputs(bool slip_exceeded, bool bus_error,
                                         bool stale) const noexcept;
  void step_state(const StateInputs& in, bool bus_error, std::int64_t now_ns) noexcept;
  // Servo-on and reset timeouts; unpowered arms' commanded state follows feedback.
  void run_timeouts(std::int64_t now_ns) noexcept;
  void write_setpoints(std::int64_t now_ns) noexcept;
  void report_gripper_state(std::int64_t now_ns) noexcept;

  [[nodiscard]] CommandReason decide(const Command& c, std::int64_t now_ns) noexcept;
  [[nodiscard]] CommandReason start_servo_on(std::uint8_t arms, std::int64_t now_ns) noexcept;
  // Servo-on of more arms while powered: they join the session once their drives are on.
  [[nodiscard]] CommandReason join_arms(std::uint8_t arms, std::int64_t now_ns) noexcept;
  [[nodiscard]] CommandReason start_servo_off(std::uint8_t arms, std::int64_t now_ns) noexcept;
  // Per-arm power while powered: joining arms become active once on (or are refused at
  // the power timeout); leaving arms power off once at rest; inactive arms follow feedback.
  void run_arm_power(std::int64_t now_ns) noexcept;
  [[nodiscard]] std::uint8_t servo_mask() const noexcept;
  [[nodiscard]] ArmActivity activity(std::size_t a) const noexcept;
  void clear_servo_set() noexcept;
  [[nodiscard]] CommandReason start_reset(std::int64_t now_ns) noexcept;
  [[nodiscard]] CommandReason start_home(const Command& c, std::int64_t now_ns) noexcept;
  // A move-home in progress stops (controlled) on a stop request, a servo-off, outside
  // Standby, or when the enabling switch is released or the door opens.
  void check_home(std::int64_t now_ns) noexcept;
  // The move-home sample of arm a (mode kMove); at its end the arm holds at home.
  void sample_home(std::size_t a, std::int64_t now_ns, JointVec& want) noexcept;
  // Takes each arm's newest jog request (verdict, start, refresh) and ends a jog whose
  // requests stopped, or on a stop request, a servo-off or outside Standby.
  void check_jog(std::int64_t now_ns) noexcept;
  void take_jog_request(std::size_t a, const JogRequest& r, std::int64_t now_ns) noexcept;
  // The jog sample of arm a (mode kJog): one JogStep from the commanded state.
  void sample_jog(std::size_t a, JointVec& want) noexcept;
  [[nodiscard]] MoveRequest plan_home(std::uint8_t arms, const RtPublished& p,
                                      HomePlan& plan) const noexcept;
  // First pose of the planned path that is unsafe (blocked.ok(): none).
  [[nodiscard]] MoveRequest check_home_path(const RtPublished& p,
                                            const HomePlan& plan) const noexcept;
  // A grip command the RT task accepted: the grippers of `arms` open or close.
  void start_grip(std::uint8_t arms, bool close, std::int64_t now_ns) noexcept;
  // The hand's gripper level of each arm that follows it in Teleop (Grippers::follow_hand).
  void take_hand_grips(std::int64_t now_ns) noexcept;
  void note_grip(std::size_t a, std::int64_t now_ns) noexcept;
  void record_outcome(const Command& c, CommandReason why, std::int64_t now_ns) noexcept;
  void take_targets(std::int64_t now_ns) noexcept;
  void enter(State next, FaultReason why, std::int64_t now_ns) noexcept;
  void enter_servo_off(std::int64_t now_ns) noexcept;
  void enter_standby(State prev, std::int64_t now_ns) noexcept;
  void enter_fault(FaultReason why, std::int64_t now_ns) noexcept;
  // Normal disable of one arm, with the quick stop as the fallback (docs/safety.md).
  void power_off(std::size_t arm, std::int64_t now_ns) noexcept;
  void note_bus_refusal(BusOp op, std::size_t arm, hal::BusStatus st, std::int64_t now_ns) noexcept;
  [[nodiscard]] JointVec measured_q(std::size_t arm) const noexcept;
  void arm_stop(std::size_t a) noexcept;
  void produce_wants(std::int64_t now_ns, std::array<JointVec, kin::kArms>& want) noexcept;
  void account_timing(const TickTiming& t, std::int64_t now_ns) noexcept;
  void publish(std::int64_t now_ns, const SupervisorResult& sr,
               const std::array<JointVec, kin::kArms>& want) noexcept;
  void emit(std::int64_t now_ns, EventKind k, std::uint8_t arm, double value,
            double limit = 0.0) noexcept;
  bool bus_fatal() const noexcept;

  ScopedAssertLatch assert_latch_;  // first member: armed before anything can assert
  ControllerConfig cfg_;
  hal::ServoBus& bus_;
  double dt_;
  Supervisor sup_;
  std::array<ArmInterpolator, kin::kArms> interp_;
  std::array<ArmMode, kin::kArms> mode_{};
  std::array<bool, kin::kArms> homing_{};   // in a move-home, or stopping out of one
  std::array<bool, kin::kArms> servo_{};    // servo set: powered or powering up
  std::array<bool, kin::kArms> joining_{};  // powering up to join a powered session
  std::array<std::int64_t, kin::kArms> join_req_ns_{};
  std::array<bool, kin::kArms> leaving_{};        // stopping, then off (a partial servo-off)
  std::array<bool, kin::kArms> jogging_{};        // in a jog, or stopping out of one
  std::array<bool, kin::kArms> jog_releasing_{};  // released: ramping to rest
  std::array<JogRequest, kin::kArms> jog_{};      // the request being followed
  std::array<std::int64_t, kin::kArms> jog_deadline_ns_{};
  std::array<std::uint64_t, kin::kArms> jog_seen_{};  // newest request seq taken
  std::array<JointMove, kin::kArms> home_move_{};
  std::array<std::int64_t, kin::kArms> home_t0_ns_{};
  IkStep ik_;
  JogStep jog_step_;  // both arms share the model
  SafetyIoMonitor io_monitor_;
  SafetyIoView io_{};
  GripHands grip_hands_;  // IK-thread state
  Grippers grippers_;

  // Hand-offs.
  SpscRing<JointTarget, cfg::kTargetQueueCapacity> targets_;
  SpscRing<Command, rt::kCommandQueueCapacity> commands_;
  Seqlock<HomePlan> home_plan_;  // written under command_lock_ with its command
  std::array<Seqlock<JogRequest>, kin::kArms> jog_req_;  // written under command_lock_
  std::array<Seqlock<CommandOutcome>, kin::kArms> jog_ack_;
  std::atomic<std::uint64_t> jog_seq_{0};
  std::atomic_flag command_lock_ = ATOMIC_FLAG_INIT;
  std::atomic<std::uint64_t> command_id_{0};
  std::atomic<std::uint64_t> estop_req_{0};  // id of the newest e-stop request (0: none)
  std::array<Seqlock<CommandOutcome>, kOutcomesKept> outcomes_;  // slot id % kOutcomesKept
  Seqlock<CommandOutcome> estop_ack_;
  Seqlock<ControllerStatus> status_;
  Seqlock<RtPublished> published_;
  SpscRing<RtTelemetry, cfg::kTelemetryRingCapacity> rt_tel_;
  SpscRing<IkTelemetry, cfg::kIkTelemetryRingCapacity> ik_tel_;
  RingEventSink rt_events_;
  RingEventSink ik_events_;
  std::atomic<std::uint64_t> ik_skipped_{0};
  std::atomic<std::uint64_t> ik_frames_{0};
  std::atomic<std::uint64_t> ik_failures_{0};
  std::array<std::atomic<std::uint16_t>, kin::kArms> ik_warnings_{};  // IkTelemetry::warnings
  std::atomic<bool> rt_scheduling_{false};
  std::atomic<bool> simulated_{false};

  // RT-task state.
  State state_ = State::kServoOff;
  std::int64_t tick_ = 0;
  std::uint64_t epoch_ = 0;
  hal::Feedback fb_{};
  hal::Setpoints sp_{};
  bool servo_on_req_ = false;
  bool servo_off_req_ = false;
  bool reset_req_ = false;
  bool estop_latched_ = false;
  std::uint64_t estop_taken_id_ = 0;  // newest e-stop request acted on
  bool inject_fault_ = false;
  std::int64_t power_req_ns_ = 0;
  bool engaged_ = false;
  bool segment_pending_ = false;
  bool status_dirty_ = false;
  std::int64_t reset_req_ns_ = 0;
  JointTarget last_target_{};
  bool have_target_ = false;
  std::int64_t last_target_ns_ = 0;
  double frame_interval_s_ = 0.0;  // EMA of segment durations (for the staleness limit)
  // EMA weights: each new target's segment counts a tenth (about 10 frames of memory).
  static constexpr double kIntervalKeep = 0.9;
  static constexpr double kIntervalTake = 0.1;
  FeedbackWatchdog fb_watchdog_{};
  bool feedback_error_ = false;
  std::uint8_t grip_unavailable_ = 0;  // Grippers::unavailable() at the last tick
  bool bus_refused_ = false;           // the bus refused a power-off and its quick stop, or writes
  bool assert_fault_ = false;          // a C3_ASSERT failed (latched until a reset)
  // Refused write_setpoints in a row; this many make a bus fault (a bus that takes no
  // setpoints; an occasional refusal, e.g. a full transmit queue, is only counted).
  std::int32_t write_refusals_in_row_ = 0;
  static constexpr std::int32_t kWriteRefusalsToFault = 3;
  FaultReason last_fault_ = FaultReason::kNone;
  SupervisorResult last_sr_{};
  ControllerStatus st_{};  // RT-side working copy, published through status_
  // Slip accounting: missed releases per 10 ms bucket; the window is the newest bucket and
  // the kSlipBuckets - 1 before it (>= 1 s), with a running sum.
  static constexpr std::int64_t kSlipBucketNs = 10'000'000;
  static constexpr std::size_t kSlipBuckets = 101;
  std::array<std::int64_t, kSlipBuckets> slip_buckets_{};
  std::int64_t slip_bucket_ = 0;  // absolute index (now / kSlipBucketNs) of the newest bucket
  bool slip_bucket_set_ = false;
  std::int64_t slip_window_ = 0;  // sum over the window
  double wake_sum_ = 0.0;
  double exec_sum_ = 0.0;
  std::uint64_t timed_ticks_ = 0;
};

}  // namespace c3::rt
