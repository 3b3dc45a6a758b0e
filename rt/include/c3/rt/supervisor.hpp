// Safety supervisor: runs on every RT tick for both arms, between the interpolator and
// the servo bus. Nothing reaches the bus without passing it. docs/safety.md is the
// hazard-by-hazard description; this header is the contract.
//
// Per tick and arm, on the wanted position q_want (interpolator output):
//  1. non-finite input                         -> refused, hold, Fault request
//  2. joint velocity cap (fraction of Table 4.1) -> clamp                 (soft)
//  3. joint acceleration cap                     -> clamp                 (soft)
//  4. joint range with margin and braking distance: the velocity is capped so that
//     braking at the acceleration cap stops inside [q_min + m, q_max - m] -> clamp (soft)
//  5. TCP (tool tip) speed cap: the step's tool-tip speed and an upper bound of the speed
//     along the hard brake from the new state must both be <= tcp_speed_max; else the
//     step is moved toward the brake step as far as needed (bisection)      (hard)
//  6. forbidden zones in (q1,q2) and (q2,q3): the joint box swept while braking at the
//     cap must not touch a zone; else this arm brakes at the cap        (hard)
//  7. cell workspace box for the moving link points, shrunk by the braking travel; else
//     brake                                                             (hard)
//  8. inter-arm distance over capsules (6 per arm, tool included) >= min_distance plus
//     the relative link speed times the braking time; else both arms brake (hard)
//  Soft predictions (6-8 with the Stopping profile's deceleration, jerk ramp and
//  margins) ask the state machine for a controlled stop before a hard brake is needed;
//  they fire when motion carries an arm into a margin band, not while it rests there.
//  For 7 and 8 they follow the present motion (the link points' velocities, the arms'
//  closing rate), not its worst case, which the hard layer keeps (ADR 0092).
//  A braked state that still violates 6-8, or an unsafe state at servo-on, is an
//  inconsistency: Fault.
// By construction every commanded tick satisfies |qd| <= v_cap, |qdd| <= a_cap, the
// range and the TCP speed cap (qd is the backward difference of q, so an outside checker
// sees the same). The TCP cap holds by induction (ADR 0060): a state is admitted only if
// braking from it at the caps keeps the tool tip within the cap; a brake step from an
// admitted state (or from one of its brake steps) stays on that checked path.
//
// Units: rad, rad/s, rad/s^2, m, m/s, s. RT safety: step() is noexcept, allocation-free,
// bounded (fixed loops over joints, zones, capsule pairs). Errors: via SupervisorResult.
#pragma once

#include <array>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/core/params.hpp"
#include "c3/kin/c3_model.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/events.hpp"
#include "c3/rt/geometry.hpp"
#include "c3/rt/interpolator.hpp"
#include "c3/rt/sizes.hpp"

namespace c3::rt {

// Capsules per arm built on LinkPoints.
enum CapsuleIndex : std::size_t {
  kCapBaseColumn = 0,  // base -> J2 column (fixed while J1 turns: the arm's base housing)
  kCapShoulder,        // J2 column -> shoulder (J2 axis)
  kCapUpperArm,        // shoulder -> elbow
  kCapForearm,         // elbow -> wrist centre
  kCapWrist,           // wrist centre -> flange
  kCapTool,            // flange -> tool tip
  kCapsuleCount
};
static_assert(kCapsuleCount <= rt::kCapsulesPerArm);

struct SafetyConfig {
  kin::ArmModel model = kin::c3_default_model();
  double period_s = 1e-4;  // RT tick; set from the executive's period

  // Cell layout, the same world frame as kin/cell.hpp (assumption, docs/safety.md): origin
  // on the ceiling plane midway between the J1 axes, x forward, y to the robot's left, z up;
  // bases 0.60 m apart, mounted upside down (RotX(pi)).
  std::array<Pose3, kin::kArms> mount{ceiling_mount({0.0, 0.30, 0.0}),
                                      ceiling_mount({0.0, -0.30, 0.0})};
  double tool_length = 0.10;  // m, flange to tool tip

  // Joint limits: range margin inside the Epson range; velocity = fraction x Table 4.1;
  // acceleration cap per joint (Table 4.1 speed reached in accel_ramp_s).
  JointVec range_margin{0.035, 0.035, 0.035, 0.035, 0.035, 0.035};  // 2 deg
  // Per joint: J1-J3 move the arm's mass, J4-J6 only the wrist and tool (and carry the
  // tracker's orientation noise), so the wrist gets more of its catalogue speed.
  JointVec velocity_fraction{0.7, 0.7, 0.7, 1.0, 1.0, 1.0};
  JointVec accel_ramp_s{0.1, 0.1, 0.1, 0.05, 0.05, 0.05};  // a_cap = qd_max / accel_ramp_s
  double tcp_speed_max = 2.0;  // m/s, tool tip: hard, never exceeded (ADR 0060)

  // Stopping profile (state Stopping): fraction of the acceleration cap, jerk.
  double stop_decel_fraction = 0.6;
  double stop_jerk_time_s = 0.02;  // jerk = a_stop / stop_jerk_time_s

  // Forbidden zones per arm (defaults: default_zones()).
  std::array<FixedVector<Zone, rt::kMaxZonesPerArm>, kin::kArms> zones{};
  double zone_margin = 0.035;  // rad, soft prediction margin around zones

  // Capsule radii (m) per CapsuleIndex: Epson C3 envelope (assumption, docs/safety.md).
  std::array<double, kCapsuleCount> capsule_radius{0.090, 0.080, 0.065, 0.055, 0.045, 0.030};
  double min_distance = 0.040;          // m, hard: never less between the two arms' surfaces
  double distance_soft_margin = 0.050;  // m, extra for the soft prediction

  // Cell box (cell frame) the moving link points must stay in.
  Vec3 box_min{-0.40, -0.95, -1.00};
  Vec3 box_max{0.85, 0.95, -0.02};
  double box_soft_margin = 0.03;  // m

  // The ranges of kSafetyParams, then what spans fields: the period (rt.period_ms), range
  // margins against the model's joint ranges, the cell box's corners, zones of >= 3 vertices.
  [[nodiscard]] ConfigError validate() const noexcept;
};

namespace detail {
// Coordinate i of the cell box's corner `Corner` (box_min or box_max).
template <Vec3 SafetyConfig::*Corner>
constexpr params::Param<SafetyConfig> box_corner(std::string_view key, std::string_view doc) {
  return params::numbers_at<SafetyConfig>(
      key, "m", params::any(), doc, 3,
      [](const SafetyConfig& c, std::size_t i) {
        const Vec3& v = c.*Corner;
        return i == 0 ? v.x : (i == 1 ? v.y : v.z);
      },
      [](SafetyConfig& c, std::size_t i, double x) {
        Vec3& v = c.*Corner;
        (i == 0 ? v.x : (i == 1 ? v.y : v.z)) = x;
      });
}
}  // namespace detail

// SafetyConfig's parameters but the zones (safety.zones.<arm>, bound by the app).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kSafetyParams{
    params::numbers<&SafetyConfig::range_margin>("safety.range_margin_deg", "deg", params::closed(0.0, 30.0), "per joint: margin inside Epson's range").scaled(params::kDeg),
    params::numbers<&SafetyConfig::velocity_fraction>("safety.velocity_fraction", "", params::closed(0.01, 1.0), "per joint: velocity cap as a fraction of Table 4.1's maximum speed"),
    params::numbers<&SafetyConfig::accel_ramp_s>("safety.accel_ramp_ms", "ms", params::closed(10.0, 10000.0), "per joint: acceleration cap = max speed / this").scaled(params::kMs),
    params::number<&SafetyConfig::tcp_speed_max>("safety.tcp_speed_max_m_s", "m/s", params::closed(0.01, 5.0), "tool tip speed cap (hard, ADR 0060)"),
    params::number<&SafetyConfig::tool_length>("safety.tool_length_m", "m", params::below(0.0, 0.5), "flange to tool tip (capsules)"),
    params::number<&SafetyConfig::stop_decel_fraction>("safety.stop_decel_fraction", "", params::above(0.05, 1.0), "controlled stop: deceleration as a fraction of the acceleration cap"),
    params::number<&SafetyConfig::stop_jerk_time_s>("safety.stop_jerk_time_ms", "ms", params::closed(1.0, 500.0), "controlled stop: time to reach full deceleration (jerk limit)").scaled(params::kMs),
    params::number<&SafetyConfig::zone_margin>("safety.zone_margin_deg", "deg", params::closed(0.0, 30.0), "soft prediction margin around the forbidden zones").scaled(params::kDeg),
    params::numbers<&SafetyConfig::capsule_radius>("safety.capsule_radius_m", "m", params::Range{0.0, 0.5, true, true}, "capsule radii: column, shoulder, upper arm, forearm, wrist, tool"),
    params::number<&SafetyConfig::min_distance>("safety.min_distance_m", "m", params::below(0.0, 0.5), "hard minimum distance between the two arms' surfaces"),
    params::number<&SafetyConfig::distance_soft_margin>("safety.distance_soft_margin_m", "m", params::closed(0.0, 1.0), "extra distance for the soft (speed-dependent) prediction"),
    detail::box_corner<&SafetyConfig::box_min>("safety.box_min_m", "cell box, lower corner (world)"),
    detail::box_corner<&SafetyConfig::box_max>("safety.box_max_m", "cell box, upper corner (world)"),
    params::number<&SafetyConfig::box_soft_margin>("safety.box_soft_margin_m", "m", params::closed(0.0, 1.0), "soft prediction margin inside the cell box"),
};
// clang-format on

// The default zones, per arm (assumption, docs/safety.md): with the arms facing the same
// way, J1 turned toward the other arm with the upper arm low enough for the forearm to
// reach across the middle plane (q1,q2), and the forearm folded back over the base
// (q2,q3). The right arm's zones mirror the left's in q1.
void add_default_zones(SafetyConfig& cfg) noexcept;

// Per-joint caps derived from a config (rad/s, rad/s^2, rad).
struct JointCaps {
  JointVec v_max{};
  JointVec a_max{};
  JointVec a_stop{};
  JointVec jerk_stop{};
  JointVec q_lo{};  // range minus margin
  JointVec q_hi{};
  JointVec q_min{};  // hard range
  JointVec q_max{};
};
JointCaps derive_caps(const SafetyConfig& cfg) noexcept;

enum class FaultReason : std::uint8_t {
  kNone = 0,
  kNonFiniteTarget,
  kUnsafeStartState,   // commanded state at servo-on outside range/zone/distance
  kBrakeInsufficient,  // a braked state still violates a hard limit (should never happen)
  kEstop,
  kDriveFault,
  kBusError,
  kSlipBudget,
  kFeedbackError,     // following error / frozen feedback detected by the RT step
  kCommandedFault,    // control API asked for it (test, operator)
  kAssert,            // a C3_ASSERT failed (a programming error; the site is in the status)
  kEstopInput,        // the e-stop button of the safety I/O (rt/safety_io.hpp)
  kEstopDiscrepancy,  // its two channels disagreed longer than safety_io.discrepancy_ms
  kSafetyIoLost,      // the safety I/O node went silent: its inputs cannot be trusted
};
const char* to_string(FaultReason r) noexcept;

// Intervention bits of one tick (SupervisorResult::flags).
enum SupervisorFlag : std::uint32_t {
  kSupNone = 0,
  kSupVel = 1U << 0,
  kSupAcc = 1U << 1,
  kSupRange = 1U << 2,
  kSupTcp = 1U << 3,
  kSupBrakeZone = 1U << 4,
  kSupBrakeBox = 1U << 5,
  kSupBrakeDistance = 1U << 6,
  kSupPredictZone = 1U << 7,
  kSupPredictBox = 1U << 8,
  kSupPredictDistance = 1U << 9,
  kSupNonFinite = 1U << 10,
};
// How many SupervisorFlag bits exist: the size of every per-flag table (counters, status,
// reports). A new flag goes below kSupNonFinite's bit and raises this.
inline constexpr std::size_t kSupervisorFlagCount = 11;
static_assert(kSupNonFinite == 1U << (kSupervisorFlagCount - 1), "kSupervisorFlagCount is stale");

// What makes a pose of both arms at rest unsafe (Supervisor::pose_check), the first found
// in this order.
enum class PoseIssue : std::uint8_t {
  kNone = 0,
  kNonFinite,  // a joint is not a number
  kRange,      // a joint outside its range (soft: inside the range margin)
  kZone,       // in a forbidden zone (soft: within the zone margin, braking travel included)
  kCellBox,    // a moving link point outside the cell box (soft: within its soft margin)
  kDistance,   // the arms nearer than min_distance (soft: plus distance_soft_margin)
};
const char* to_string(PoseIssue p) noexcept;
struct PoseCheck {
  PoseIssue issue = PoseIssue::kNone;
  std::uint8_t arm = 0;  // the arm it concerns (kDistance: both; arm 0)
  [[nodiscard]] bool ok() const noexcept { return issue == PoseIssue::kNone; }
};

struct SupervisorResult {
  std::uint32_t flags = 0;    // SupervisorFlag bits, both arms
  bool stop_request = false;  // controlled stop wanted (soft prediction or hard brake)
  FaultReason fault = FaultReason::kNone;
  double min_distance = 0.0;       // m, between the two arms' capsules this tick
  double tcp_speed[kin::kArms]{};  // m/s
};

// Counters (ticks on which each intervention acted), per arm.
struct SupervisorCounters {
  std::array<std::array<std::uint64_t, kSupervisorFlagCount>, kin::kArms>
      by_flag{};  // index = bit number
  std::uint64_t stop_requests = 0;
  std::uint64_t faults = 0;
};

class EventSink {
 public:
  EventSink() = default;
  EventSink(const EventSink&) = delete;
  EventSink& operator=(const EventSink&) = delete;
  virtual ~EventSink() = default;
  // RT-safe: must not block or allocate; may drop (and count) when full.
  virtual void emit(const Event& e) noexcept = 0;
};

struct ArmCmd {
  JointVec q{};
  JointVec qd{};
  bool active = false;  // the arm is commanded (servo on); inactive arms track feedback
};

class Supervisor {
 public:
  explicit Supervisor(const SafetyConfig& cfg) noexcept;

  // Commanded state := q at rest for the given arm (servo on / off, reset). Returns a
  // fault reason when that state is unsafe (outside range, in a zone, arms too close).
  FaultReason reset_arm(std::size_t arm, const JointVec& q, bool active) noexcept;
  // Commanded state := q at rest, arm not commanded (servo off, Fault, tracking feedback
  // while unpowered): reset_arm(arm, q, false), which checks nothing and cannot fail.
  void deactivate_arm(std::size_t arm, const JointVec& q) noexcept;

  // One tick. want[a] is used only for active arms; braking[a] asks for a controlled
  // stop profile (the caller supplies want from it). Inactive arms keep their commanded
  // state (set by reset_arm from feedback).
  SupervisorResult step(std::int64_t tick, std::int64_t now_ns,
                        const std::array<JointVec, kin::kArms>& want, EventSink* events) noexcept;

  // --- The stages of step(), in its order (public so that a test can drive one layer) ---
  // One tick's proposal, filled layer by layer: velocities, next positions, link points,
  // tip Jacobians, link-point speeds, flags and first-joint masks per arm.
  struct Tick {
    SupervisorResult res{};
    std::array<JointVec, kin::kArms> v{};
    std::array<JointVec, kin::kArms> qn{};
    std::array<LinkPoints, kin::kArms> pn{};
    std::array<TipJacobian, kin::kArms> jn{};
    std::array<double, kin::kArms> vpt{};  // m/s, fastest moving link point
    std::array<std::uint32_t, kin::kArms> fl{};
    std::array<std::uint32_t, kin::kArms> jm{};
  };
  // A proposal that keeps every arm where it is commanded now.
  [[nodiscard]] Tick begin_tick() const noexcept;
  // Layers 1-4 for one arm: an inactive arm keeps its state, a non-finite want brakes and
  // faults; else the joint-space caps. False: the later per-arm layers do not apply.
  bool joint_layer(std::size_t arm, const JointVec& want, Tick& t) const noexcept;
  // Layer 5: the TCP speed cap (bisection toward the brake step).
  void tcp_layer(std::size_t arm, Tick& t) const noexcept;
  // Layers 6-7 (hard): zones and the cell box; brake, and fault if braking is not enough.
  void zone_box_layer(std::size_t arm, Tick& t) const noexcept;
  // Layer 8 (hard): inter-arm distance; both active arms brake. Sets res.min_distance.
  void distance_layer(Tick& t) const noexcept;
  // Soft predictions of 6-8 (needs res.min_distance); remembers this tick's distance.
  void predict_layer(Tick& t) noexcept;
  // Makes the proposal the commanded state; counters and events. Returns t.res.
  SupervisorResult commit(std::int64_t tick, std::int64_t now_ns, Tick& t,
                          EventSink* events) noexcept;

  // Checks both arms at q, moving at qd (the zones' braking travel), against the hard limits
  // or, with `soft`, against the soft margins the supervisor's predictions use. Reads only
  // the config, never the commanded state: callable from any thread (the move-home
  // planner runs it on the control thread). No allocation.
  [[nodiscard]] PoseCheck pose_check(const std::array<JointVec, kin::kArms>& q,
                                     const std::array<JointVec, kin::kArms>& qd,
                                     bool soft) const noexcept;

  // Check a state without changing anything (used at servo-on and by tests).
  [[nodiscard]] FaultReason check_static(const std::array<JointVec, kin::kArms>& q) const noexcept;

  [[nodiscard]] const ArmCmd& cmd(std::size_t arm) const noexcept { return cmd_[arm]; }
  [[nodiscard]] const JointVec& accel(std::size_t arm) const noexcept { return acc_[arm]; }
  [[nodiscard]] const JointCaps& caps() const noexcept { return caps_; }
  [[nodiscard]] const SafetyConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] const SupervisorCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const LinkPoints& points(std::size_t arm) const noexcept { return pts_[arm]; }

  // Capsules of an arm from its link points (cell frame).
  void capsules(const LinkPoints& p, std::array<Capsule, kCapsuleCount>& out) const noexcept;
  // Minimum surface distance between the two arms' capsules, with a broad phase.
  [[nodiscard]] double arm_distance(const LinkPoints& a, const LinkPoints& b) const noexcept;
  // Upper bound (m/s) of the tool tip's speed on every tick of the hard brake (each joint
  // at its a_max, brake_step) from a state with velocity v and tip Jacobian jac: the
  // linear part max_t |jac v(t)| (exact: v(t) is piecewise linear, so the maximum is at a
  // joint's stop time) plus how far the Jacobian can turn while braking (second
  // derivatives of the tip bounded by tip_reach). ADR 0060.
  [[nodiscard]] double tcp_brake_bound(const TipJacobian& jac, const JointVec& v) const noexcept;

 private:
  void filter_joint_space(std::size_t arm, const JointVec& want, JointVec& v_out,
                          std::uint32_t& flags, std::uint32_t& jmask) const noexcept;
  void set_arm(std::size_t arm, const JointVec& q, bool active) noexcept;
  void brake_step(std::size_t arm, JointVec& v_out) const noexcept;
  // t.v[arm] -> t.qn, t.pn, t.jn, t.vpt, t.res.tcp_speed for that arm.
  void apply(std::size_t arm, Tick& t) const noexcept;
  // The hard brake step for the arm (and a stop request).
  void brake(std::size_t arm, Tick& t) const noexcept;
  [[nodiscard]] bool zone_hit(std::size_t arm, const JointVec& q, const JointVec& v,
                              bool soft) const noexcept;
  [[nodiscard]] bool box_hit(const LinkPoints& p, double travel, double margin) const noexcept;
  // Soft box prediction (ADR 0092): a moving link point of `arm`, carried along its
  // present velocity for `horizon` s, ends within `margin` of the cell box's faces.
  [[nodiscard]] bool box_ahead(std::size_t arm, const Tick& t, double horizon,
                               double margin) const noexcept;
  [[nodiscard]] double brake_time(std::size_t arm, const JointVec& v, bool soft) const noexcept;

  void note(std::int64_t tick, std::int64_t now_ns, std::size_t arm, std::uint32_t flags,
            std::uint32_t jmask_first, EventSink* events) noexcept;

  SafetyConfig cfg_;
  JointCaps caps_;
  std::array<ArmCmd, kin::kArms> cmd_{};
  std::array<JointVec, kin::kArms> acc_{};
  std::array<LinkPoints, kin::kArms> pts_{};
  JointVec tip_reach_{};
  static constexpr int kTcpBisections = 7;  // the step is kept to within 1/128 of the brake
  static constexpr std::int64_t kEventQuietTicks = 1000;
  // Tick each flag last acted on, per arm; "long ago" at start, so every first one is logged.
  using FlagTicks = std::array<std::array<std::int64_t, kSupervisorFlagCount>, kin::kArms>;
  static constexpr std::int64_t kNeverActiveTick = -1'000'000;
  static constexpr FlagTicks never_active() noexcept {
    FlagTicks t{};
    for (auto& arm : t) {
      arm.fill(kNeverActiveTick);
    }
    return t;
  }
  FlagTicks last_active_ = never_active();
  double last_distance_ = 1e9;
  SupervisorCounters counters_{};
};

}  // namespace c3::rt
