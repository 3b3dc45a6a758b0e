#include "c3/rt/controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "c3/core/assert.hpp"
#include "c3/kin/cell.hpp"
#include "c3/kin/mapping.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/controller_stages.hpp"
#include "c3/rt/sizes.hpp"
#include "c3/rt/stop_profile.hpp"

namespace c3::rt {
namespace {

constexpr std::uint32_t kFatalBusFaults = ~static_cast<std::uint32_t>(hal::kFaultWarning);

bool at_rest(const JointVec& qd) noexcept {
  return std::all_of(qd.begin(), qd.end(), [](double v) { return v == 0.0; });
}

Pose3 to_pose3(const kin::Pose& p) noexcept {
  Pose3 o;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      o.r[static_cast<std::size_t>(r) * 3 + static_cast<std::size_t>(c)] = p.R(r, c);
    }
  }
  o.t = Vec3{p.t.x(), p.t.y(), p.t.z()};
  return o;
}

// The interpolator's acceleration limit defaults to a fraction of the supervisor's caps,
// so the plan is feasible and the supervisor does not clip it.
InterpolatorConfig interp_config(const ControllerConfig& c) noexcept {
  InterpolatorConfig i = c.interp;
  const JointCaps caps = derive_caps(c.safety);
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if (i.accel_limit[j] == 0.0) {
      i.accel_limit[j] = i.accel_limit_fraction * caps.a_max[j];
    }
    if (i.hold_decel[j] == 0.0) {
      i.hold_decel[j] = i.accel_limit[j];
    }
    if (i.vel_limit[j] == 0.0) {
      i.vel_limit[j] = i.vel_limit_fraction * caps.v_max[j];
    }
  }
  return i;
}

// The home poses: safe for the supervisor (soft margins, both arms at home) and each
// enabled arm's TCP within capture tolerance of its safe box, so that an arm brought home
// can engage.
ConfigError validate_home(const ControllerConfig& c) noexcept {
  constexpr std::array<std::string_view, kin::kArms> kKeys{
      params::key(kControllerParams, "home.left_deg"),
      params::key(kControllerParams, "home.right_deg")};
  const Supervisor sup(c.safety);
  const std::array<JointVec, kin::kArms> rest{};
  const PoseCheck pc = sup.pose_check(c.home.q, rest, true);
  if (!pc.ok()) {
    return ConfigError::bad(kKeys[pc.arm],
                            pc.issue == PoseIssue::kDistance
                                ? "the two home poses are nearer than safety.min_distance_m + "
                                  "safety.distance_soft_margin_m"
                                : "the home pose is not clear of the safety limits and margins "
                                  "(joint range, zones, cell box)");
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!c.arm_enabled[a]) {
      continue;
    }
    kin::Vec3 tcp = kin::fk_tcp(c.safety.model, c.home.q[a]).t;
    const kin::Vec3 before = tcp;
    (void)c.ik.mapping.safe_box[a].clamp(tcp);
    if ((tcp - before).norm() > c.ik.capture_tolerance_m) {
      return ConfigError::bad(kKeys[a],
                              "the home pose's TCP is farther than ik.capture_tolerance_m from "
                              "the arm's safe box: an arm brought home could not engage");
    }
  }
  return ConfigError::none();
}

}  // namespace

InterpolatorConfig interpolator_config(const ControllerConfig& c) noexcept {
  return interp_config(c);
}

ControllerConfig default_controller_config() noexcept {
  ControllerConfig c;
  add_default_zones(c.safety);
  // One cell model: the supervisor's mounts come from kin's cell.
  const kin::CellModel cell = kin::make_cell(c.ik.cell, c.safety.model);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    c.safety.mount[a] = to_pose3(cell.world_from_base[a]);
  }
  return c;
}

JointVec default_home_q() noexcept {
  return kin::default_teleop_home();  // one start pose for kin's safe box and the RT core
}

// The grippers' own checks, then their valves against the lamps: one output bit, one load.
// (An electric gripper has no valve: valve_bit() is -1 and the loop below passes.)
ConfigError validate_gripper(const ControllerConfig& c) {
  if (ConfigError e = c.gripper.validate(); !e.ok()) {
    return e;
  }
  if (!c.gripper.enabled) {
    return ConfigError::none();
  }
  const std::array<std::pair<const char*, std::int32_t>, 3> lamps{
      {{"safety_io.servo_lamp_bit", c.io.servo_lamp_bit},
       {"safety_io.teleop_lamp_bit", c.io.teleop_lamp_bit},
       {"safety_io.fault_lamp_bit", c.io.fault_lamp_bit}}};
  const std::array<const char*, kin::kArms> keys{"gripper.left_valve_bit",
                                                 "gripper.right_valve_bit"};
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (c.gripper.valve_bit(a) >= 0 && !c.io.enabled) {
      // A valve is an output of the cell's I/O node, which only safety_io.enabled brings up
      // (and supervises): without it the valve would be written nowhere.
      return ConfigError::bad(keys[a],
                              "the valves are outputs of the safety I/O node: set "
                              "safety_io.enabled = true, or -1 for no valve");
    }
    for (const auto& [lamp, bit] : lamps) {
      if (c.gripper.valve_bit(a) >= 0 && c.gripper.valve_bit(a) == bit) {
        return ConfigError::bad(keys[a], "bit " + std::to_string(bit) + " is already " + lamp);
      }
    }
  }
  return ConfigError::none();
}

// The jog's hold-to-run bound: from the last request to rest within kJogStopWithinS.
ConfigError validate_jog(const ControllerConfig& c) {
  SafetyConfig s = c.safety;
  s.period_s = static_cast<double>(c.period_ns) * 1e-9;
  const JointCaps caps = derive_caps(s);
  const JogLimits l = jog_limits(c.jog, caps, c.safety.model.limits);
  const double t = jog_stop_bound_s(c.jog, l, s.period_s);
  // Written so that a NaN bound (from caps another check has yet to refuse) is refused too.
  if (!(t <= kJogStopWithinS)) {
    // Extreme caps give bounds far beyond an integer of ms: those are said as such.
    const std::string took =
        std::isfinite(t) && t < 1e6
            ? std::to_string(static_cast<long long>(std::ceil(t * 1e3))) + " ms"
            : std::string("an unbounded time");
    return ConfigError::bad(params::key(kControllerParams, "jog.timeout_ms"),
                            "jog.timeout_ms plus the stop from the jog speed takes up to " + took +
                                ", over the 100 ms of hold-to-run: lower jog.timeout_ms or "
                                "jog.joint_speed_fraction (each RT tick counts: rt.period_ms)");
  }
  return ConfigError::none();
}

ConfigError ControllerConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kControllerParams, *this); !e.ok()) {
    return e;
  }
  if (!arm_enabled[0] && !arm_enabled[1]) {
    return ConfigError::bad("rt.arms", "at least one arm must be enabled");
  }
  if (!(stale_max_s >= stale_min_s)) {
    return ConfigError::bad(params::key(kControllerParams, "rt.stale_max_ms"),
                            "must be >= rt.stale_min_ms");
  }
  if (telemetry_every_ticks < 1) {
    return ConfigError::bad("ControllerConfig::telemetry_every_ticks", "must be >= 1");
  }
  if (ConfigError e = interp.validate(); !e.ok()) {
    return e;
  }
  if (ConfigError e = safety.validate(); !e.ok()) {
    return e;
  }
  if (ConfigError e = io.validate(); !e.ok()) {
    return e;
  }
  if (ConfigError e = ik.validate(); !e.ok()) {
    return e;
  }
  if (ConfigError e = validate_home(*this); !e.ok()) {
    return e;
  }
  if (ConfigError e = validate_gripper(*this); !e.ok()) {
    return e;
  }
  return validate_jog(*this);
}

Controller::Controller(const ControllerConfig& cfg, hal::ServoBus& bus) noexcept
    : cfg_(cfg),
      bus_(bus),
      dt_(static_cast<double>(cfg.period_ns) * 1e-9),
      sup_([&] {
        SafetyConfig s = cfg.safety;
        s.period_s = static_cast<double>(cfg.period_ns) * 1e-9;
        return s;
      }()),
      interp_{ArmInterpolator(interp_config(cfg)), ArmInterpolator(interp_config(cfg))},
      ik_(cfg.ik, cfg.safety.model, cfg.interp.min_segment_s, cfg.interp.max_segment_s),
      jog_step_(cfg.safety.model, cfg.ik.dls,
                jog_limits(cfg.jog, sup_.caps(), cfg.safety.model.limits)),
      io_monitor_(cfg.io),
      grip_hands_(cfg.gripper, cfg.ik.mapping.mode, cfg.ik.min_confidence),
      grippers_(cfg.gripper) {
  frame_interval_s_ = cfg.ik.nominal_segment_s;
  st_.timing.period_ns = cfg.period_ns;
}

void Controller::set_runtime_info(bool rt_scheduling, bool simulated) noexcept {
  rt_scheduling_.store(rt_scheduling, std::memory_order_relaxed);
  simulated_.store(simulated, std::memory_order_relaxed);
}

CommandTicket Controller::submit(CommandKind k, std::uint8_t arms) noexcept {
  if (k == CommandKind::kEstop) {
    // No queue, no spin flag: a full queue or a preempted producer holding the flag must
    // not delay or refuse an e-stop. The request is the newest e-stop id (a monotonic max),
    // which rt_step() reads before anything else.
    const std::uint64_t id = command_id_.fetch_add(1, std::memory_order_relaxed) + 1;
    std::uint64_t cur = estop_req_.load(std::memory_order_relaxed);
    while (cur < id && !estop_req_.compare_exchange_weak(cur, id, std::memory_order_release,
                                                         std::memory_order_relaxed)) {
    }
    return {CommandStatus::kOk, id};
  }
  // Producers are non-RT threads; a spin flag makes the SPSC ring multi-producer-safe.
  while (command_lock_.test_and_set(std::memory_order_acquire)) {
  }
  Command c;
  c.kind = k;
  c.arms = arms;
  c.id = command_id_.fetch_add(1, std::memory_order_relaxed) + 1;
  const bool ok = commands_.try_push(c);
  command_lock_.clear(std::memory_order_release);
  if (!ok) {
    return {CommandStatus::kQueueFull, 0};
  }
  return {CommandStatus::kOk, c.id};
}

std::uint64_t Controller::jog(JogRequest r) noexcept {
  if (!valid(r)) {
    return 0;
  }
  while (command_lock_.test_and_set(std::memory_order_acquire)) {
  }
  r.seq = jog_seq_.fetch_add(1, std::memory_order_relaxed) + 1;
  jog_req_[r.arm].store(r);
  command_lock_.clear(std::memory_order_release);
  return r.seq;
}

bool Controller::jog_outcome(std::uint8_t arm, std::uint64_t seq,
                             CommandOutcome& out) const noexcept {
  if (arm >= kin::kArms) {
    return false;
  }
  out = jog_ack_[arm].load();
  return out.id >= seq && seq != 0;
}

MoveRequest Controller::move_home(std::uint8_t arms) noexcept {
  RtPublished p;
  if (!published_.try_load(p)) {
    p = published_.load();
  }
  HomePlan plan;
  MoveRequest r = plan_home(arms, p, plan);
  if (r.reason != CommandReason::kNone) {
    return r;
  }
  const MoveRequest path = check_home_path(p, plan);
  if (path.reason != CommandReason::kNone) {
    return path;
  }
  // The plan and its command under one lock: the RT task finds the plan of the command it
  // takes (or a newer one, and refuses: the ids differ).
  while (command_lock_.test_and_set(std::memory_order_acquire)) {
  }
  Command c;
  c.kind = CommandKind::kMoveHome;
  c.id = command_id_.fetch_add(1, std::memory_order_relaxed) + 1;
  c.arms = arms;
  plan.id = c.id;
  home_plan_.store(plan);
  const bool ok = commands_.try_push(c);
  command_lock_.clear(std::memory_order_release);
  r.ticket =
      ok ? CommandTicket{CommandStatus::kOk, c.id} : CommandTicket{CommandStatus::kQueueFull, 0};
  return r;
}

namespace {

// The move-home takes as long as its slowest arm (the arms' moves run side by side).
double plan_duration(const HomePlan& plan) noexcept {
  double t = 0.0;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (has_arm(plan.arms, a)) {
      t = std::max(t, plan.move[a].duration());
    }
  }
  return t;
}

}  // namespace

MoveRequest Controller::plan_home(std::uint8_t arms, const RtPublished& p,
                                  HomePlan& plan) const noexcept {
  MoveRequest r;
  if (arms == 0 || (arms & ~kArmsBoth) != 0) {
    r.reason = CommandReason::kNoArm;
    return r;
  }
  if (p.state != State::kStandby) {
    r.reason = p.state == State::kFault ? CommandReason::kInFault : CommandReason::kNotStandby;
    return r;
  }
  const JointCaps& caps = sup_.caps();
  const HomeConfig& h = cfg_.home;
  JointMoveLimits lim;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    lim.v_max[j] = std::min(h.speed_fraction * cfg_.safety.model.limits.qd_max[j], caps.v_max[j]);
    lim.a_max[j] = h.accel_fraction * caps.a_max[j];
    lim.j_max[j] = lim.a_max[j] / h.jerk_time_s;
  }
  plan.arms = arms;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!has_arm(arms, a)) {
      continue;
    }
    if (!cfg_.arm_enabled[a] || !p.arm_active[a]) {
      r.reason = CommandReason::kNoArm;
      return r;
    }
    if (p.arm_moving[a]) {
      r.reason = CommandReason::kBusy;
      return r;
    }
    if (plan.move[a].plan(p.q_cmd[a], h.q[a], lim) != MovePlanError::kNone) {
      r.reason = CommandReason::kInvalid;
      return r;
    }
  }
  r.duration_s = plan_duration(plan);
  return r;
}

MoveRequest Controller::check_home_path(const RtPublished& p, const HomePlan& plan) const noexcept {
  MoveRequest r;
  double travel = 0.0;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (has_arm(plan.arms, a)) {
      for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
        travel = std::max(travel, std::fabs(plan.move[a].goal()[j] - plan.move[a].from()[j]));
      }
    }
  }
  // The path in time: the arms' moves are sampled at the same instants, so their
  // distance is checked as it will be.
  const int n =
      std::clamp(static_cast<int>(std::ceil(travel / kHomeCheckStep)), 1, kHomeCheckMaxPoses);
  const double duration = plan_duration(plan);
  bool clear = false;  // soft margins apply from the first pose clear of them on
  for (int i = 0; i <= n; ++i) {
    const double f = static_cast<double>(i) / n;
    std::array<JointVec, kin::kArms> q = p.q_cmd;
    std::array<JointVec, kin::kArms> qd{};
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      if (has_arm(plan.arms, a)) {
        plan.move[a].sample(f * duration, q[a], qd[a]);
      }
    }
    PoseCheck pc = sup_.pose_check(q, qd, false);
    if (pc.ok()) {
      const PoseCheck soft = sup_.pose_check(q, qd, true);
      if (soft.ok()) {
        clear = true;
      } else if (clear || i == n) {
        pc = soft;
      }
    }
    if (!pc.ok()) {
      r.reason = CommandReason::kPathBlocked;
      r.blocked = pc;
      r.blocked_at = f;
      return r;
    }
  }
  r.duration_s = duration;
  return r;
}

bool Controller::outcome(std::uint64_t id, CommandOutcome& out) const noexcept {
  if (id == 0) {
    return false;
  }
  const CommandOutcome o = outcomes_[id % kOutcomesKept].load();
  if (o.id != id) {
    return false;
  }
  out = o;
  return true;
}

void Controller::emit(std::int64_t now_ns, EventKind k, std::uint8_t arm, double value,
                      double limit) noexcept {
  Event e;
  e.tick = tick_;
  e.t_ns = now_ns;
  e.kind = k;
  e.arm = arm;
  e.value = value;
  e.limit = limit;
  rt_events_.emit(e);
}

bool Controller::bus_fatal() const noexcept {
  if ((fb_.faults & kFatalBusFaults) != 0U) {
    return true;
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (cfg_.arm_enabled[a] && fb_.power[a] == hal::PowerState::kFault) {
      return true;
    }
  }
  return false;
}

void Controller::record_outcome(const Command& c, CommandReason why, std::int64_t now_ns) noexcept {
  CommandOutcome o;
  o.id = c.id;
  o.kind = c.kind;
  o.reason = why;
  o.state = state_;
  o.tick = tick_;
  o.t_ns = now_ns;
  outcomes_[c.id % kOutcomesKept].store(o);
  if (c.kind == CommandKind::kEstop) {
    estop_ack_.store(o);
  }
  status_dirty_ = true;
  if (why == CommandReason::kNone) {
    ++st_.commands_accepted;
    emit(now_ns, EventKind::kCommand, kBothArms, static_cast<double>(c.kind),
         static_cast<double>(c.id));
  } else {
    ++st_.commands_refused;
    emit(now_ns, EventKind::kCommandRefused, kBothArms, static_cast<double>(c.kind),
         static_cast<double>(c.id));
  }
}

void Controller::take_estop(std::int64_t now_ns) noexcept {
  const std::uint64_t e = estop_req_.load(std::memory_order_acquire);
  if (e == estop_taken_id_) {
    return;
  }
  // Latched here; the state machine enters Fault later in this same tick.
  estop_taken_id_ = e;
  estop_latched_ = true;
  Command c;
  c.kind = CommandKind::kEstop;
  c.id = e;
  record_outcome(c, CommandReason::kNone, now_ns);
}

void Controller::take_safety_io(std::int64_t now_ns) noexcept {
  const SafetyIoView was = io_;
  io_ = io_monitor_.update(fb_.io, now_ns);
  auto change = [&](bool before, bool now, SafetyInputChange on, SafetyInputChange off) {
    if (before != now) {
      status_dirty_ = true;
      emit(now_ns, EventKind::kSafetyInput, kBothArms, static_cast<double>(now ? on : off));
    }
  };
  change(was.lost, io_.lost, SafetyInputChange::kNodeLost, SafetyInputChange::kNodeBack);
  change(was.estop, io_.estop, SafetyInputChange::kEstopPressed, SafetyInputChange::kEstopReleased);
  change(was.discrepancy, io_.discrepancy, SafetyInputChange::kDiscrepancy,
         SafetyInputChange::kDiscrepancyCleared);
  change(was.enabled, io_.enabled, SafetyInputChange::kEnableHeld,
         SafetyInputChange::kEnableReleased);
  change(was.door_closed, io_.door_closed, SafetyInputChange::kDoorClosed,
         SafetyInputChange::kDoorOpened);
  if (!io_.reset_edge) {
    return;
  }
  // The button is a reset command without an id (0): the same verdict, in the event's
  // limit; an accepted one also counts and logs as a command.
  Command c;
  c.kind = CommandKind::kReset;
  c.id = estop_taken_id_;  // never older than an e-stop taken: only the state and inputs decide
  const CommandReason why = decide(c, now_ns);
  emit(now_ns, EventKind::kSafetyInput, kBothArms,
       static_cast<double>(SafetyInputChange::kResetPressed), static_cast<double>(why));
  if (why == CommandReason::kNone) {
    ++st_.commands_accepted;
    emit(now_ns, EventKind::kCommand, kBothArms, static_cast<double>(CommandKind::kReset), 0.0);
  }
}

namespace {

CommandReason servo_on_verdict(std::uint8_t arms, const CommandContext& ctx) noexcept {
  if ((arms & ctx.enabled) == 0U) {
    return CommandReason::kNoArm;
  }
  switch (ctx.state) {
    case State::kFault: return CommandReason::kInFault;
    case State::kServoOff:
      return ctx.servo_on_pending ? CommandReason::kAlreadyRequested : CommandReason::kNone;
    case State::kStopping: return CommandReason::kNotServoOff;
    case State::kStandby:
    case State::kTeleop:
      return (arms & ctx.enabled & ~ctx.servo) == 0U ? CommandReason::kAlreadyOn
                                                     : CommandReason::kNone;
  }
  return CommandReason::kInvalid;
}

CommandReason servo_off_verdict(std::uint8_t arms, const CommandContext& ctx) noexcept {
  if ((arms & ctx.enabled) == 0U) {
    return CommandReason::kNoArm;
  }
  const bool some = (arms & ctx.servo) != 0U;
  if (is_powered_state(ctx.state) || (ctx.state == State::kServoOff && ctx.servo_on_pending)) {
    return some ? CommandReason::kNone : CommandReason::kAlreadyOff;
  }
  return ctx.state == State::kFault ? CommandReason::kInFault : CommandReason::kAlreadyOff;
}

}  // namespace

CommandReason jog_verdict(State s, bool arm_active, bool arm_busy,
                          CommandReason motion_block) noexcept {
  if (s == State::kFault) {
    return CommandReason::kInFault;
  }
  if (s != State::kStandby) {
    return CommandReason::kNotStandby;
  }
  if (!arm_active) {
    return CommandReason::kNoArm;
  }
  if (arm_busy) {
    return CommandReason::kBusy;
  }
  return motion_block;
}

CommandReason grip_verdict(std::uint8_t arms, const CommandContext& ctx) noexcept {
  if (!ctx.gripper) {
    return CommandReason::kNoGripper;
  }
  if (ctx.state == State::kFault) {
    return CommandReason::kInFault;
  }
  if (!is_powered_state(ctx.state)) {
    return CommandReason::kNotPowered;  // ServoOff: nothing in the cell is supervised
  }
  if ((arms & ctx.enabled & ctx.servo) == 0U) {
    return CommandReason::kNoArm;
  }
  if ((arms & ctx.enabled & ctx.grip_unavailable) != 0U) {
    return CommandReason::kGripperUnavailable;  // its drive would not take the set-point
  }
  return ctx.motion_block;  // a gripper's jaws are motion: the guards hold them too
}

CommandReason motion_block(const SafetyIoView& io) noexcept {
  if (!io.enabled) {
    return CommandReason::kNotEnabled;
  }
  return io.door_closed ? CommandReason::kNone : CommandReason::kDoorOpen;
}

CommandReason command_verdict(const Command& c, const CommandContext& ctx) noexcept {
  switch (c.kind) {
    case CommandKind::kServoOn: return servo_on_verdict(c.arms, ctx);
    case CommandKind::kServoOff: return servo_off_verdict(c.arms, ctx);
    case CommandKind::kEstop: return CommandReason::kNone;
    case CommandKind::kReset:
      if (ctx.state != State::kFault) {
        return CommandReason::kNotInFault;
      }
      // The operator pressed e-stop after asking for this reset: the reset must not undo
      // it (the e-stop was taken first in this tick, ahead of the queue).
      if (c.id < ctx.estop_taken_id) {
        return CommandReason::kEstopNewer;
      }
      return ctx.io_healthy ? CommandReason::kNone : CommandReason::kInputsUnhealthy;
    case CommandKind::kInjectFault: return CommandReason::kNone;
    case CommandKind::kMoveHome:
      if (ctx.state == State::kFault) {
        return CommandReason::kInFault;
      }
      return ctx.state == State::kStandby ? ctx.motion_block : CommandReason::kNotStandby;
    case CommandKind::kGripOpen:
    case CommandKind::kGripClose: return grip_verdict(c.arms, ctx);
    case CommandKind::kJog:  // never queued: Controller::jog() has a slot of its own
    case CommandKind::kNone: break;
  }
  return CommandReason::kInvalid;
}

namespace {

// kArm*Bit of the arms set in `on`.
std::uint8_t arm_mask(const std::array<bool, kin::kArms>& on) noexcept {
  return static_cast<std::uint8_t>((on[0] ? kArmLeftBit : 0U) | (on[1] ? kArmRightBit : 0U));
}
}  // namespace

CommandReason Controller::decide(const Command& c, std::int64_t now_ns) noexcept {
  const std::uint8_t enabled = arm_mask(cfg_.arm_enabled);
  const CommandReason v = command_verdict(
      c, {state_, servo_on_req_, estop_taken_id_, enabled, servo_mask(), io_.healthy(),
          motion_block(io_), grippers_.enabled(), grippers_.unavailable()});
  if (v != CommandReason::kNone) {
    return v;
  }
  const auto arms = static_cast<std::uint8_t>(c.arms & enabled);
  switch (c.kind) {
    case CommandKind::kServoOn:
      return state_ == State::kServoOff ? start_servo_on(arms, now_ns) : join_arms(arms, now_ns);
    case CommandKind::kServoOff: return start_servo_off(arms, now_ns);
    case CommandKind::kEstop:
      // Not queued any more (submit() raises estop_req_); kept for a Command pushed by hand.
      estop_latched_ = true;
      return CommandReason::kNone;
    case CommandKind::kReset: return start_reset(now_ns);
    case CommandKind::kInjectFault: inject_fault_ = true; return CommandReason::kNone;
    case CommandKind::kMoveHome: return start_home(c, now_ns);
    case CommandKind::kGripOpen:
    case CommandKind::kGripClose:
      start_grip(static_cast<std::uint8_t>(arms & servo_mask()), c.kind == CommandKind::kGripClose,
                 now_ns);
      return CommandReason::kNone;
    case CommandKind::kJog:
    case CommandKind::kNone: break;
  }
  return CommandReason::kInvalid;
}

CommandReason Controller::start_home(const Command& c, std::int64_t now_ns) noexcept {
  const HomePlan plan = home_plan_.load();
  if (plan.id != c.id || plan.arms != c.arms) {
    return CommandReason::kInvalid;  // not planned by move_home(), or superseded
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!has_arm(c.arms, a)) {
      continue;
    }
    if (!cfg_.arm_enabled[a] || !sup_.cmd(a).active) {
      return CommandReason::kNoArm;
    }
    if (homing_[a] || mode_[a] != ArmMode::kHold) {
      return CommandReason::kBusy;
    }
    // Planned from the pose the RT task published; Standby holds it exactly.
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      if (sup_.cmd(a).q[j] != plan.move[a].from()[j] || sup_.cmd(a).qd[j] != 0.0) {
        return CommandReason::kMoved;
      }
    }
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (has_arm(c.arms, a)) {
      home_move_[a] = plan.move[a];
      // Anchored one period back, like a segment: this tick's sample is the first step.
      home_t0_ns_[a] = now_ns - cfg_.period_ns;
      mode_[a] = ArmMode::kMove;
      homing_[a] = true;
    }
  }
  status_dirty_ = true;
  return CommandReason::kNone;
}

void Controller::check_home(std::int64_t now_ns) noexcept {
  HomeAbort why{};
  if (state_ != State::kStandby) {
    why = HomeAbort::kStateLeft;
  } else if (servo_off_req_) {
    why = HomeAbort::kServoOff;
  } else if (last_sr_.stop_request) {
    why = HomeAbort::kStopRequest;
  } else if (!io_.permits_motion()) {
    why = HomeAbort::kGuard;
  } else {
    return;
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (mode_[a] == ArmMode::kMove) {
      mode_[a] = ArmMode::kStop;
      ++st_.homes_aborted;
      status_dirty_ = true;
      emit(now_ns, EventKind::kHomeAborted, static_cast<std::uint8_t>(a), static_cast<double>(why));
    }
  }
}

void Controller::sample_home(std::size_t a, std::int64_t now_ns, JointVec& want) noexcept {
  const double t = static_cast<double>(now_ns - home_t0_ns_[a]) * 1e-9;
  JointVec qd{};
  home_move_[a].sample(t, want, qd);
  if (t >= home_move_[a].duration()) {
    mode_[a] = ArmMode::kHold;
    homing_[a] = false;
    jogging_[a] = false;
    interp_[a].reset(want);
    ++st_.homes_done;
    status_dirty_ = true;
    emit(now_ns, EventKind::kHomeDone, static_cast<std::uint8_t>(a), home_move_[a].duration());
  }
}

void Controller::take_jog_request(std::size_t a, const JogRequest& r,
                                  std::int64_t now_ns) noexcept {
  jog_seen_[a] = r.seq;
  const bool active = cfg_.arm_enabled[a] && sup_.cmd(a).active;
  const bool busy =
      homing_[a] || leaving_[a] || servo_off_req_ || (mode_[a] != ArmMode::kHold && !jogging_[a]);
  const CommandReason why = jog_verdict(state_, active, busy, motion_block(io_));
  CommandOutcome o;
  o.id = r.seq;
  o.kind = CommandKind::kJog;
  o.reason = why;
  o.state = state_;
  o.tick = tick_;
  o.t_ns = now_ns;
  jog_ack_[a].store(o);
  if (why != CommandReason::kNone) {
    return;
  }
  jog_[a] = r;
  jog_deadline_ns_[a] = now_ns + static_cast<std::int64_t>(cfg_.jog.timeout_s * 1e9);
  jog_releasing_[a] = false;  // a request during the release ramp resumes the jog
  if (mode_[a] != ArmMode::kJog) {
    // From rest, or from the stop of a previous jog: the ramp starts at the commanded state.
    mode_[a] = ArmMode::kJog;
    jogging_[a] = true;
    ++st_.jogs;
    status_dirty_ = true;
    emit(now_ns, EventKind::kJogStarted, static_cast<std::uint8_t>(a),
         static_cast<double>(r.frame));
  }
}

void Controller::check_jog(std::int64_t now_ns) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    JogRequest r;
    // A request being written right now is taken at the next tick (100 us later).
    if (jog_req_[a].try_load(r) && r.seq != 0 && r.seq != jog_seen_[a]) {
      take_jog_request(a, r, now_ns);
    }
    if (mode_[a] != ArmMode::kJog) {
      continue;
    }
    JogEnd why{};
    if (state_ != State::kStandby) {
      why = JogEnd::kStateLeft;
    } else if (servo_off_req_ || leaving_[a]) {
      why = JogEnd::kServoOff;
    } else if (last_sr_.stop_request) {
      why = JogEnd::kStopRequest;
    } else if (!io_.permits_motion()) {
      why = JogEnd::kGuard;
    } else if (!jog_releasing_[a] && now_ns > jog_deadline_ns_[a]) {
      why = JogEnd::kReleased;
    } else {
      continue;
    }
    // Released: the jog's own ramp brings every joint to rest together, so a Cartesian jog
    // ends on its line. Otherwise (also during that ramp) the Stopping profile, as for any
    // controlled stop. jogging_ stays set until the arm is at rest.
    if (why == JogEnd::kReleased) {
      jog_releasing_[a] = true;
    } else {
      mode_[a] = ArmMode::kStop;
      jog_releasing_[a] = false;
    }
    status_dirty_ = true;
    emit(now_ns, EventKind::kJogStopped, static_cast<std::uint8_t>(a), static_cast<double>(why));
  }
}

void Controller::sample_jog(std::size_t a, JointVec& want) noexcept {
  const ArmCmd& c = sup_.cmd(a);
  const JointVec qd_des = jog_releasing_[a] ? JointVec{} : jog_step_.desired(jog_[a], c.q);
  JointVec qd{};
  jog_step_.advance(c.q, c.qd, qd_des, dt_, want, qd);
  if (jog_releasing_[a] && at_rest(qd)) {
    mode_[a] = ArmMode::kHold;
    jogging_[a] = false;
    jog_releasing_[a] = false;
    interp_[a].reset(want);
    status_dirty_ = true;
  }
}

ArmActivity Controller::activity(std::size_t a) const noexcept {
  if (!servo_[a]) {
    return ArmActivity::kOff;
  }
  if (!sup_.cmd(a).active) {
    return ArmActivity::kPoweringUp;
  }
  if (leaving_[a]) {
    return ArmActivity::kLeaving;
  }
  switch (mode_[a]) {
    case ArmMode::kHold: return ArmActivity::kHolding;
    case ArmMode::kFollow: return ArmActivity::kFollowing;
    case ArmMode::kMove: return ArmActivity::kHoming;
    case ArmMode::kJog: return ArmActivity::kJogging;
    case ArmMode::kStop: return jogging_[a] ? ArmActivity::kJogging : ArmActivity::kStopping;
  }
  return ArmActivity::kHolding;
}

void Controller::clear_servo_set() noexcept {
  servo_.fill(false);
  joining_.fill(false);
  leaving_.fill(false);
}

std::uint8_t Controller::servo_mask() const noexcept {
  return arm_mask(servo_);
}

CommandReason Controller::join_arms(std::uint8_t arms, std::int64_t now_ns) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!has_arm(arms, a) || servo_[a]) {
      continue;
    }
    const hal::BusStatus st = bus_.request_power(static_cast<kin::Arm>(a), true);
    if (st != hal::BusStatus::kOk) {
      note_bus_refusal(BusOp::kPowerOn, a, st, now_ns);
      power_off(a, now_ns);
      return CommandReason::kBusRefused;
    }
    servo_[a] = true;
    joining_[a] = true;
    join_req_ns_[a] = now_ns;
  }
  status_dirty_ = true;
  return CommandReason::kNone;
}

CommandReason Controller::start_servo_off(std::uint8_t arms, std::int64_t now_ns) noexcept {
  const auto staying = static_cast<std::uint8_t>(servo_mask() & ~arms);
  if (state_ == State::kServoOff) {
    // Still powering up: cancel it for these arms.
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      if (has_arm(arms, a) && servo_[a]) {
        servo_[a] = false;
        power_off(a, now_ns);
      }
    }
    servo_on_req_ = servo_on_req_ && staying != 0U;
    return CommandReason::kNone;
  }
  if (staying == 0U) {
    servo_off_req_ = true;  // the whole session: controlled stop, then every arm off
    return CommandReason::kNone;
  }
  // Some arms leave, the others go on: each leaving arm stops, then powers off
  // (run_arm_power); one still powering up is switched off at once.
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!has_arm(arms, a) || !servo_[a]) {
      continue;
    }
    if (joining_[a]) {
      joining_[a] = false;
      servo_[a] = false;
      power_off(a, now_ns);
      continue;
    }
    if (mode_[a] == ArmMode::kMove) {
      ++st_.homes_aborted;
      emit(now_ns, EventKind::kHomeAborted, static_cast<std::uint8_t>(a),
           static_cast<double>(HomeAbort::kServoOff));
    }
    leaving_[a] = true;
    arm_stop(a);
  }
  status_dirty_ = true;
  return CommandReason::kNone;
}

void Controller::run_arm_power(std::int64_t now_ns) noexcept {
  if (!is_powered_state(state_)) {
    return;
  }
  const auto timeout_ns = static_cast<std::int64_t>(cfg_.power_timeout_s * 1e9);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (joining_[a] && fb_.power[a] == hal::PowerState::kOn) {
      joining_[a] = false;
      status_dirty_ = true;
      const FaultReason f = sup_.reset_arm(a, measured_q(a), true);
      if (f != FaultReason::kNone) {
        enter(State::kFault, f, now_ns);
        return;
      }
      interp_[a].reset(sup_.cmd(a).q);
      mode_[a] = ArmMode::kHold;
    } else if (joining_[a] && now_ns - join_req_ns_[a] > timeout_ns) {
      joining_[a] = false;
      servo_[a] = false;
      ++st_.commands_refused;
      emit(now_ns, EventKind::kCommandRefused, static_cast<std::uint8_t>(a),
           static_cast<double>(CommandKind::kServoOn));
      power_off(a, now_ns);
    }
    const bool left = leaving_[a] && mode_[a] == ArmMode::kHold && at_rest(sup_.cmd(a).qd);
    if (left) {
      leaving_[a] = false;
      servo_[a] = false;
      homing_[a] = false;
      jogging_[a] = false;
      status_dirty_ = true;
      power_off(a, now_ns);
    }
    if (left || !sup_.cmd(a).active) {
      sup_.deactivate_arm(a, measured_q(a));  // follows its drives, for the distance check
    }
  }
}

CommandReason Controller::start_servo_on(std::uint8_t arms, std::int64_t now_ns) noexcept {
  servo_on_req_ = true;
  power_req_ns_ = now_ns;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    servo_[a] = has_arm(arms, a);
  }
  bool refused = false;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (servo_[a]) {
      const hal::BusStatus st = bus_.request_power(static_cast<kin::Arm>(a), true);
      if (st != hal::BusStatus::kOk) {
        refused = true;
        note_bus_refusal(BusOp::kPowerOn, a, st, now_ns);
      }
    }
  }
  if (!refused) {
    return CommandReason::kNone;
  }
  // Half a servo-on is no servo-on: switch off what may have started, refuse the command
  // at once (instead of waiting for the power timeout).
  servo_on_req_ = false;
  servo_.fill(false);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    power_off(a, now_ns);
  }
  return CommandReason::kBusRefused;
}

CommandReason Controller::start_reset(std::int64_t now_ns) noexcept {
  // The bus first: a bus that cannot clear its faults refuses the reset, and Fault stands
  // with every latch as it was.
  const hal::BusStatus st = bus_.fault_reset();
  if (st != hal::BusStatus::kOk) {
    note_bus_refusal(BusOp::kFaultReset, kBothArms, st, now_ns);
    return CommandReason::kBusRefused;
  }
  reset_req_ = true;
  reset_req_ns_ = now_ns;
  estop_latched_ = false;
  inject_fault_ = false;
  feedback_error_ = false;
  bus_refused_ = false;
  assert_fault_ = false;
  return CommandReason::kNone;
}

void Controller::note_bus_refusal(BusOp op, std::size_t arm, hal::BusStatus st,
                                  std::int64_t now_ns) noexcept {
  BusRefusals& r = st_.bus_refusals;
  switch (op) {
    case BusOp::kWrite: ++r.write; break;
    case BusOp::kPowerOn: ++r.power_on; break;
    case BusOp::kPowerOff: ++r.power_off; break;
    case BusOp::kQuickStop: ++r.quick_stop; break;
    case BusOp::kFaultReset: ++r.fault_reset; break;
  }
  status_dirty_ = true;
  emit(now_ns, EventKind::kBusRefused, static_cast<std::uint8_t>(arm), static_cast<double>(op),
       static_cast<double>(st));
}

void Controller::power_off(std::size_t a, std::int64_t now_ns) noexcept {
  const auto arm = static_cast<kin::Arm>(a);
  const hal::BusStatus st = bus_.request_power(arm, false);
  if (st == hal::BusStatus::kOk) {
    return;
  }
  // A bus that refuses the normal disable gets the quick stop (stop, then power off); one
  // that refuses both leaves the arm's power unknown: that is a bus fault (next tick).
  note_bus_refusal(BusOp::kPowerOff, a, st, now_ns);
  const hal::BusStatus qs = bus_.quick_stop(arm);
  if (qs != hal::BusStatus::kOk) {
    note_bus_refusal(BusOp::kQuickStop, a, qs, now_ns);
    bus_refused_ = true;
  }
}

void Controller::handle_commands(std::int64_t now_ns) noexcept {
  Command c;
  while (commands_.try_pop(c)) {
    record_outcome(c, decide(c, now_ns), now_ns);
  }
}

void Controller::account_timing(const TickTiming& t, std::int64_t now_ns) noexcept {
  TimingStats& ts = st_.timing;
  ts.wake_last_ns = t.wake_latency_ns;
  ts.exec_last_ns = t.prev_exec_ns;
  ts.wake_max_ns = std::max(ts.wake_max_ns, t.wake_latency_ns);
  ts.exec_max_ns = std::max(ts.exec_max_ns, t.prev_exec_ns);
  ++timed_ticks_;
  wake_sum_ += static_cast<double>(t.wake_latency_ns);
  exec_sum_ += static_cast<double>(t.prev_exec_ns);
  ts.wake_mean_ns = wake_sum_ / static_cast<double>(timed_ticks_);
  ts.exec_mean_ns = exec_sum_ / static_cast<double>(timed_ticks_);
  // Per-second window: retire the buckets that fell out of it (at most all of them: a
  // bounded loop however far time jumped), so the count also decays without slips.
  const std::int64_t b =
      now_ns >= 0 ? now_ns / kSlipBucketNs : -((-now_ns + kSlipBucketNs - 1) / kSlipBucketNs);
  if (!slip_bucket_set_) {
    slip_bucket_ = b;
    slip_bucket_set_ = true;
  }
  constexpr auto kBuckets = static_cast<std::int64_t>(kSlipBuckets);
  auto slot = [](std::int64_t i) noexcept {
    return static_cast<std::size_t>(((i % kBuckets) + kBuckets) % kBuckets);
  };
  if (b > slip_bucket_) {
    const std::int64_t steps = std::min(b - slip_bucket_, kBuckets);
    for (std::int64_t i = 1; i <= steps; ++i) {
      std::int64_t& c = slip_buckets_[slot(slip_bucket_ + i)];
      slip_window_ -= c;
      c = 0;
    }
    slip_bucket_ = b;
  }
  // A slip counts the releases it missed: a stall of N periods is N, not one late wake-up.
  const std::int64_t missed =
      t.slipped ? std::clamp<std::int64_t>(t.missed_releases, 1, INT32_MAX) : 0;
  if (missed == 0) {
    ts.consecutive_slips = 0;
  } else {
    ++ts.slips;
    ts.missed_releases += static_cast<std::uint64_t>(missed);
    ts.consecutive_slips =
        static_cast<std::int32_t>(std::min<std::int64_t>(ts.consecutive_slips + missed, INT32_MAX));
    slip_buckets_[slot(slip_bucket_)] += missed;
    slip_window_ += missed;
    emit(now_ns, EventKind::kSlip, kBothArms, static_cast<double>(t.late_ns),
         static_cast<double>(missed));
  }
  ts.slips_last_second = static_cast<std::int32_t>(std::min<std::int64_t>(slip_window_, INT32_MAX));
}

void Controller::arm_stop(std::size_t a) noexcept {
  if (mode_[a] != ArmMode::kHold) {
    mode_[a] = ArmMode::kStop;
  }
}

void Controller::enter(State next, FaultReason why, std::int64_t now_ns) noexcept {
  const State prev = state_;
  state_ = next;
  emit(now_ns, EventKind::kStateChange, kBothArms, static_cast<double>(next),
       static_cast<double>(prev));
  switch (next) {
    case State::kServoOff: enter_servo_off(now_ns); break;
    case State::kStandby: enter_standby(prev, now_ns); break;
    case State::kTeleop: segment_pending_ = true; break;
    case State::kStopping:
      for (std::size_t a = 0; a < kin::kArms; ++a) {
        arm_stop(a);
      }
      break;
    case State::kFault: enter_fault(why, now_ns); break;
  }
}

void Controller::enter_servo_off(std::int64_t now_ns) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    power_off(a, now_ns);
    sup_.deactivate_arm(a, sup_.cmd(a).q);
    mode_[a] = ArmMode::kHold;
    homing_[a] = false;
    jogging_[a] = false;
  }
  clear_servo_set();
  servo_on_req_ = false;
  servo_off_req_ = false;
  reset_req_ = false;
}

void Controller::enter_standby(State prev, std::int64_t now_ns) noexcept {
  if (prev == State::kServoOff) {
    std::array<JointVec, kin::kArms> q{};
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      q[a] = measured_q(a);
    }
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      const FaultReason f = sup_.reset_arm(a, q[a], servo_[a]);
      if (f != FaultReason::kNone) {
        enter(State::kFault, f, now_ns);
        return;
      }
    }
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    interp_[a].reset(sup_.cmd(a).q);
    mode_[a] = ArmMode::kHold;
    homing_[a] = false;
    jogging_[a] = false;
  }
  ++epoch_;
  have_target_ = false;
  engaged_ = false;
  servo_on_req_ = false;
}

void Controller::enter_fault(FaultReason why, std::int64_t now_ns) noexcept {
  const bool estop = why == FaultReason::kEstop || why == FaultReason::kEstopInput ||
                     why == FaultReason::kEstopDiscrepancy;
  const bool cat0 = estop && cfg_.estop_category == 0;  // rt.estop_category
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    // Quick stop is the whole reaction (stop on the drives' ramp, then power off:
    // servo_bus.hpp); a servo off after it would be a normal disable on a bus that did
    // not keep the contract. Only if the bus refuses the quick stop, switch off; if it
    // refuses that too, nothing is left to ask it: the refusals are counted, evented and
    // in the status, and Fault stands (docs/safety.md).
    const auto arm = static_cast<kin::Arm>(a);
    // Category 0 removes power at once; a bus that refuses it gets the quick stop (some
    // stop is better than none).
    const bool off_now = cat0 && bus_.disable_now(arm) == hal::BusStatus::kOk;
    const hal::BusStatus qs = off_now ? hal::BusStatus::kOk : bus_.quick_stop(arm);
    if (qs != hal::BusStatus::kOk) {
      note_bus_refusal(BusOp::kQuickStop, a, qs, now_ns);
      const hal::BusStatus off = bus_.request_power(arm, false);
      if (off != hal::BusStatus::kOk) {
        note_bus_refusal(BusOp::kPowerOff, a, off, now_ns);
      }
    }
    sup_.deactivate_arm(a, sup_.cmd(a).q);
    mode_[a] = ArmMode::kHold;
    homing_[a] = false;
    jogging_[a] = false;
  }
  last_fault_ = why;
  FaultRecord r;
  r.tick = tick_;
  r.t_ns = now_ns;
  r.reason = why;
  r.bus_faults = fb_.faults;
  st_.faults[st_.faults_count % rt::kStatusFaultsKept] = r;
  ++st_.faults_count;
  st_.last_fault = why;
  clear_servo_set();
  servo_on_req_ = false;
  servo_off_req_ = false;
  reset_req_ = false;
  emit(now_ns, EventKind::kFault, kBothArms, static_cast<double>(why),
       static_cast<double>(fb_.faults));
}

JointVec Controller::measured_q(std::size_t a) const noexcept {
  JointVec q{};
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    q[j] = fb_.q_rad[kin::joint_index(static_cast<kin::Arm>(a), j)];
  }
  return q;
}

void Controller::start_grip(std::uint8_t arms, bool close, std::int64_t now_ns) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (has_arm(arms, a) && grippers_.command(a, close)) {
      note_grip(a, now_ns);
    }
  }
}

void Controller::take_hand_grips(std::int64_t now_ns) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (state_ != State::kTeleop || mode_[a] != ArmMode::kFollow || leaving_[a]) {
      grippers_.not_following(a);
    } else if (grippers_.follow_hand(a, last_target_.arm[a].grip)) {
      note_grip(a, now_ns);
    }
  }
}

void Controller::note_grip(std::size_t a, std::int64_t now_ns) noexcept {
  const GripperView& g = grippers_.view(a);
  status_dirty_ = true;
  emit(now_ns, EventKind::kGrip, static_cast<std::uint8_t>(a), g.closed ? 1.0 : 0.0,
       static_cast<double>(g.source));
}

void Controller::take_targets(std::int64_t now_ns) noexcept {
  JointTarget t;
  if (targets_.pop_latest(t) == 0) {
    return;
  }
  if (t.epoch != epoch_) {
    ++st_.targets_wrong_epoch;
    return;
  }
  ++st_.targets_taken;
  last_target_ = t;
  have_target_ = true;
  last_target_ns_ = now_ns;
  frame_interval_s_ = kIntervalKeep * frame_interval_s_ + kIntervalTake * t.segment_s;
  if (state_ == State::kTeleop) {
    segment_pending_ = true;
  }
}

void Controller::produce_wants(std::int64_t now_ns,
                               std::array<JointVec, kin::kArms>& want) noexcept {
  if (state_ == State::kTeleop && segment_pending_) {
    segment_pending_ = false;
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      if (!sup_.cmd(a).active || leaving_[a]) {
        continue;  // a leaving arm stops, whatever its hand does
      }
      const ArmTarget& at = last_target_.arm[a];
      if (at.valid) {
        // The segment starts from the last commanded state, which belongs to the previous
        // tick: anchoring it there makes this tick's sample advance by qd * dt instead of
        // repeating the last position (a one-tick velocity dip, i.e. an acceleration spike
        // the supervisor would clip at every new frame).
        interp_[a].start_segment(now_ns - cfg_.period_ns, sup_.cmd(a).q, sup_.cmd(a).qd,
                                 sup_.accel(a), at.q, at.qd, last_target_.segment_s);
        mode_[a] = ArmMode::kFollow;
      } else if (mode_[a] == ArmMode::kFollow) {
        ++st_.hand_lost_events;
        emit(now_ns, EventKind::kHandLost, static_cast<std::uint8_t>(a), 0.0);
        arm_stop(a);
      }
    }
  }
  const JointCaps& caps = sup_.caps();
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const ArmCmd& c = sup_.cmd(a);
    if (!c.active) {
      want[a] = c.q;
      continue;
    }
    switch (mode_[a]) {
      case ArmMode::kHold: want[a] = c.q; break;
      case ArmMode::kMove: sample_home(a, now_ns, want[a]); break;
      case ArmMode::kJog: sample_jog(a, want[a]); break;
      case ArmMode::kFollow: {
        JointVec qd{};
        interp_[a].sample(now_ns, want[a], qd);
        break;
      }
      case ArmMode::kStop: {
        bool rest = true;
        for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
          const StopJoint s = stop_step(StopJoint{c.q[j], c.qd[j], sup_.accel(a)[j]},
                                        caps.a_stop[j], caps.jerk_stop[j], dt_);
          want[a][j] = s.q;
          rest = rest && s.v == 0.0;
        }
        if (rest) {
          mode_[a] = ArmMode::kHold;
          homing_[a] = false;
          jogging_[a] = false;
          interp_[a].reset(want[a]);
        }
        break;
      }
    }
  }
}

void Controller::publish(std::int64_t now_ns, const SupervisorResult& sr,
                         const std::array<JointVec, kin::kArms>& want) noexcept {
  RtPublished p;
  p.tick = tick_;
  p.t_ns = now_ns;
  p.state = state_;
  p.epoch = epoch_;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    p.q_cmd[a] = sup_.cmd(a).q;
    p.arm_following[a] = mode_[a] == ArmMode::kFollow;
    p.arm_moving[a] = homing_[a] || jogging_[a];
    p.arm_active[a] = sup_.cmd(a).active && !leaving_[a];  // a leaving arm disengages
  }
  published_.store(p);

  if (tick_ % static_cast<std::int64_t>(cfg_.telemetry_every_ticks) == 0) {
    RtTelemetry t;
    t.tick = tick_;
    t.t_ns = now_ns;
    t.state = state_;
    t.sup_flags = sr.flags;
    t.min_distance = sr.min_distance;
    t.target_seq = last_target_.seq;
    t.exec_ns = static_cast<std::int32_t>(st_.timing.exec_last_ns);
    t.wake_latency_ns = static_cast<std::int32_t>(st_.timing.wake_last_ns);
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      t.interp_phase[a] = static_cast<std::uint8_t>(interp_[a].phase());
      const GripperView& g = grippers_.view(a);
      t.grip_closed[a] = g.closed;
      t.grip_measured[a] =
          g.measured.present ? static_cast<float>(g.measured.closed_fraction) : -1.0F;
      t.q_want[a] = want[a];
      t.q_cmd[a] = sup_.cmd(a).q;
      t.qd_cmd[a] = sup_.cmd(a).qd;
      for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
        t.q_act[a][j] = fb_.q_rad[kin::joint_index(static_cast<kin::Arm>(a), j)];
      }
    }
    (void)rt_tel_.try_push(t);  // a full ring counts the drop (rt_telemetry_dropped)
  }

  if (tick_ % cfg_.status_every_ticks == 0 || st_.state != state_ || status_dirty_) {
    status_dirty_ = false;
    st_.tick = tick_;
    st_.t_ns = now_ns;
    st_.state = state_;
    st_.epoch = epoch_;
    st_.rt_scheduling = rt_scheduling_.load(std::memory_order_relaxed);
    st_.simulated = simulated_.load(std::memory_order_relaxed);
    st_.power = fb_.power;
    st_.bus_faults = fb_.faults;
    st_.io = io_;
    st_.grippers_enabled = grippers_.enabled();
    st_.min_distance = sr.min_distance;
    st_.stop_requests = sup_.counters().stop_requests;
    st_.interventions = sup_.counters().by_flag;
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      st_.arm_following[a] = mode_[a] == ArmMode::kFollow;
      st_.arm_homing[a] = homing_[a];
      st_.arm_servo[a] = servo_[a];
      st_.arm_activity[a] = activity(a);
      st_.grippers[a] = grippers_.view(a);
      st_.q_cmd[a] = sup_.cmd(a).q;
      for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
        st_.q_act[a][j] = fb_.q_rad[kin::joint_index(static_cast<kin::Arm>(a), j)];
      }
    }
    st_.rt_events_dropped = rt_events_.ring.dropped();
    st_.rt_telemetry_dropped = rt_tel_.dropped();
    st_.ik_frames = ik_frames_.load(std::memory_order_relaxed);
    st_.ik_frames_skipped = ik_skipped_.load(std::memory_order_relaxed);
    st_.ik_failures = ik_failures_.load(std::memory_order_relaxed);
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      st_.warnings[a] = ik_warnings_[a].load(std::memory_order_relaxed);
    }
    st_.ik_events_dropped = ik_events_.ring.dropped();
    st_.ik_telemetry_dropped = ik_tel_.dropped();
    st_.targets_dropped = targets_.dropped();
    status_.store(st_);
  }
}

bool slip_budget_exceeded(const TimingStats& t, const SlipBudget& b) noexcept {
  return t.consecutive_slips >= b.max_consecutive || t.slips_last_second > b.max_per_second;
}

bool is_powered_state(State s) noexcept {
  return s == State::kStandby || s == State::kTeleop || s == State::kStopping;
}

bool FeedbackWatchdog::update(std::uint64_t sample_seq, std::int64_t now_ns, bool powered,
                              std::int64_t timeout_ns) noexcept {
  if (sample_seq != last_seq_ || !powered) {
    last_seq_ = sample_seq;
    last_change_ns_ = now_ns;
  }
  return powered && now_ns - last_change_ns_ > timeout_ns;
}

bool following_error(const hal::Feedback& fb, const Supervisor& sup, double max_rad) noexcept {
  bool error = false;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (!sup.cmd(a).active) {
      continue;
    }
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const double e = fb.q_rad[kin::joint_index(static_cast<kin::Arm>(a), j)] - sup.cmd(a).q[j];
      if (!(std::fabs(e) <= max_rad)) {
        error = true;
      }
    }
  }
  return error;
}

PowerSummary power_summary(const std::array<hal::PowerState, kin::kArms>& p,
                           const std::array<bool, kin::kArms>& enabled) noexcept {
  PowerSummary s;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (enabled[a]) {
      s.powered = s.powered && p[a] == hal::PowerState::kOn;
    }
    s.unpowered = s.unpowered && p[a] == hal::PowerState::kOff;
  }
  return s;
}

double stale_limit_s(const ControllerConfig& c, double frame_interval_s) noexcept {
  return std::clamp(c.stale_intervals * frame_interval_s, c.stale_min_s, c.stale_max_s);
}

FaultReason fault_reason(const Transition& tr, const StateInputs& in, bool bus_error,
                         bool bus_fatal) noexcept {
  if (tr.next == State::kFault && in.bus_fault && bus_error && !bus_fatal) {
    return FaultReason::kBusError;
  }
  return tr.fault;
}

void Controller::take_assert(std::int64_t now_ns) noexcept {
  AssertSite site;
  if (!c3::take_assert(site)) {
    return;
  }
  // A C3_ASSERT failed since the last tick (this task or the IK task took its fallback):
  // the state machine enters Fault this tick. The site is kept for the status.
  assert_fault_ = true;
  st_.assert_site = site;
  st_.assert_failures = c3::assert_failures();
  status_dirty_ = true;
  emit(now_ns, EventKind::kAssert, kBothArms, static_cast<double>(site.line));
}

bool Controller::read_feedback(std::int64_t now_ns) noexcept {
  const hal::BusStatus rs = bus_.read_feedback(now_ns, fb_);
  const bool powered = is_powered_state(state_);
  const auto timeout_ns = static_cast<std::int64_t>(cfg_.feedback_timeout_s * 1e9);
  if (fb_watchdog_.update(fb_.sample_seq, now_ns, powered, timeout_ns)) {
    feedback_error_ = true;
  }
  if (powered && following_error(fb_, sup_, cfg_.following_error_max)) {
    feedback_error_ = true;
  }
  return rs == hal::BusStatus::kIoError || rs == hal::BusStatus::kNotOpen;
}

bool Controller::check_stale(std::int64_t now_ns) noexcept {
  const double stale_s = stale_limit_s(cfg_, frame_interval_s_);
  const bool stale =
      state_ == State::kTeleop && static_cast<double>(now_ns - last_target_ns_) * 1e-9 > stale_s;
  if (stale) {
    ++st_.stale_events;
    emit(now_ns, EventKind::kStale, kBothArms, static_cast<double>(now_ns - last_target_ns_) * 1e-9,
         stale_s);
  }
  return stale;
}

StateInputs Controller::state_inputs(bool slip_exceeded, bool bus_error,
                                     bool stale) const noexcept {
  StateInputs in;
  in.servo_on_requested = servo_on_req_;
  in.servo_off_requested = servo_off_req_;
  in.reset_requested = reset_req_;
  in.estop = estop_latched_;
  in.io_fault = io_.lost          ? FaultReason::kSafetyIoLost
                : io_.discrepancy ? FaultReason::kEstopDiscrepancy
                : io_.estop       ? FaultReason::kEstopInput
                                  : FaultReason::kNone;
  in.guard_stop = motion_block(io_) != CommandReason::kNone;  // enabling switch, door
  const PowerSummary p = power_summary(fb_.power, servo_);
  in.powered = p.powered;
  in.unpowered = p.unpowered;
  in.bus_fault = bus_fatal() || bus_error;
  in.slip_budget_exceeded = slip_exceeded;
  in.supervisor_fault = assert_fault_   ? FaultReason::kAssert
                        : inject_fault_ ? FaultReason::kCommandedFault
                                        : last_sr_.fault;
  in.feedback_error = feedback_error_;
  in.stop_request = last_sr_.stop_request;
  in.engaged = engaged_;
  in.stale = stale;
  bool at_rest = true;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    if (sup_.cmd(a).active) {
      for (double v : sup_.cmd(a).qd) {
        at_rest = at_rest && v == 0.0;
      }
      at_rest = at_rest && mode_[a] != ArmMode::kStop && mode_[a] != ArmMode::kMove;
    }
  }
  in.at_rest = at_rest;
  return in;
}

void Controller::step_state(const StateInputs& in, bool bus_error, std::int64_t now_ns) noexcept {
  const Transition tr = next_state(state_, in);
  if (tr.next != state_) {
    if (state_ == State::kFault) {
      feedback_error_ = false;
    }
    enter(tr.next, fault_reason(tr, in, bus_error, bus_fatal()), now_ns);
  }
}

void Controller::run_timeouts(std::int64_t now_ns) noexcept {
  const auto timeout_ns = static_cast<std::int64_t>(cfg_.power_timeout_s * 1e9);
  if (state_ == State::kServoOff && servo_on_req_ && now_ns - power_req_ns_ > timeout_ns) {
    servo_on_req_ = false;
    clear_servo_set();
    ++st_.commands_refused;
    emit(now_ns, EventKind::kCommandRefused, kBothArms, static_cast<double>(CommandKind::kServoOn));
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      power_off(a, now_ns);
    }
  }
  if (state_ == State::kFault && reset_req_ && now_ns - reset_req_ns_ > timeout_ns) {
    reset_req_ = false;
  }
  if (state_ == State::kServoOff || state_ == State::kFault) {
    // Unpowered arms: the commanded state follows the measured one, so the supervisor
    // starts from the truth at the next servo-on.
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      sup_.deactivate_arm(a, measured_q(a));
    }
  }
}

// An event when a sensed gripper becomes unavailable or available again.
void Controller::report_gripper_state(std::int64_t now_ns) noexcept {
  const std::uint8_t now = grippers_.unavailable();
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const bool was = (grip_unavailable_ & (1U << a)) != 0U;
    const bool is = (now & (1U << a)) != 0U;
    if (was != is) {
      emit(now_ns, EventKind::kGripperState, static_cast<std::uint8_t>(a), is ? 1.0 : 0.0);
    }
  }
  grip_unavailable_ = now;
}

void Controller::write_setpoints(std::int64_t now_ns) noexcept {
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    const ArmCmd& c = sup_.cmd(a);
    sp_.active[a] = c.active;
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const std::size_t k = kin::joint_index(static_cast<kin::Arm>(a), j);
      sp_.q_rad[k] = c.q[j];
      sp_.qd_rad_s[k] = c.qd[j];
    }
  }
  bool servo_on = false;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    servo_on = servo_on || fb_.power[a] == hal::PowerState::kOn;
  }
  sp_.io_outputs = static_cast<std::uint8_t>(
      io_monitor_.lamps(servo_on, state_ == State::kTeleop, state_ == State::kFault) |
      grippers_.valves());
  sp_.grip_close = grippers_.close_commands();
  const hal::BusStatus st = bus_.write_setpoints(now_ns, sp_);
  if (st == hal::BusStatus::kOk) {
    write_refusals_in_row_ = 0;
    return;
  }
  // One refused write is a setpoint the drives did not get (they hold the last one): count
  // it. kWriteRefusalsToFault in a row mean the bus does not take setpoints: bus fault.
  note_bus_refusal(BusOp::kWrite, kBothArms, st, now_ns);
  if (++write_refusals_in_row_ >= kWriteRefusalsToFault) {
    bus_refused_ = true;
  }
}

void Controller::rt_step(std::int64_t now_ns, const TickTiming& timing) noexcept {
  ++tick_;
  take_estop(now_ns);   // first: nothing else in this tick can delay or undo it
  take_assert(now_ns);  // the fixed point where a failed C3_ASSERT becomes a Fault input
  account_timing(timing, now_ns);
  const bool slip_exceeded = slip_budget_exceeded(st_.timing, cfg_.slips);
  handle_commands(now_ns);

  const bool bus_error = read_feedback(now_ns) || bus_refused_;
  take_safety_io(now_ns);
  grippers_.sense(fb_);
  report_gripper_state(now_ns);
  take_targets(now_ns);
  engaged_ = false;
  if (have_target_) {
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      engaged_ = engaged_ || (sup_.cmd(a).active && !leaving_[a] && last_target_.arm[a].valid);
    }
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    // Teleoperation waits for every move-home and jog to end.
    engaged_ = engaged_ && !homing_[a] && !jogging_[a];
  }
  const bool stale = check_stale(now_ns);
  step_state(state_inputs(slip_exceeded, bus_error, stale), bus_error, now_ns);
  run_timeouts(now_ns);
  run_arm_power(now_ns);

  check_home(now_ns);
  check_jog(now_ns);
  std::array<JointVec, kin::kArms> want{};
  produce_wants(now_ns, want);
  take_hand_grips(now_ns);
  const SupervisorResult sr = sup_.step(tick_, now_ns, want, &rt_events_);
  write_setpoints(now_ns);
  last_sr_ = sr;
  publish(now_ns, sr, want);
}

void Controller::ik_process(const comms::HandFrame& frame, std::int64_t now_ns,
                            std::int64_t exec_ns) noexcept {
  RtPublished p;
  if (!published_.try_load(p)) {
    p = published_.load();  // the writer holds the line for ~100 ns
  }
  JointTarget t;
  IkTelemetry tel;
  ik_.process(frame, p, now_ns, t, tel, &ik_events_);
  const std::array<GripLevel, kin::kArms> grip = grip_hands_.update(frame);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    t.arm[a].grip = grip[a];
  }
  tel.exec_ns = exec_ns;
  // The IK step's own counters belong to the IK thread; the RT task's status reads these.
  ik_frames_.store(ik_.frames(), std::memory_order_relaxed);
  ik_failures_.store(ik_.counters(0).ik_failures + ik_.counters(1).ik_failures,
                     std::memory_order_relaxed);
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    ik_warnings_[a].store(tel.warnings[a], std::memory_order_relaxed);
  }
  // Full queues count their drops (targets_dropped, ik_telemetry_dropped in the status):
  // the RT task keeps following the newest target it has; nothing to undo here.
  (void)targets_.try_push(t);
  (void)ik_tel_.try_push(tel);
}

}  // namespace c3::rt
