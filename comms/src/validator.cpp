#include "c3/comms/validator.hpp"

#include <cmath>

#include "c3/kin/robot.hpp"

namespace c3::comms {

namespace {

bool in_unit_range(double v) noexcept {
  constexpr double kTol = 1e-6;  // trackers print 0..1 with rounding
  return v >= -kTol && v <= 1.0 + kTol;
}

float clamp01(double v) noexcept {
  return static_cast<float>(v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v));
}

std::size_t slot_of(HandType t) noexcept {
  return t == HandType::kLeft ? kin::index(kin::Hand::kLeft) : kin::index(kin::Hand::kRight);
}

}  // namespace

const char* to_string(HandType t) noexcept {
  switch (t) {
    case HandType::kLeft: return "left";
    case HandType::kRight: return "right";
    case HandType::kUnknown: return "unknown";
    case HandType::kUntyped: return "untyped";
  }
  return "unknown";
}

const char* to_string(RejectReason r) noexcept {
  switch (r) {
    case RejectReason::kNone: return "none";
    case RejectReason::kTimestampBackwards: return "timestamp_backwards";
    case RejectReason::kTimestampRepeated: return "timestamp_repeated";
    case RejectReason::kTimestampJump: return "timestamp_jump";
    case RejectReason::kIntervalTooShort: return "interval_too_short";
    case RejectReason::kRateOutOfRange: return "rate_out_of_range";
    case RejectReason::kFrameIdNotIncreasing: return "frame_id_not_increasing";
    case RejectReason::kHostTimeBackwards: return "host_time_backwards";
    case RejectReason::kSourceClockFast: return "source_clock_fast";
    case RejectReason::kNonFinite: return "non_finite";
    case RejectReason::kPositionOutOfRange: return "position_out_of_range";
    case RejectReason::kVelocityOutOfRange: return "velocity_out_of_range";
    case RejectReason::kNormalNotUnit: return "normal_not_unit";
    case RejectReason::kDirectionNotUnit: return "direction_not_unit";
    case RejectReason::kNotPerpendicular: return "not_perpendicular";
    case RejectReason::kStrengthOutOfRange: return "strength_out_of_range";
    case RejectReason::kLowConfidence: return "low_confidence";
    case RejectReason::kFingerCountOutOfRange: return "finger_count_out_of_range";
    case RejectReason::kBadTrackingId: return "bad_tracking_id";
    case RejectReason::kUnknownHandType: return "unknown_hand_type";
    case RejectReason::kDuplicateHandType: return "duplicate_hand_type";
    case RejectReason::kDuplicateTrackingId: return "duplicate_tracking_id";
    case RejectReason::kHandSwap: return "hand_swap";
    case RejectReason::kPositionJump: return "position_jump";
    case RejectReason::kCount: break;
  }
  return "unknown";
}

bool is_whole_frame(RejectReason r) noexcept {
  return r >= RejectReason::kTimestampBackwards && r <= RejectReason::kSourceClockFast;
}

ConfigError ValidatorConfig::validate() const noexcept {
  if (ConfigError e = params::check_ranges(kValidatorParams, *this); !e.ok()) {
    return e;
  }
  for (std::size_t i = 0; i < 3; ++i) {
    if (!(position_min_mm[i] < position_max_mm[i])) {
      return ConfigError::bad(params::key(kValidatorParams, "input.validation.position_min_mm"),
                              "must be below input.validation.position_max_mm on every axis");
    }
  }
  if (gap_interval_us <= min_interval_us) {
    return ConfigError::bad(params::key(kValidatorParams, "input.validation.gap_interval_ms"),
                            "must be > input.validation.min_interval_ms");
  }
  if (max_jump_us < gap_interval_us) {
    return ConfigError::bad(params::key(kValidatorParams, "input.validation.max_jump_ms"),
                            "must be >= input.validation.gap_interval_ms");
  }
  if (!(max_rate_hz > min_rate_hz)) {
    return ConfigError::bad(params::key(kValidatorParams, "input.validation.max_rate_hz"),
                            "must be > input.validation.min_rate_hz");
  }
  if (!(source_time_scale >= 0.0 && source_time_scale <= 1000.0)) {
    // Not a key: the replay sets it from input.replay.speed.
    return ConfigError::bad("input.replay.speed", "source time scale must be in [0, 1000]");
  }
  return ConfigError::none();
}

FrameValidator::FrameValidator(const ValidatorConfig& config) noexcept : cfg_(config) {}

RejectReason FrameValidator::check_hand(const CandidateHand& h,
                                        const ValidatorConfig& cfg) noexcept {
  if (h.type == HandType::kUnknown || h.type == HandType::kUntyped) {
    return RejectReason::kUnknownHandType;
  }
  if (h.tracking_id < 0) {
    return RejectReason::kBadTrackingId;
  }
  if (!finite3(h.palm_position_mm) || !finite3(h.palm_velocity_mm_s) || !finite3(h.palm_normal) ||
      !finite3(h.direction) || !std::isfinite(h.grab_strength) ||
      !std::isfinite(h.pinch_strength) || !std::isfinite(h.confidence)) {
    return RejectReason::kNonFinite;
  }
  for (std::size_t i = 0; i < 3; ++i) {
    if (h.palm_position_mm[i] < cfg.position_min_mm[i] ||
        h.palm_position_mm[i] > cfg.position_max_mm[i]) {
      return RejectReason::kPositionOutOfRange;
    }
  }
  if (norm(h.palm_velocity_mm_s) > cfg.max_speed_mm_s) {
    return RejectReason::kVelocityOutOfRange;
  }
  const double n = norm(h.palm_normal);
  if (std::fabs(n - 1.0) > cfg.unit_tolerance) {
    return RejectReason::kNormalNotUnit;
  }
  const double d = norm(h.direction);
  if (std::fabs(d - 1.0) > cfg.unit_tolerance) {
    return RejectReason::kDirectionNotUnit;
  }
  if (std::fabs(dot(h.palm_normal, h.direction)) / (n * d) > cfg.perpendicular_tolerance) {
    return RejectReason::kNotPerpendicular;
  }
  if (!in_unit_range(h.grab_strength) || !in_unit_range(h.pinch_strength) ||
      !in_unit_range(h.confidence)) {
    return RejectReason::kStrengthOutOfRange;
  }
  if (h.confidence < cfg.min_confidence) {
    return RejectReason::kLowConfidence;
  }
  if (h.extended_fingers < -1 || h.extended_fingers > 5) {
    return RejectReason::kFingerCountOutOfRange;
  }
  return RejectReason::kNone;
}

RejectReason FrameValidator::check_frame(const HandFrame& f, const ValidatorConfig& cfg) noexcept {
  for (std::size_t s = 0; s < kin::kHands; ++s) {
    const HandSample& hs = f.hands[s];
    if (!hs.present) {
      continue;
    }
    const RejectReason r = check_hand(candidate_from_sample(hs, s), cfg);
    if (r != RejectReason::kNone) {
      return r;
    }
  }
  return RejectReason::kNone;
}

void FrameValidator::count(RejectReason r) noexcept {
  bump(by_reason_[static_cast<std::size_t>(r)]);
}

void FrameValidator::mark_discontinuity() noexcept {
  have_base_ = false;
  pending_count_ = 0;
  intervals_seen_ = 0;
  interval_ema_us_ = 0.0;
  discontinuity_pending_ = true;
  lead_anchored_ = false;
  bump(discontinuities_);
}

bool FrameValidator::source_clock_fast(const FrameCandidate& c, std::int64_t host_time_ns,
                                       bool restart) noexcept {
  if (cfg_.max_source_lead_us <= 0 || !(cfg_.source_time_scale > 0.0)) {
    return false;
  }
  // A new stream (reconnect, clock resync) has a new clock: the lead starts afresh. A gap
  // does not restart it: a real gap passes as much host time as source time.
  if (restart || !lead_anchored_) {
    lead_anchored_ = true;
    lead_source_us_ = c.source_timestamp_us;
    lead_host_ns_ = host_time_ns;
    lead_buckets_ = {};
  }
  // The lead is measured in host time (source time over the scale): it absorbs arrival
  // jitter, which is host time, so a replay at 3x is not three times as sensitive to a
  // late-scheduled receiver as a live tracker.
  const double u =
      static_cast<double>(c.source_timestamp_us - lead_source_us_) * 1e3 / cfg_.source_time_scale -
      static_cast<double>(host_time_ns - lead_host_ns_);
  const std::int64_t width_ns =
      cfg_.source_lead_window_us * 1000 / static_cast<std::int64_t>(kLeadBuckets);
  const std::int64_t since = host_time_ns - lead_host_ns_;
  const std::int64_t id = since > 0 ? since / width_ns : 0;
  // The reference is the lowest of the closed buckets' highest u within the window. A
  // bucket's highest u is its least-delayed frame, so a stall (frames arriving late, then
  // in a burst whose last frame is on time) does not lower the reference; a source clock
  // that runs fast raises u from bucket to bucket, and this frame's lead over the oldest
  // bucket of the window grows until it is refused. The open bucket is left out: its
  // running maximum would follow a fast clock frame by frame.
  bool have_ref = false;
  double ref_u = 0.0;
  for (const LeadBucket& b : lead_buckets_) {
    if (b.id >= 0 && b.id > id - static_cast<std::int64_t>(kLeadBuckets) && b.id < id &&
        (!have_ref || b.max_u_ns < ref_u)) {
      have_ref = true;
      ref_u = b.max_u_ns;
    }
  }
  if (!have_ref && id == 0) {
    // The first bucket after the anchor has no closed bucket yet: the anchor frame (u = 0)
    // is the reference, so a flood is refused within its first max_source_lead_us.
    have_ref = true;
    ref_u = 0.0;
  }
  // Rejected frames are recorded too: a source that keeps running fast stays rejected.
  LeadBucket& slot = lead_buckets_[static_cast<std::size_t>(id) % kLeadBuckets];
  if (slot.id != id) {
    slot.id = id;
    slot.max_u_ns = u;
  } else if (u > slot.max_u_ns) {
    slot.max_u_ns = u;
  }
  return have_ref && u - ref_u > static_cast<double>(cfg_.max_source_lead_us) * 1e3;
}

RejectReason FrameValidator::check_timing(const FrameCandidate& c, bool& discontinuity,
                                          bool& restart) noexcept {
  if (!have_base_) {
    return RejectReason::kNone;
  }
  const std::int64_t dt = c.source_timestamp_us - last_ts_us_;
  RejectReason r = RejectReason::kNone;
  if (dt < 0) {
    r = RejectReason::kTimestampBackwards;
  } else if (dt == 0) {
    r = RejectReason::kTimestampRepeated;
  } else if (dt > cfg_.max_jump_us) {
    r = RejectReason::kTimestampJump;
  } else if (c.source_frame_id <= last_frame_id_) {
    r = RejectReason::kFrameIdNotIncreasing;
  } else if (dt < cfg_.min_interval_us) {
    return RejectReason::kIntervalTooShort;  // a flood or duplicate: never a resync
  }
  if (r != RejectReason::kNone) {
    // A clock that restarted is followed once resync_frames frames agree with each other.
    const bool consistent = pending_count_ > 0 && c.source_timestamp_us > pending_ts_us_ &&
                            c.source_timestamp_us - pending_ts_us_ <= cfg_.gap_interval_us &&
                            c.source_frame_id > pending_frame_id_;
    pending_count_ = consistent ? pending_count_ + 1 : 1;
    pending_ts_us_ = c.source_timestamp_us;
    pending_frame_id_ = c.source_frame_id;
    if (pending_count_ < cfg_.resync_frames) {
      return r;
    }
    bump(resyncs_);
    discontinuity = true;
    restart = true;
    return RejectReason::kNone;
  }
  if (dt > cfg_.gap_interval_us) {
    bump(gaps_);
    discontinuity = true;
  }
  return RejectReason::kNone;
}

namespace validator_stages {

namespace {

HandType type_of_slot(std::size_t s) noexcept {
  return s == kin::index(kin::Hand::kLeft) ? HandType::kLeft : HandType::kRight;
}

bool is_typed(HandType t) noexcept {
  return t == HandType::kLeft || t == HandType::kRight;
}

}  // namespace

void infer_types(FrameCandidate& c, std::size_t n,
                 const std::array<std::int32_t, kin::kHands>& track_ids) noexcept {
  constexpr std::size_t kL = kin::index(kin::Hand::kLeft);
  constexpr std::size_t kR = kin::index(kin::Hand::kRight);
  std::array<bool, kin::kHands> taken{};
  std::array<std::size_t, kMaxCandidateHands> untyped{};
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (is_typed(c.hands[i].type)) {
      taken[slot_of(c.hands[i].type)] = true;
    } else if (c.hands[i].type == HandType::kUntyped) {
      untyped[m++] = i;
    }
  }
  if (m == 0) {
    return;
  }
  // Leftmost first (device x), so that the ends of the list are the left and right hands.
  // An insertion sort of at most kMaxCandidateHands entries (std::sort's inlined introsort
  // trips GCC 12's -Warray-bounds under ASan on so small an array).
  for (std::size_t i = 1; i < m; ++i) {
    const std::size_t v = untyped[i];
    std::size_t k = i;
    for (; k > 0 && c.hands[untyped[k - 1]].palm_position_mm[0] > c.hands[v].palm_position_mm[0];
         --k) {
      untyped[k] = untyped[k - 1];
    }
    untyped[k] = v;
  }
  const auto remembered = [&](std::size_t i) -> int {
    for (std::size_t s = 0; s < kin::kHands; ++s) {
      if (track_ids[s] >= 0 && c.hands[i].tracking_id == track_ids[s] && !taken[s]) {
        return static_cast<int>(s);
      }
    }
    return -1;
  };
  const auto give = [&](std::size_t i, std::size_t s) {
    c.hands[i].type = type_of_slot(s);
    taken[s] = true;
  };
  if (!taken[kL] && !taken[kR] && m >= 2) {
    // Two hands: each keeps the side it is tracked on when both are known and on
    // different sides (the tracker follows ids through a crossing); otherwise by position.
    const std::size_t a = untyped[0];
    const std::size_t b = untyped[m - 1];
    const int ra = remembered(a);
    const int rb = remembered(b);
    const bool keep = ra >= 0 && rb >= 0 && ra != rb;
    give(a, keep ? static_cast<std::size_t>(ra) : kL);
    give(b, keep ? static_cast<std::size_t>(rb) : kR);
  } else if (!taken[kL] && !taken[kR]) {
    // One hand: the side it is tracked on, else the side of the device it is on.
    const std::size_t a = untyped[0];
    const int ra = remembered(a);
    give(a,
         ra >= 0 ? static_cast<std::size_t>(ra) : (c.hands[a].palm_position_mm[0] < 0.0 ? kL : kR));
  } else if (!taken[kL] || !taken[kR]) {
    // One side left (a typed hand holds the other): the hand furthest towards it.
    give(!taken[kL] ? untyped[0] : untyped[m - 1], !taken[kL] ? kL : kR);
  }
  // Any other untyped hand stays untyped: check_hand drops it as unknown_hand_type.
}

void mark_duplicates(const FrameCandidate& c, std::size_t n, HandReasons& reason) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const CandidateHand& a = c.hands[i];
      const CandidateHand& b = c.hands[j];
      RejectReason r = RejectReason::kNone;
      if (is_typed(a.type) && a.type == b.type) {
        r = RejectReason::kDuplicateHandType;
      } else if (a.tracking_id >= 0 && a.tracking_id == b.tracking_id) {
        r = RejectReason::kDuplicateTrackingId;
      }
      if (r == RejectReason::kNone) {
        continue;
      }
      for (std::size_t k : {i, j}) {
        if (reason[k] == RejectReason::kNone) {
          reason[k] = r;
        }
      }
    }
  }
}

std::array<int, kin::kHands> assign_slots(const FrameCandidate& c, std::size_t n,
                                          const HandReasons& reason) noexcept {
  std::array<int, kin::kHands> cand{-1, -1};
  for (std::size_t i = 0; i < n; ++i) {
    if (reason[i] == RejectReason::kNone) {
      cand[slot_of(c.hands[i].type)] = static_cast<int>(i);
    }
  }
  return cand;
}

double next_interval_ema_us(double ema_us, std::int32_t intervals_seen, double dt_us,
                            std::int32_t rate_window) noexcept {
  if (intervals_seen == 0) {
    return dt_us;
  }
  ema_us += (dt_us - ema_us) / static_cast<double>(rate_window);
  return ema_us;
}

bool rate_out_of_range(double rate_hz, std::int32_t intervals_seen,
                       const ValidatorConfig& cfg) noexcept {
  return intervals_seen >= cfg.rate_window &&
         (rate_hz < cfg.min_rate_hz || rate_hz > cfg.max_rate_hz);
}

bool is_position_jump(const Vec3& position_mm, const Vec3& reference_mm, double dt_s,
                      const ValidatorConfig& cfg) noexcept {
  const double allowed = cfg.max_speed_mm_s * dt_s + cfg.jump_slack_mm;
  return distance(position_mm, reference_mm) > allowed;
}

bool is_hand_swap(std::int32_t id, std::int32_t slot_id_before,
                  std::int32_t other_id_before) noexcept {
  return other_id_before >= 0 && other_id_before == id && slot_id_before != id;
}

HandSample published_sample(const CandidateHand& h, std::uint32_t epoch) noexcept {
  HandSample o;
  o.present = true;
  o.tracking_id = h.tracking_id;
  o.palm_position_mm = h.palm_position_mm;
  o.palm_velocity_mm_s = h.palm_velocity_mm_s;
  o.palm_normal = h.palm_normal;
  o.direction = h.direction;
  o.grab_strength = clamp01(h.grab_strength);
  o.pinch_strength = clamp01(h.pinch_strength);
  o.confidence = clamp01(h.confidence);
  o.extended_fingers = static_cast<std::uint8_t>(h.extended_fingers < 0 ? 0 : h.extended_fingers);
  o.acquisition = epoch;
  return o;
}

}  // namespace validator_stages

// Whole-frame checks, in order: timing (and resync), host time, source-clock lead, rate.
RejectReason FrameValidator::check_stream(const FrameCandidate& c, std::int64_t host_time_ns,
                                          bool& discontinuity, bool& advance_only) noexcept {
  discontinuity = discontinuity_pending_;
  bool restart = discontinuity_pending_;
  advance_only = false;
  RejectReason fr = check_timing(c, discontinuity, restart);
  if (fr == RejectReason::kNone && have_host_ && host_time_ns <= last_host_ns_) {
    fr = RejectReason::kHostTimeBackwards;
  }
  // A frame rejected for the rate or for a fast source clock still advances the timing
  // base: it is a real frame, the stream is just too slow or too fast (and a source that
  // stays fast must not slip in later as a "resync" of a jumped clock).
  if (fr == RejectReason::kNone && source_clock_fast(c, host_time_ns, restart)) {
    fr = RejectReason::kSourceClockFast;
    advance_only = true;
  }
  if (fr == RejectReason::kNone && have_base_ && !discontinuity) {
    fr = check_rate(c);
    advance_only = advance_only || fr != RejectReason::kNone;
  } else if (discontinuity) {
    intervals_seen_ = 0;
  }
  return fr;
}

// Frame rate, smoothed over rate_window intervals.
RejectReason FrameValidator::check_rate(const FrameCandidate& c) noexcept {
  const auto dt = static_cast<double>(c.source_timestamp_us - last_ts_us_);
  interval_ema_us_ = validator_stages::next_interval_ema_us(interval_ema_us_, intervals_seen_, dt,
                                                            cfg_.rate_window);
  ++intervals_seen_;
  const double rate = 1e6 / interval_ema_us_;
  rate_hz_.store(rate, std::memory_order_relaxed);
  return validator_stages::rate_out_of_range(rate, intervals_seen_, cfg_)
             ? RejectReason::kRateOutOfRange
             : RejectReason::kNone;
}

Verdict FrameValidator::reject_frame(const FrameCandidate& c, RejectReason fr,
                                     bool advance_only) noexcept {
  if (advance_only) {
    last_ts_us_ = c.source_timestamp_us;
    last_frame_id_ = c.source_frame_id;
  }
  bump(frames_rejected_);
  count(fr);
  Verdict v;
  v.frame_reason = fr;
  return v;
}

// The track's reference becomes this hand's sample; force_new: its next accepted sample
// starts a new epoch.
void FrameValidator::follow(Track& t, const CandidateHand& h, std::int64_t ts_us,
                            bool force_new) noexcept {
  t.id = h.tracking_id;
  t.position_mm = h.palm_position_mm;
  t.ts_us = ts_us;
  t.has_reference = true;
  t.force_new = force_new;
  t.jumps = 0;
}

// A left/right swap: slot s takes the id from here on with a new epoch next time; the
// other track is gone unless its hand swapped too (handled in its own slot).
void FrameValidator::take_over_swapped(std::size_t s, const FrameCandidate& c,
                                       const CandidateHand& h,
                                       const std::array<int, kin::kHands>& cand,
                                       const std::array<Track, kin::kHands>& before) noexcept {
  const std::size_t other = 1 - s;
  follow(tracks_[s], h, c.source_timestamp_us, true);
  if (cand[other] < 0 ||
      c.hands[static_cast<std::size_t>(cand[other])].tracking_id == before[s].id) {
    tracks_[other].id = -1;
    tracks_[other].has_reference = false;
  }
}

// Slot s against its track before this frame: swap, jump, or accepted (new epoch when the
// track starts anew); an accepted hand is published into f.
void FrameValidator::track_slot(std::size_t s, const FrameCandidate& c,
                                const std::array<int, kin::kHands>& cand,
                                const std::array<Track, kin::kHands>& before, bool discontinuity,
                                validator_stages::HandReasons& reason, HandFrame& f) noexcept {
  if (cand[s] < 0) {
    return;
  }
  const auto i = static_cast<std::size_t>(cand[s]);
  const CandidateHand& h = c.hands[i];
  if (!discontinuity &&
      validator_stages::is_hand_swap(h.tracking_id, before[s].id, before[1 - s].id)) {
    reason[i] = RejectReason::kHandSwap;
    take_over_swapped(s, c, h, cand, before);
    return;
  }
  Track& t = tracks_[s];
  const bool same_track = t.id == h.tracking_id && !t.force_new &&
                          (h.acquisition_hint == 0 || h.acquisition_hint == t.hint);
  if (same_track && t.has_reference) {
    const double dt_s = static_cast<double>(c.source_timestamp_us - t.ts_us) * 1e-6;
    if (validator_stages::is_position_jump(h.palm_position_mm, t.position_mm, dt_s, cfg_)) {
      ++t.jumps;
      if (t.jumps < cfg_.resync_frames) {
        reason[i] = RejectReason::kPositionJump;
        return;
      }
      t.force_new = true;  // the jump persisted: a new track from here
    }
  }
  if (!same_track || t.force_new) {
    ++t.epoch;
    bump(acquisitions_);
  }
  follow(t, h, c.source_timestamp_us, false);
  t.hint = h.acquisition_hint;
  f.hands[s] = validator_stages::published_sample(h, t.epoch);
}

std::uint8_t FrameValidator::count_hands(std::size_t n, const validator_stages::HandReasons& reason,
                                         const HandFrame& f) noexcept {
  std::uint8_t rejected = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (reason[i] != RejectReason::kNone) {
      count(reason[i]);
      ++rejected;
    }
  }
  for (std::size_t s = 0; s < kin::kHands; ++s) {
    if (f.hands[s].present) {
      bump(hands_accepted_);
    }
  }
  for (std::uint8_t k = 0; k < rejected; ++k) {
    bump(hands_rejected_);
  }
  return rejected;
}

// An accepted frame is the new timing base.
void FrameValidator::commit(const FrameCandidate& c, std::int64_t host_time_ns) noexcept {
  have_base_ = true;
  last_ts_us_ = c.source_timestamp_us;
  last_frame_id_ = c.source_frame_id;
  have_host_ = true;
  last_host_ns_ = host_time_ns;
  pending_count_ = 0;
  discontinuity_pending_ = false;
}

Verdict FrameValidator::validate(const FrameCandidate& c, std::int64_t host_time_ns,
                                 HandFrame& out) noexcept {
  bump(frames_in_);
  bool discontinuity = false;
  bool advance_only = false;
  const RejectReason fr = check_stream(c, host_time_ns, discontinuity, advance_only);
  if (fr != RejectReason::kNone) {
    return reject_frame(c, fr, advance_only);
  }
  // Per hand: the type where the source has none, fields, then duplicates (two hands of one
  // type or one id: the tracker is confused about which is which, so none of them is
  // trusted; their field errors, if any, are counted instead), then each slot against its
  // previous track.
  const std::size_t n = c.hand_count <= c.hands.size() ? c.hand_count : c.hands.size();
  FrameCandidate typed = c;
  validator_stages::infer_types(typed, n, {tracks_[0].id, tracks_[1].id});
  validator_stages::HandReasons reason{};
  for (std::size_t i = 0; i < n; ++i) {
    reason[i] = check_hand(typed.hands[i], cfg_);
  }
  validator_stages::mark_duplicates(typed, n, reason);
  const std::array<int, kin::kHands> cand = validator_stages::assign_slots(typed, n, reason);
  const std::array<Track, kin::kHands> before = tracks_;
  if (discontinuity) {
    for (Track& t : tracks_) {
      t.force_new = true;
      t.has_reference = false;
      t.jumps = 0;
    }
  }
  HandFrame f;
  f.source_timestamp_us = c.source_timestamp_us;
  f.source_frame_id = c.source_frame_id;
  f.timestamp_ns = host_time_ns;
  for (std::size_t s = 0; s < kin::kHands; ++s) {
    f.hands[s].acquisition = tracks_[s].epoch;
  }
  for (std::size_t s = 0; s < kin::kHands; ++s) {
    track_slot(s, typed, cand, before, discontinuity, reason, f);
  }
  const std::uint8_t rejected = count_hands(n, reason, f);
  commit(c, host_time_ns);
  f.sequence = ++sequence_;
  out = f;
  bump(frames_accepted_);
  Verdict v;
  v.accepted = true;
  v.hands_rejected = rejected;
  return v;
}

ValidatorCounters FrameValidator::counters() const noexcept {
  ValidatorCounters c;
  c.frames_in = frames_in_.load(std::memory_order_relaxed);
  c.frames_accepted = frames_accepted_.load(std::memory_order_relaxed);
  c.frames_rejected = frames_rejected_.load(std::memory_order_relaxed);
  c.hands_accepted = hands_accepted_.load(std::memory_order_relaxed);
  c.hands_rejected = hands_rejected_.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < kRejectReasonCount; ++i) {
    c.by_reason[i] = by_reason_[i].load(std::memory_order_relaxed);
  }
  c.acquisitions = acquisitions_.load(std::memory_order_relaxed);
  c.gaps = gaps_.load(std::memory_order_relaxed);
  c.resyncs = resyncs_.load(std::memory_order_relaxed);
  c.discontinuities = discontinuities_.load(std::memory_order_relaxed);
  c.rate_hz = rate_hz_.load(std::memory_order_relaxed);
  return c;
}

}  // namespace c3::comms
