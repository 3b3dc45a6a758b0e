// FrameValidator: the one stateful check every hand-frame source runs before a frame may
// reach the controller. It turns a FrameCandidate (candidate.hpp) into a HandFrame, or
// rejects it, and counts every rejection with its reason.
//
// What is rejected whole-frame and what per hand (docs/inputs.md has the full table):
//  - whole frame (nothing is published): timestamps going backwards, repeating or jumping,
//    an interval shorter than min_interval_us, a smoothed frame rate outside
//    [min_rate_hz, max_rate_hz], a frame id that does not increase, host time going back,
//    a source clock that runs ahead of the host's arrival clock by more than
//    max_source_lead_us within source_lead_window_us (a flood replaying recorded
//    timestamps faster than real time).
//    A clock that really restarted (tracker restart, replay loop) is followed again after
//    resync_frames consistent frames: the last of them is accepted as a new stream.
//  - per hand (that hand is published as absent, the other hand is kept): NaN/inf, values
//    out of range, normal or direction not unit or not perpendicular, strengths out of
//    0..1, low confidence, bad finger count or tracking id, unknown type, two hands of one
//    type, two hands with one id, a left/right swap, a position jump faster than
//    max_speed_mm_s. A jump that persists for resync_frames frames is taken as a new track.
//  - accepted with a new acquisition epoch (HandSample::acquisition, so the clutch
//    re-captures): a changed tracking id, the frame after a swap, a gap longer than
//    gap_interval_us, a resync, an explicit mark_discontinuity() (reconnect).
//
// Units: as HandFrame; config times in us of the tracker clock, speeds mm/s.
// RT safety: validate() and every other member is noexcept, allocation-free and lock-free;
// it runs on the input thread. counters() may be called from any thread (relaxed atomics).
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "c3/comms/candidate.hpp"
#include "c3/comms/hand_frame.hpp"
#include "c3/comms/sizes.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/kin/robot.hpp"

namespace c3::comms {

enum class RejectReason : std::uint8_t {
  kNone = 0,
  // whole frame
  kTimestampBackwards,
  kTimestampRepeated,
  kTimestampJump,
  kIntervalTooShort,
  kRateOutOfRange,
  kFrameIdNotIncreasing,
  kHostTimeBackwards,
  kSourceClockFast,  // source time ran ahead of arrival time (faster than real time)
  // per hand
  kNonFinite,
  kPositionOutOfRange,
  kVelocityOutOfRange,
  kNormalNotUnit,
  kDirectionNotUnit,
  kNotPerpendicular,
  kStrengthOutOfRange,
  kLowConfidence,
  kFingerCountOutOfRange,
  kBadTrackingId,
  kUnknownHandType,
  kDuplicateHandType,
  kDuplicateTrackingId,
  kHandSwap,
  kPositionJump,
  kCount
};

inline constexpr std::size_t kRejectReasonCount = static_cast<std::size_t>(RejectReason::kCount);

const char* to_string(RejectReason r) noexcept;  // snake_case name, e.g. "timestamp_backwards"
bool is_whole_frame(RejectReason r) noexcept;    // true for the frame-level reasons

struct ValidatorConfig {
  // Palm position box in the device frame, mm (Leap's useful range is ~600 mm).
  Vec3 position_min_mm{-800.0, -100.0, -800.0};
  Vec3 position_max_mm{800.0, 1000.0, 800.0};
  // Hand speed, mm/s: bound on |palmVelocity| and on the speed implied by two positions.
  double max_speed_mm_s = 5000.0;
  // Added to max_speed_mm_s * dt before a position change counts as a jump, mm.
  double jump_slack_mm = 30.0;
  // | |v| - 1 | for palmNormal and direction (recordings: < 1e-6).
  double unit_tolerance = 1e-3;
  // |normal . direction| (recordings: < 2e-6).
  double perpendicular_tolerance = 1e-2;
  // A hand below this confidence is dropped; 0 disables (Leap's confidence is advisory).
  double min_confidence = 0.0;
  // Shortest accepted interval between frames, us (500 Hz).
  std::int64_t min_interval_us = 2'000;
  // A longer interval is a gap: the frame is accepted and both hands re-acquired, us.
  std::int64_t gap_interval_us = 100'000;
  // A longer interval (or any step backwards) is a clock jump: rejected until resync, us.
  std::int64_t max_jump_us = 1'000'000;
  // Smoothed frame rate bounds, Hz, checked once rate_window frames have been seen.
  double min_rate_hz = 15.0;
  double max_rate_hz = 300.0;
  std::int32_t rate_window = 16;  // frames; smoothing constant of the rate estimate
  // Consistent frames after which a jumped clock or a jumped hand is followed, >= 1.
  std::int32_t resync_frames = 3;
  // Source clock against arrival (host) clock: a frame is rejected when, over any stretch
  // of the stream no longer than source_lead_window_us of host time, its source time ran
  // ahead of its arrival time by more than max_source_lead_us, measured from the window's
  // least-delayed frames (so late frames and stalls never count against a source). The
  // lead is in host time (source time / source_time_scale) and absorbs arrival jitter and
  // bursts; lead / window bounds
  // a sustained rate: a clock more than 25 % fast (defaults) is rejected. 0 disables, us.
  std::int64_t max_source_lead_us = 250'000;
  std::int64_t source_lead_window_us = 1'000'000;  // us of host time
  // Source seconds per host second the stream is meant to run at: 1 for live trackers, the
  // replay speed for a replay (ReplaySource sets it), 0: no check (a replay as fast as
  // possible). Not a config key.
  double source_time_scale = 1.0;

  // The ranges of kValidatorParams, then min < max of the box and the rates, and the
  // ordering of the intervals (min < gap <= jump).
  [[nodiscard]] ConfigError validate() const noexcept;
};

// The frame validator's parameters. Interval keys are in ms (fractional), fields in us.
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kValidatorParams{
    params::numbers<&ValidatorConfig::position_min_mm>("input.validation.position_min_mm", "mm", params::any(), "palm position box, lower corner (device frame)"),
    params::numbers<&ValidatorConfig::position_max_mm>("input.validation.position_max_mm", "mm", params::any(), "palm position box, upper corner (device frame)"),
    params::number<&ValidatorConfig::max_speed_mm_s>("input.validation.max_speed_mm_s", "mm/s", params::closed(1.0, 1e6), "bound on palm speed, reported and implied"),
    params::number<&ValidatorConfig::jump_slack_mm>("input.validation.jump_slack_mm", "mm", params::closed(0.0, 1e4), "added to max speed x dt before a position change is a jump"),
    params::number<&ValidatorConfig::unit_tolerance>("input.validation.unit_tolerance", "", params::Range{0.0, 0.5, true, true}, "| |v| - 1 | allowed for normal and direction"),
    params::number<&ValidatorConfig::perpendicular_tolerance>("input.validation.perpendicular_tolerance", "", params::Range{0.0, 1.0, true, true}, "|normal . direction| allowed"),
    params::number<&ValidatorConfig::min_confidence>("input.validation.min_confidence", "", params::closed(0.0, 1.0), "hands below this tracker confidence are dropped here and count as absent for the IK (0: off)"),
    params::number<&ValidatorConfig::min_interval_us>("input.validation.min_interval_ms", "ms", params::closed(0.001, 1000.0), "shortest accepted frame interval").scaled(1e3),
    params::number<&ValidatorConfig::gap_interval_us>("input.validation.gap_interval_ms", "ms", params::closed(0.001, 60000.0), "a longer interval is a gap: hands are re-acquired").scaled(1e3),
    params::number<&ValidatorConfig::max_jump_us>("input.validation.max_jump_ms", "ms", params::closed(0.001, 600000.0), "a longer interval (or a step back) is a clock jump").scaled(1e3),
    params::number<&ValidatorConfig::min_rate_hz>("input.validation.min_rate_hz", "Hz", params::closed(0.0, 10000.0), "smoothed frame rate floor"),
    params::number<&ValidatorConfig::max_rate_hz>("input.validation.max_rate_hz", "Hz", params::closed(1.0, 100000.0), "smoothed frame rate ceiling"),
    params::integer<&ValidatorConfig::rate_window>("input.validation.rate_window", "frames", params::closed(1, 10000), "smoothing of the rate estimate"),
    params::integer<&ValidatorConfig::resync_frames>("input.validation.resync_frames", "frames", params::closed(1, 1000), "consistent frames after which a jump is followed"),
    params::number<&ValidatorConfig::max_source_lead_us>("input.validation.max_source_lead_ms", "ms", params::closed(0.0, 60000.0), "reject frames whose source clock ran ahead of their arrival by more than this within source_lead_window_ms (faster than real time; 0: off)").scaled(1e3),
    params::number<&ValidatorConfig::source_lead_window_us>("input.validation.source_lead_window_ms", "ms", params::closed(10.0, 600000.0), "host-time window of the source-clock lead check").scaled(1e3),
};
// clang-format on

// Snapshot of the validator's counters (plain data).
struct ValidatorCounters {
  std::uint64_t frames_in = 0;
  std::uint64_t frames_accepted = 0;
  std::uint64_t frames_rejected = 0;
  std::uint64_t hands_accepted = 0;
  std::uint64_t hands_rejected = 0;
  std::array<std::uint64_t, kRejectReasonCount> by_reason{};  // frame and hand rejections
  std::uint64_t acquisitions = 0;     // acquisition epochs started (both hands)
  std::uint64_t gaps = 0;             // intervals > gap_interval_us
  std::uint64_t resyncs = 0;          // clock resyncs after a jump
  std::uint64_t discontinuities = 0;  // mark_discontinuity() calls
  double rate_hz = 0.0;               // smoothed frame rate (0 until known)

  [[nodiscard]] std::uint64_t rejected(RejectReason r) const noexcept {
    return by_reason[static_cast<std::size_t>(r)];
  }
};

struct Verdict {
  bool accepted = false;
  RejectReason frame_reason = RejectReason::kNone;  // why the whole frame was rejected
  std::uint8_t hands_rejected = 0;                  // hands dropped from an accepted frame
};

// The stages of FrameValidator::validate that need no stream state, public so that each
// can be tested on its own. All RT-safe (noexcept, no allocation); none fails.
namespace validator_stages {

using HandReasons = std::array<RejectReason, comms::kMaxCandidateHands>;

// Gives the first n hands of c that have no type (HandType::kUntyped: Leap protocols v1 to
// v5) a side, given the tracking id each slot ([0] left, [1] right) followed last (-1:
// none). Sides that typed hands of the frame hold are not given. The rule (docs/inputs.md):
//  - two or more untyped hands, both sides free: the leftmost (device x) and the rightmost
//    keep the sides they are tracked on when both are tracked on different sides, else
//    they are left and right by position;
//  - one untyped hand, both sides free: the side its id is tracked on, else left for
//    palm x < 0 and right otherwise;
//  - one side free: the untyped hand furthest towards it.
// Every other untyped hand stays kUntyped (dropped as unknown_hand_type). A hand whose side
// changes from one frame to the next is a left/right swap, as for typed sources.
void infer_types(FrameCandidate& c, std::size_t n,
                 const std::array<std::int32_t, kin::kHands>& track_ids) noexcept;

// Two of the first n hands with one type, or else one tracking id: both get
// kDuplicateHandType / kDuplicateTrackingId unless they already have a reason.
void mark_duplicates(const FrameCandidate& c, std::size_t n, HandReasons& reason) noexcept;
// The candidate index for each slot ([0] left, [1] right) among hands without a reason;
// -1 where none (the later of two hands of one type would win, but duplicates are marked).
std::array<int, kin::kHands> assign_slots(const FrameCandidate& c, std::size_t n,
                                          const HandReasons& reason) noexcept;
// The smoothed frame interval (us) after one more interval dt_us: the first interval
// itself, then an exponential average with weight 1 / rate_window.
double next_interval_ema_us(double ema_us, std::int32_t intervals_seen, double dt_us,
                            std::int32_t rate_window) noexcept;
// The smoothed rate is judged once rate_window intervals were seen.
bool rate_out_of_range(double rate_hz, std::int32_t intervals_seen,
                       const ValidatorConfig& cfg) noexcept;
// A palm further from its reference than max_speed_mm_s x dt_s + jump_slack_mm.
bool is_position_jump(const Vec3& position_mm, const Vec3& reference_mm, double dt_s,
                      const ValidatorConfig& cfg) noexcept;
// Left/right swap: id was the other slot's track id and not this slot's (ids < 0: none).
bool is_hand_swap(std::int32_t id, std::int32_t slot_id_before,
                  std::int32_t other_id_before) noexcept;
// The published sample of an accepted hand: strengths clamped to [0, 1], an unknown
// finger count (-1) as 0, acquisition = epoch.
HandSample published_sample(const CandidateHand& h, std::uint32_t epoch) noexcept;

}  // namespace validator_stages

class FrameValidator {
 public:
  explicit FrameValidator(const ValidatorConfig& config = {}) noexcept;

  // Checks c against the stream so far. On acceptance out holds the frame (hands by
  // type: [0] left, [1] right, acquisition epochs set), with out.timestamp_ns =
  // host_time_ns and out.sequence one more than the previous accepted frame's; on
  // rejection out is left unchanged. host_time_ns must be CLOCK_MONOTONIC-like.
  Verdict validate(const FrameCandidate& c, std::int64_t host_time_ns, HandFrame& out) noexcept;

  // The stream restarts (reconnect, new file): timing starts afresh and the next frame's
  // hands start new acquisition epochs. Sequence numbers keep increasing.
  void mark_discontinuity() noexcept;

  [[nodiscard]] ValidatorCounters counters() const noexcept;
  [[nodiscard]] const ValidatorConfig& config() const noexcept { return cfg_; }

  // Stateless per-hand field check (finite, ranges, unit, perpendicular, strengths,
  // fingers, id, type); kNone when the fields are sound.
  static RejectReason check_hand(const CandidateHand& h, const ValidatorConfig& cfg) noexcept;
  // The same check on the present hands of a published frame (used by the shm reader).
  static RejectReason check_frame(const HandFrame& f, const ValidatorConfig& cfg) noexcept;

 private:
  struct Track {
    std::int32_t id = -1;  // last accepted tracking id (-1: none)
    Vec3 position_mm{};
    std::int64_t ts_us = 0;
    std::uint32_t epoch = 0;
    std::uint32_t hint = 0;
    std::int32_t jumps = 0;
    bool has_reference = false;  // position_mm/ts_us hold an accepted sample
    bool force_new = false;      // next accepted sample starts a new epoch
  };

  // validate() stages (the stateless ones are in validator_stages)
  RejectReason check_stream(const FrameCandidate& c, std::int64_t host_time_ns, bool& discontinuity,
                            bool& advance_only) noexcept;
  RejectReason check_timing(const FrameCandidate& c, bool& discontinuity, bool& restart) noexcept;
  RejectReason check_rate(const FrameCandidate& c) noexcept;
  Verdict reject_frame(const FrameCandidate& c, RejectReason fr, bool advance_only) noexcept;
  void track_slot(std::size_t s, const FrameCandidate& c, const std::array<int, kin::kHands>& cand,
                  const std::array<Track, kin::kHands>& before, bool discontinuity,
                  validator_stages::HandReasons& reason, HandFrame& f) noexcept;
  void take_over_swapped(std::size_t s, const FrameCandidate& c, const CandidateHand& h,
                         const std::array<int, kin::kHands>& cand,
                         const std::array<Track, kin::kHands>& before) noexcept;
  std::uint8_t count_hands(std::size_t n, const validator_stages::HandReasons& reason,
                           const HandFrame& f) noexcept;
  void commit(const FrameCandidate& c, std::int64_t host_time_ns) noexcept;
  static void follow(Track& t, const CandidateHand& h, std::int64_t ts_us, bool force_new) noexcept;
  // The source-clock lead check (max_source_lead_us); also records the frame's lead.
  bool source_clock_fast(const FrameCandidate& c, std::int64_t host_time_ns, bool restart) noexcept;
  void count(RejectReason r) noexcept;
  static void bump(std::atomic<std::uint64_t>& c) noexcept {
    c.store(c.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
  }

  ValidatorConfig cfg_;
  // timing state
  bool have_base_ = false;
  std::int64_t last_ts_us_ = 0;
  std::int64_t last_frame_id_ = 0;
  std::int64_t last_host_ns_ = 0;
  bool have_host_ = false;
  double interval_ema_us_ = 0.0;
  std::int32_t intervals_seen_ = 0;
  std::int32_t pending_count_ = 0;
  std::int64_t pending_ts_us_ = 0;
  std::int64_t pending_frame_id_ = 0;
  bool discontinuity_pending_ = false;
  std::uint64_t sequence_ = 0;
  std::array<Track, kin::kHands> tracks_{};
  // Source-clock lead: u = source time - scale x host time since an anchor (ns), its maximum
  // (the least-delayed frame) per host-time bucket of source_lead_window_us / kLeadBuckets.
  static constexpr std::size_t kLeadBuckets = 32;
  struct LeadBucket {
    std::int64_t id = -1;  // host-time bucket index since the anchor (-1: empty)
    double max_u_ns = 0.0;
  };
  bool lead_anchored_ = false;
  std::int64_t lead_source_us_ = 0;
  std::int64_t lead_host_ns_ = 0;
  std::array<LeadBucket, kLeadBuckets> lead_buckets_{};

  // counters (single writer: this validator; read from any thread)
  std::atomic<std::uint64_t> frames_in_{0};
  std::atomic<std::uint64_t> frames_accepted_{0};
  std::atomic<std::uint64_t> frames_rejected_{0};
  std::atomic<std::uint64_t> hands_accepted_{0};
  std::atomic<std::uint64_t> hands_rejected_{0};
  std::array<std::atomic<std::uint64_t>, kRejectReasonCount> by_reason_{};
  std::atomic<std::uint64_t> acquisitions_{0};
  std::atomic<std::uint64_t> gaps_{0};
  std::atomic<std::uint64_t> resyncs_{0};
  std::atomic<std::uint64_t> discontinuities_{0};
  std::atomic<double> rate_hz_{0.0};
};

}  // namespace c3::comms
