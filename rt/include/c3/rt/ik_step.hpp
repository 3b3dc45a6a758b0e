// IK step: what the IK task does with one hand frame, for both arms (seed 3.4-3.6):
//   clutch     an arm engages (captures its hand's reference and its own commanded pose,
//              so nothing jumps) only while the RT task is in Standby or Teleop, after the
//              hand has been present with the same tracking id for confirm_frames frames
//              and is slower than confirm_max_speed_mm_s; a new tracking id, a lost hand
//              or a new RT engagement epoch disengages it (re-capture after confirmation)
//   mapping    kin::HandMapper (interaction-box clamp, scale, mirror/direct, orientation)
//   IK         kin::solve_ik (all branches) -> kin::BranchSelector (reachable within the
//              segment, hysteresis) -> end velocity by kin::DlsSolver (damped J^-1)
//   output     JointTarget {q_f, qd_f, segment = measured frame interval, epoch}
// A target no branch reaches within one frame is selected again over catch_up_segment_s
// (the arm then follows at its capped speed). An IK/selection failure repeats the
// previous target at zero end velocity (hold) for up to max_hold_failures frames, then the
// arm's target is invalid (the RT task stops it).
//
// Units: mm and mm/s in (HandFrame), m, rad, rad/s, s out. RT safety: process() is
// noexcept and allocation-free (fixed-size Eigen only). Errors: IkArmStatus per arm.
#pragma once

#include <array>
#include <cstdint>

#include "c3/comms/hand_frame.hpp"
#include "c3/core/config.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/kin/cell.hpp"
#include "c3/kin/dls.hpp"
#include "c3/kin/mapping.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/selection.hpp"
#include "c3/kin/warnings.hpp"
#include "c3/rt/events.hpp"
#include "c3/rt/types.hpp"

namespace c3::rt {

class EventSink;

struct IkStepConfig {
  kin::CellConfig cell{};
  kin::MapperConfig mapping{};
  kin::SelectorConfig selector{};
  kin::DlsConfig dls{};
  std::int32_t confirm_frames = 5;        // stable-hand confirmation before the clutch
  double confirm_max_speed_mm_s = 400.0;  // palm speed must be below this to engage
  float min_confidence = 0.0F;            // 0..1; frames below count as hand absent
  double end_velocity_gain = 1.0;         // [0, 1.5] on the end velocity
  // End velocity = gain x (dls_weight x DLS(J, palm twist) + (1 - dls_weight) x finite
  // difference of consecutive targets). 0 = finite difference only.
  double dls_weight = 0.0;
  double nominal_segment_s = 0.010;     // first frame's interval (no previous frame)
  std::int32_t max_hold_failures = 10;  // consecutive IK failures tolerated (hold)
  // Selection horizon for a target no branch reaches within one frame (s): such a jump is
  // followed at the capped speed on the branch reachable within this time.
  double catch_up_segment_s = 0.5;
  // The clutch engages an arm whose TCP is at most this far outside its safe box (m), with
  // the reference moved onto the box; farther away it refuses (kMapFailed).
  double capture_tolerance_m = 0.05;
  // Segment duration: the median of the last measured frame intervals (true) or the last
  // interval alone, as the seed did (false). ADR 0046.
  bool median_segment = true;
  // A joint closer than this to an end of its range is a warning (status, ik.csv, events).
  double warn_limit_margin = 10.0 * params::kDeg;
  // The kin parts' validate(), the ranges of kIkStepParams, min_confidence (set from
  // input.validation.min_confidence) and catch-up >= nominal segment.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kIkStepParams{
    params::integer<&IkStepConfig::confirm_frames>("ik.confirm_frames", "frames", params::closed(1, 1000), "stable-hand confirmation before the clutch engages"),
    params::number<&IkStepConfig::confirm_max_speed_mm_s>("ik.confirm_max_speed_mm_s", "mm/s", params::closed(1.0, 10000.0), "the palm must be slower than this to engage"),
    params::number<&IkStepConfig::end_velocity_gain>("ik.end_velocity_gain", "", params::closed(0.0, 1.5), "gain on each segment's end velocity"),
    params::number<&IkStepConfig::dls_weight>("ik.dls_weight", "", params::closed(0.0, 1.0), "end velocity: 0 = from consecutive targets, 1 = DLS from the palm velocity (seed 3.7), between: a blend (ADR 0045)"),
    params::number<&IkStepConfig::nominal_segment_s>("ik.nominal_segment_ms", "ms", params::below(1.0, 1000.0), "first segment's duration (no previous frame)").scaled(params::kMs),
    params::integer<&IkStepConfig::max_hold_failures>("ik.max_hold_failures", "frames", params::closed(0, 10000), "consecutive IK failures held before the arm's target turns invalid"),
    params::number<&IkStepConfig::catch_up_segment_s>("ik.catch_up_segment_ms", "ms", params::closed(10.0, 10000.0), "horizon for a target no branch reaches within one frame").scaled(params::kMs),
    params::number<&IkStepConfig::capture_tolerance_m>("ik.capture_tolerance_m", "m", params::closed(0.0, 0.1), "the clutch accepts a TCP this far outside its safe box"),
    params::number<&IkStepConfig::warn_limit_margin>("ik.warn_limit_margin_deg", "deg", params::closed(0.0, 90.0), "a target joint this close to an end of its range is a near_limit warning (status, ik.csv, events)").scaled(params::kDeg),
};
// clang-format on

enum class IkArmStatus : std::uint8_t {
  kIdle = 0,      // no hand / not allowed to engage
  kConfirming,    // hand seen, stable-hand confirmation running
  kEngaged,       // valid target
  kHoldIkFailed,  // IK/selection failed: holding the previous target
  kMapFailed,     // mapping refused the sample (invalid input or reference outside box)
  kDisengaged,    // too many failures: target invalid
};
const char* to_string(IkArmStatus s) noexcept;

struct IkArmCounters {
  std::uint64_t engaged = 0;      // clutch captures
  std::uint64_t ik_failures = 0;  // frames with no admissible branch
  std::uint64_t map_failures = 0;
  std::uint64_t branch_changes = 0;
  std::uint64_t tilt_limited = 0;  // targets whose orientation the cone bounded
};

// A hand sample the IK step may use: present, confident enough, every vector finite.
[[nodiscard]] bool usable_sample(const comms::HandSample& hs, float min_confidence) noexcept;

class IkStep {
 public:
  IkStep(const IkStepConfig& cfg, const kin::ArmModel& model, double min_segment_s,
         double max_segment_s) noexcept;

  // One frame. `rt` is the RT task's latest published state (state, epoch, commanded q).
  // Fills `out` (seq, epoch, per-arm targets) and `tel`; events go to `events` (nullable).
  void process(const comms::HandFrame& frame, const RtPublished& rt, std::int64_t now_ns,
               JointTarget& out, IkTelemetry& tel, EventSink* events) noexcept;

  [[nodiscard]] IkArmStatus arm_status(std::size_t a) const noexcept { return arm_[a].status; }
  [[nodiscard]] const IkArmCounters& counters(std::size_t a) const noexcept {
    return arm_[a].counters;
  }
  [[nodiscard]] std::uint64_t frames() const noexcept { return frames_; }

  // --- The stages of process(), in its order (public so that a test can drive one) -----
  struct FrameTiming {
    double interval_s = 0.0;  // measured since the previous frame, clamped: end velocity
    double segment_s = 0.0;   // the planned segment (median of recent intervals, ADR 0046)
  };
  // Frame timing stage: records the frame's time and returns its interval and segment.
  FrameTiming measure_interval(std::int64_t timestamp_ns) noexcept;
  // Clutch stage for a disengaged arm with a usable sample of the same hand: counts the
  // stable-hand confirmation, then captures the hand's reference against the commanded
  // pose q_cmd. True: engaged now (status still kConfirming until the arm's first target);
  // false: still confirming (kConfirming) or refused (kMapFailed, confirmation restarts).
  bool clutch(std::size_t arm, const kin::HandInput& in, const JointVec& q_cmd) noexcept;

 private:
  struct ArmState {
    IkArmStatus status = IkArmStatus::kIdle;
    bool engaged = false;
    std::int32_t tracking_id = -1;
    std::uint32_t acquisition = 0;  // comms::HandSample::acquisition when last seen
    std::int32_t confirm = 0;
    std::int32_t failures = 0;
    bool have_prev = false;       // q_last is a previous target (not the clutch reference)
    JointVec q_last{};            // previous target (start of the next segment for the selector)
    kin::ArmWarnings warnings{};  // of the last target (events fire when a bit sets)
    bool tilt_limited = false;    // the cone bounded the last target's orientation
    IkArmCounters counters{};
  };

  // What the solve stage found for one arm.
  struct ArmSolution {
    JointVec q{};
    JointVec qd{};
    kin::SelectStatus select_error = kin::SelectStatus::kOk;  // why no branch (IK failure)
  };

  void disengage(std::size_t a) noexcept;
  void process_arm(std::size_t a, const comms::HandFrame& frame, const RtPublished& rt,
                   std::int64_t now_ns, const FrameTiming& ft, JointTarget& out, IkTelemetry& tel,
                   EventSink* events) noexcept;
  // Mapping, IK, branch selection, end velocity. False: no target (map or IK failure).
  bool solve_arm(std::size_t a, const kin::HandInput& in, const FrameTiming& ft, ArmSolution& sol,
                 IkTelemetry& tel) noexcept;
  [[nodiscard]] JointVec end_velocity(std::size_t a, const JointVec& q_t, const kin::Vec6& twist,
                                      double interval_s) const noexcept;
  // Hold-or-disengage bookkeeping and the arm's part of the output.
  void commit_arm(std::size_t a, bool ok, const ArmSolution& sol, JointTarget& out,
                  IkTelemetry& tel) noexcept;
  // The operator warnings of the arm's target into tel, with an event for each that starts.
  void warn_arm(std::size_t a, const JointTarget& out, const RtPublished& rt, std::int64_t now_ns,
                IkTelemetry& tel, EventSink* events) noexcept;
  [[nodiscard]] double median_interval() const noexcept;
  static void emit(EventSink* events, EventKind kind, std::size_t arm, std::int64_t tick,
                   std::int64_t now_ns, double value = 0.0, std::uint8_t joint = kNoJoint,
                   double limit = 0.0) noexcept;

  IkStepConfig cfg_;
  kin::ArmModel model_;
  kin::CellModel cell_;
  double min_segment_s_;
  double max_segment_s_;
  std::array<kin::HandMapper, kin::kArms> mapper_;
  std::array<kin::BranchSelector, kin::kArms> selector_;
  kin::DlsSolver dls_;
  kin::WarningThresholds warn_thr_;
  std::array<ArmState, kin::kArms> arm_{};
  std::uint64_t seq_ = 0;
  std::uint64_t frames_ = 0;
  std::uint64_t epoch_ = 0;
  std::int64_t last_frame_ns_ = 0;
  static constexpr std::size_t kIntervalHistory = 8;
  std::array<double, kIntervalHistory> intervals_{};
  std::size_t interval_next_ = 0;
  bool have_frame_ = false;
};

}  // namespace c3::rt
