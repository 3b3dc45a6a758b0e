// FrameValidator: one case per rejection reason, the whole-frame vs per-hand split,
// acquisition epochs (re-acquisition, swap, gap, resync), counters and config checks.
#include "c3/comms/validator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

namespace c3::comms {
namespace {

constexpr std::int64_t kDtUs = 9'000;  // a typical Leap interval

CandidateHand good_hand(HandType t, std::int32_t id, double x = 0.0) {
  CandidateHand h;
  h.type = t;
  h.tracking_id = id;
  h.palm_position_mm = {x + (t == HandType::kLeft ? -80.0 : 80.0), 180.0, 10.0};
  h.palm_velocity_mm_s = {100.0, -20.0, 5.0};
  h.palm_normal = {0.0, -1.0, 0.0};
  h.direction = {0.0, 0.0, -1.0};
  h.grab_strength = 0.2;
  h.pinch_strength = 0.1;
  h.confidence = 0.9;
  h.extended_fingers = 5;
  return h;
}

FrameCandidate frame(std::int64_t k, std::initializer_list<CandidateHand> hands) {
  FrameCandidate c;
  c.source_timestamp_us = 1'000'000 + k * kDtUs;
  c.source_frame_id = 500 + k;
  for (const CandidateHand& h : hands) {
    c.hands[c.hand_count++] = h;
  }
  return c;
}

std::int64_t host(std::int64_t k) {
  return 10'000'000'000 + k * kDtUs * 1000;
}

class ValidatorTest : public ::testing::Test {
 protected:
  // Feeds frames 0..n-1 with both hands (ids 1 left, 2 right), all must be accepted.
  void warm_up(int n) {
    for (int k = 0; k < n; ++k) {
      ASSERT_TRUE(
          accept(frame(k, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 2)}), k));
    }
    next_ = n;
  }
  bool accept(const FrameCandidate& c, std::int64_t k) {
    Verdict v;
    {
      test::NoAllocGuard g;
      v = val_.validate(c, host(k), out_);
    }
    last_ = v;
    return v.accepted;
  }
  std::uint64_t rejected(RejectReason r) const { return val_.counters().rejected(r); }

  FrameValidator val_;
  HandFrame out_;
  Verdict last_;
  std::int64_t next_ = 0;
};

TEST_F(ValidatorTest, AcceptsAGoodStreamAndSortsHandsByType) {
  warm_up(20);
  // Right hand listed first: the output still has [0] left, [1] right.
  ASSERT_TRUE(
      accept(frame(20, {good_hand(HandType::kRight, 2), good_hand(HandType::kLeft, 1)}), 20));
  EXPECT_TRUE(out_.hand(kin::Hand::kLeft).present);
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).tracking_id, 1);
  EXPECT_EQ(out_.hand(kin::Hand::kRight).tracking_id, 2);
  EXPECT_EQ(out_.sequence, 21U);
  EXPECT_EQ(out_.timestamp_ns, host(20));
  EXPECT_EQ(out_.source_frame_id, 520);
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).acquisition, 1U);  // one track since the start
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).extended_fingers, 5);
  EXPECT_FLOAT_EQ(out_.hand(kin::Hand::kRight).confidence, 0.9F);
  const ValidatorCounters c = val_.counters();
  EXPECT_EQ(c.frames_accepted, 21U);
  EXPECT_EQ(c.frames_rejected, 0U);
  EXPECT_EQ(c.hands_rejected, 0U);
  EXPECT_EQ(c.acquisitions, 2U);
  EXPECT_NEAR(c.rate_hz, 1e6 / kDtUs, 1.0);
}

TEST_F(ValidatorTest, RejectedFrameLeavesOutputAndSequenceUnchanged) {
  warm_up(3);
  const HandFrame before = out_;
  EXPECT_FALSE(accept(frame(1, {good_hand(HandType::kLeft, 1)}), 3));  // time went back
  EXPECT_EQ(out_.sequence, before.sequence);
  ASSERT_TRUE(accept(frame(3, {good_hand(HandType::kLeft, 1)}), 4));
  EXPECT_EQ(out_.sequence, before.sequence + 1);
}

// --- whole-frame reasons ----------------------------------------------------------------

TEST_F(ValidatorTest, TimestampBackwardsRepeatedAndJump) {
  warm_up(5);
  auto c = frame(5, {good_hand(HandType::kLeft, 1)});
  c.source_timestamp_us = frame(3, {}).source_timestamp_us;
  EXPECT_FALSE(accept(c, 5));
  EXPECT_EQ(last_.frame_reason, RejectReason::kTimestampBackwards);
  c.source_timestamp_us = frame(4, {}).source_timestamp_us;
  EXPECT_FALSE(accept(c, 6));
  EXPECT_EQ(last_.frame_reason, RejectReason::kTimestampRepeated);
  c.source_timestamp_us = frame(4, {}).source_timestamp_us + 5'000'000;  // 5 s ahead
  EXPECT_FALSE(accept(c, 7));
  EXPECT_EQ(last_.frame_reason, RejectReason::kTimestampJump);
  EXPECT_EQ(rejected(RejectReason::kTimestampBackwards), 1U);
  EXPECT_EQ(rejected(RejectReason::kTimestampRepeated), 1U);
  EXPECT_EQ(rejected(RejectReason::kTimestampJump), 1U);
  EXPECT_TRUE(is_whole_frame(RejectReason::kTimestampJump));
  // The stream goes on from its last good frame.
  EXPECT_TRUE(accept(frame(5, {good_hand(HandType::kLeft, 1)}), 8));
}

TEST_F(ValidatorTest, IntervalTooShortIsAFloodNotAResync) {
  warm_up(5);
  for (int i = 0; i < 10; ++i) {
    auto c = frame(4, {good_hand(HandType::kLeft, 1)});
    c.source_timestamp_us += 500 + i;  // 0.5 ms after the last: 2 kHz
    c.source_frame_id = 600 + i;
    EXPECT_FALSE(accept(c, 5 + i));
    EXPECT_EQ(last_.frame_reason, RejectReason::kIntervalTooShort);
  }
  EXPECT_EQ(rejected(RejectReason::kIntervalTooShort), 10U);
  EXPECT_EQ(val_.counters().resyncs, 0U);
}

TEST_F(ValidatorTest, FrameIdMustIncrease) {
  warm_up(5);
  auto c = frame(5, {good_hand(HandType::kLeft, 1)});
  c.source_frame_id = frame(4, {}).source_frame_id;
  EXPECT_FALSE(accept(c, 5));
  EXPECT_EQ(last_.frame_reason, RejectReason::kFrameIdNotIncreasing);
}

TEST_F(ValidatorTest, HostTimeMustIncrease) {
  warm_up(5);
  Verdict v;
  {
    test::NoAllocGuard g;
    v = val_.validate(frame(5, {good_hand(HandType::kLeft, 1)}), host(3), out_);
  }
  EXPECT_FALSE(v.accepted);
  EXPECT_EQ(v.frame_reason, RejectReason::kHostTimeBackwards);
}

TEST_F(ValidatorTest, SmoothedRateOutOfRange) {
  ValidatorConfig cfg;
  cfg.rate_window = 4;
  cfg.min_rate_hz = 50.0;  // the stream below runs at ~33 Hz
  FrameValidator v(cfg);
  HandFrame out;
  int rejected_rate = 0;
  for (int k = 0; k < 12; ++k) {
    FrameCandidate c = frame(0, {good_hand(HandType::kLeft, 1)});
    c.source_timestamp_us = 1'000'000 + k * 30'000;
    c.source_frame_id = 10 + k;
    const Verdict r = v.validate(c, host(k * 4), out);
    if (!r.accepted) {
      EXPECT_EQ(r.frame_reason, RejectReason::kRateOutOfRange);
      ++rejected_rate;
    }
  }
  EXPECT_GT(rejected_rate, 0);
  EXPECT_EQ(v.counters().rejected(RejectReason::kRateOutOfRange),
            static_cast<std::uint64_t>(rejected_rate));
  EXPECT_NEAR(v.counters().rate_hz, 33.3, 0.5);
}

TEST_F(ValidatorTest, ClockRestartIsFollowedAfterResyncFrames) {
  warm_up(10);
  const std::uint32_t epoch_before = out_.hand(kin::Hand::kLeft).acquisition;
  // The tracker restarted: its clock and frame ids start again from small values.
  int accepted_at = -1;
  for (int i = 0; i < 5 && accepted_at < 0; ++i) {
    FrameCandidate c = frame(0, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 2)});
    c.source_timestamp_us = 1000 + i * kDtUs;
    c.source_frame_id = 1 + i;
    if (accept(c, 10 + i)) {
      accepted_at = i;
    } else {
      EXPECT_EQ(last_.frame_reason, RejectReason::kTimestampBackwards);
    }
  }
  EXPECT_EQ(accepted_at, val_.config().resync_frames - 1);
  EXPECT_EQ(val_.counters().resyncs, 1U);
  EXPECT_GT(out_.hand(kin::Hand::kLeft).acquisition, epoch_before);  // clutch re-captures
}

TEST_F(ValidatorTest, GapIsAcceptedButStartsNewEpochs) {
  warm_up(10);
  const std::uint32_t e = out_.hand(kin::Hand::kRight).acquisition;
  auto c = frame(10, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 2)});
  c.source_timestamp_us += 200'000;  // 200 ms without frames
  ASSERT_TRUE(accept(c, 40));
  EXPECT_EQ(val_.counters().gaps, 1U);
  EXPECT_EQ(out_.hand(kin::Hand::kRight).acquisition, e + 1);
}

TEST_F(ValidatorTest, MarkDiscontinuityRestartsTimingAndEpochs) {
  warm_up(10);
  const std::uint32_t e = out_.hand(kin::Hand::kLeft).acquisition;
  val_.mark_discontinuity();
  auto c = frame(0, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 2)});
  c.source_timestamp_us = 42;  // a new service clock: no resync needed after a reconnect
  c.source_frame_id = 1;
  ASSERT_TRUE(accept(c, 11));
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).acquisition, e + 1);
  EXPECT_EQ(val_.counters().discontinuities, 1U);
}

// --- per-hand reasons -------------------------------------------------------------------

struct HandCase {
  const char* name;
  RejectReason reason;
  void (*spoil)(CandidateHand&);
};

class HandReasonTest : public ValidatorTest, public ::testing::WithParamInterface<HandCase> {};

TEST_P(HandReasonTest, DropsOnlyThatHand) {
  warm_up(5);
  CandidateHand bad = good_hand(HandType::kLeft, 1);
  GetParam().spoil(bad);
  ASSERT_TRUE(accept(frame(5, {bad, good_hand(HandType::kRight, 2)}), 5));
  EXPECT_EQ(last_.hands_rejected, 1);
  EXPECT_FALSE(out_.hand(kin::Hand::kLeft).present);
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(rejected(GetParam().reason), 1U) << to_string(GetParam().reason);
  EXPECT_FALSE(is_whole_frame(GetParam().reason));
  EXPECT_EQ(val_.counters().hands_rejected, 1U);
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

INSTANTIATE_TEST_SUITE_P(
    Reasons, HandReasonTest,
    ::testing::Values(HandCase{"nan_position", RejectReason::kNonFinite,
                               [](CandidateHand& h) { h.palm_position_mm[1] = kNaN; }},
                      HandCase{"inf_velocity", RejectReason::kNonFinite,
                               [](CandidateHand& h) { h.palm_velocity_mm_s[0] = kInf; }},
                      HandCase{"nan_normal", RejectReason::kNonFinite,
                               [](CandidateHand& h) { h.palm_normal[2] = kNaN; }},
                      HandCase{"nan_confidence", RejectReason::kNonFinite,
                               [](CandidateHand& h) { h.confidence = kNaN; }},
                      HandCase{"position_far", RejectReason::kPositionOutOfRange,
                               [](CandidateHand& h) { h.palm_position_mm[0] = 5000.0; }},
                      HandCase{"position_below", RejectReason::kPositionOutOfRange,
                               [](CandidateHand& h) { h.palm_position_mm[1] = -500.0; }},
                      HandCase{"velocity", RejectReason::kVelocityOutOfRange,
                               [](CandidateHand& h) {
                                 h.palm_velocity_mm_s = {4000.0, 4000.0, 0.0};
                               }},
                      HandCase{"normal_long", RejectReason::kNormalNotUnit,
                               [](CandidateHand& h) {
                                 h.palm_normal = {0.0, -1.1, 0.0};
                               }},
                      HandCase{"normal_zero", RejectReason::kNormalNotUnit,
                               [](CandidateHand& h) {
                                 h.palm_normal = {0.0, 0.0, 0.0};
                               }},
                      HandCase{"direction_short", RejectReason::kDirectionNotUnit,
                               [](CandidateHand& h) {
                                 h.direction = {0.0, 0.0, -0.9};
                               }},
                      HandCase{"not_perpendicular", RejectReason::kNotPerpendicular,
                               [](CandidateHand& h) {
                                 h.direction = {0.0, -std::sqrt(0.5), -std::sqrt(0.5)};
                               }},
                      HandCase{"grab", RejectReason::kStrengthOutOfRange,
                               [](CandidateHand& h) { h.grab_strength = 1.5; }},
                      HandCase{"pinch", RejectReason::kStrengthOutOfRange,
                               [](CandidateHand& h) { h.pinch_strength = -0.2; }},
                      HandCase{"confidence", RejectReason::kStrengthOutOfRange,
                               [](CandidateHand& h) { h.confidence = 2.0; }},
                      HandCase{"fingers", RejectReason::kFingerCountOutOfRange,
                               [](CandidateHand& h) { h.extended_fingers = 6; }},
                      HandCase{"tracking_id", RejectReason::kBadTrackingId,
                               [](CandidateHand& h) { h.tracking_id = -3; }},
                      HandCase{"type", RejectReason::kUnknownHandType,
                               [](CandidateHand& h) { h.type = HandType::kUnknown; }},
                      HandCase{"jump", RejectReason::kPositionJump,
                               [](CandidateHand& h) { h.palm_position_mm[0] += 200.0; }}),
    [](const ::testing::TestParamInfo<HandCase>& i) { return std::string(i.param.name); });

TEST_F(ValidatorTest, LowConfidenceWhenConfigured) {
  ValidatorConfig cfg;
  cfg.min_confidence = 0.5;
  FrameValidator v(cfg);
  HandFrame out;
  CandidateHand h = good_hand(HandType::kRight, 2);
  h.confidence = 0.3;
  ASSERT_TRUE(v.validate(frame(0, {h}), host(0), out).accepted);
  EXPECT_FALSE(out.hand(kin::Hand::kRight).present);
  EXPECT_EQ(v.counters().rejected(RejectReason::kLowConfidence), 1U);
}

TEST_F(ValidatorTest, TwoHandsOfOneTypeAreBothDropped) {
  warm_up(5);
  ASSERT_TRUE(accept(frame(5, {good_hand(HandType::kLeft, 1), good_hand(HandType::kLeft, 7, 30.0),
                               good_hand(HandType::kRight, 2)}),
                     5));
  EXPECT_FALSE(out_.hand(kin::Hand::kLeft).present);
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(rejected(RejectReason::kDuplicateHandType), 2U);
  EXPECT_EQ(last_.hands_rejected, 2);
}

TEST_F(ValidatorTest, TwoHandsWithOneIdAreBothDropped) {
  warm_up(5);
  ASSERT_TRUE(accept(frame(5, {good_hand(HandType::kLeft, 9), good_hand(HandType::kRight, 9)}), 5));
  EXPECT_FALSE(out_.hand(kin::Hand::kLeft).present);
  EXPECT_FALSE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(rejected(RejectReason::kDuplicateTrackingId), 2U);
}

TEST_F(ValidatorTest, ChangedTrackingIdIsAReacquisition) {
  warm_up(5);
  const std::uint32_t e = out_.hand(kin::Hand::kRight).acquisition;
  // A new id may appear anywhere: no jump check across tracks.
  ASSERT_TRUE(
      accept(frame(5, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 33, 150.0)}), 5));
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(out_.hand(kin::Hand::kRight).tracking_id, 33);
  EXPECT_EQ(out_.hand(kin::Hand::kRight).acquisition, e + 1);
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).acquisition, 1U);  // untouched
  EXPECT_EQ(last_.hands_rejected, 0);
}

TEST_F(ValidatorTest, LostAndFoundWithTheSameIdKeepsTheEpoch) {
  warm_up(5);
  ASSERT_TRUE(accept(frame(5, {good_hand(HandType::kLeft, 1)}), 5));  // right hand not seen
  ASSERT_TRUE(accept(frame(6, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 2)}), 6));
  EXPECT_EQ(out_.hand(kin::Hand::kRight).acquisition, 1U);
}

TEST_F(ValidatorTest, LeftRightSwapIsRejectedThenReacquired) {
  warm_up(5);
  // The tracker relabels both hands: id 1 (was left) now "right", id 2 now "left".
  CandidateHand l = good_hand(HandType::kLeft, 2);
  CandidateHand r = good_hand(HandType::kRight, 1);
  ASSERT_TRUE(accept(frame(5, {l, r}), 5));
  EXPECT_FALSE(out_.hand(kin::Hand::kLeft).present);
  EXPECT_FALSE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(rejected(RejectReason::kHandSwap), 2U);
  // The labels stay: both hands are new tracks now (new epochs, clutch re-captures).
  ASSERT_TRUE(accept(frame(6, {l, r}), 6));
  EXPECT_TRUE(out_.hand(kin::Hand::kLeft).present);
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).tracking_id, 2);
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).acquisition, 2U);
  EXPECT_EQ(out_.hand(kin::Hand::kRight).acquisition, 2U);
}

TEST_F(ValidatorTest, OneHandSwapWhileTheOtherIsAbsent) {
  for (int k = 0; k < 5; ++k) {
    ASSERT_TRUE(accept(frame(k, {good_hand(HandType::kLeft, 4)}), k));
  }
  ASSERT_TRUE(accept(frame(5, {good_hand(HandType::kRight, 4)}), 5));
  EXPECT_FALSE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(rejected(RejectReason::kHandSwap), 1U);
  ASSERT_TRUE(accept(frame(6, {good_hand(HandType::kRight, 4)}), 6));
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
}

// Hands without a type (Leap protocols v1 to v5): validator_stages::infer_types.
CandidateHand untyped(std::int32_t id, double x_mm) {
  CandidateHand h = good_hand(HandType::kLeft, id);
  h.type = HandType::kUntyped;
  h.palm_position_mm[0] = x_mm;
  return h;
}

HandType inferred(FrameCandidate c, std::array<std::int32_t, kin::kHands> ids, std::size_t i) {
  validator_stages::infer_types(c, c.hand_count, ids);
  return c.hands[i].type;
}

TEST(InferTypes, TwoNewHandsBySideOfEachOther) {
  const FrameCandidate c = frame(0, {untyped(5, 40.0), untyped(6, -10.0)});
  EXPECT_EQ(inferred(c, {-1, -1}, 0), HandType::kRight);
  EXPECT_EQ(inferred(c, {-1, -1}, 1), HandType::kLeft);
  // Both on the same side of the device: still one left, one right.
  const FrameCandidate d = frame(0, {untyped(5, 140.0), untyped(6, 60.0)});
  EXPECT_EQ(inferred(d, {-1, -1}, 0), HandType::kRight);
  EXPECT_EQ(inferred(d, {-1, -1}, 1), HandType::kLeft);
}

TEST(InferTypes, TrackedHandsKeepTheirSidesThroughACrossing) {
  // ids 5 left, 6 right; now 5 is right of 6.
  const FrameCandidate c = frame(0, {untyped(5, 40.0), untyped(6, -10.0)});
  EXPECT_EQ(inferred(c, {5, 6}, 0), HandType::kLeft);
  EXPECT_EQ(inferred(c, {5, 6}, 1), HandType::kRight);
  // Only one of them tracked: by position (the tracked one may have been a lone guess).
  EXPECT_EQ(inferred(c, {5, -1}, 0), HandType::kRight);
  EXPECT_EQ(inferred(c, {5, -1}, 1), HandType::kLeft);
}

TEST(InferTypes, OneHandByTrackElseBySideOfTheDevice) {
  EXPECT_EQ(inferred(frame(0, {untyped(5, -30.0)}), {-1, -1}, 0), HandType::kLeft);
  EXPECT_EQ(inferred(frame(0, {untyped(5, 30.0)}), {-1, -1}, 0), HandType::kRight);
  EXPECT_EQ(inferred(frame(0, {untyped(5, 0.0)}), {-1, -1}, 0), HandType::kRight);
  // Tracked on the left: stays left wherever it goes.
  EXPECT_EQ(inferred(frame(0, {untyped(5, 200.0)}), {5, 6}, 0), HandType::kLeft);
  EXPECT_EQ(inferred(frame(0, {untyped(6, -200.0)}), {5, 6}, 0), HandType::kRight);
}

TEST(InferTypes, TypedHandsHoldTheirSide) {
  const FrameCandidate c = frame(0, {good_hand(HandType::kLeft, 1), untyped(5, -300.0)});
  EXPECT_EQ(inferred(c, {-1, -1}, 0), HandType::kLeft);
  EXPECT_EQ(inferred(c, {-1, -1}, 1), HandType::kRight);
  // Both sides typed: an untyped third hand stays untyped.
  const FrameCandidate d =
      frame(0, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 2), untyped(5, 0.0)});
  EXPECT_EQ(inferred(d, {-1, -1}, 2), HandType::kUntyped);
  // A typed "unknown" is not inferred.
  CandidateHand u = untyped(5, 0.0);
  u.type = HandType::kUnknown;
  EXPECT_EQ(inferred(frame(0, {u}), {-1, -1}, 0), HandType::kUnknown);
}

TEST(InferTypes, ThreeUntypedHandsTheMiddleOneIsDropped) {
  const FrameCandidate c = frame(0, {untyped(5, 0.0), untyped(6, -100.0), untyped(7, 100.0)});
  EXPECT_EQ(inferred(c, {-1, -1}, 0), HandType::kUntyped);
  EXPECT_EQ(inferred(c, {-1, -1}, 1), HandType::kLeft);
  EXPECT_EQ(inferred(c, {-1, -1}, 2), HandType::kRight);
}

TEST_F(ValidatorTest, UntypedStreamIsTrackedAndAGuessedSideIsCorrected) {
  // A lone hand at x > 0 is taken for the right one...
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(accept(frame(k, {untyped(5, 20.0)}), k));
    EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  }
  // ...and keeps that side while it moves over to x < 0.
  ASSERT_TRUE(accept(frame(3, {untyped(5, -5.0)}), 3));
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  EXPECT_FALSE(out_.hand(kin::Hand::kLeft).present);
  // A second hand appears right of it: it was the left hand after all. Its side changes,
  // which is a swap (dropped once, then a new track: the clutch re-captures).
  ASSERT_TRUE(accept(frame(4, {untyped(5, -5.0), untyped(9, 120.0)}), 4));
  EXPECT_EQ(rejected(RejectReason::kHandSwap), 1U);
  EXPECT_TRUE(out_.hand(kin::Hand::kRight).present);
  EXPECT_EQ(out_.hand(kin::Hand::kRight).tracking_id, 9);
  ASSERT_TRUE(accept(frame(5, {untyped(5, -5.0), untyped(9, 120.0)}), 5));
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).tracking_id, 5);
  EXPECT_EQ(out_.hand(kin::Hand::kRight).tracking_id, 9);
  EXPECT_EQ(rejected(RejectReason::kUnknownHandType), 0U);
}

TEST_F(ValidatorTest, PersistentJumpBecomesANewTrack) {
  warm_up(5);
  const std::uint32_t e = out_.hand(kin::Hand::kLeft).acquisition;
  int accepted_at = -1;
  for (int i = 0; i < 5 && accepted_at < 0; ++i) {
    ASSERT_TRUE(accept(frame(5 + i, {good_hand(HandType::kLeft, 1, 300.0)}), 5 + i));
    if (out_.hand(kin::Hand::kLeft).present) {
      accepted_at = i;
    }
  }
  EXPECT_EQ(accepted_at, val_.config().resync_frames - 1);
  EXPECT_EQ(rejected(RejectReason::kPositionJump),
            static_cast<std::uint64_t>(val_.config().resync_frames - 1));
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).acquisition, e + 1);
}

TEST_F(ValidatorTest, AcquisitionHintChangeIsAReacquisition) {
  warm_up(2);
  CandidateHand h = good_hand(HandType::kLeft, 1);
  h.acquisition_hint = 7;
  ASSERT_TRUE(accept(frame(2, {h}), 2));
  const std::uint32_t e = out_.hand(kin::Hand::kLeft).acquisition;
  ASSERT_TRUE(accept(frame(3, {h}), 3));
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).acquisition, e);
  h.acquisition_hint = 8;  // the upstream validator started a new track
  ASSERT_TRUE(accept(frame(4, {h}), 4));
  EXPECT_EQ(out_.hand(kin::Hand::kLeft).acquisition, e + 1);
}

// --- a source clock that runs faster than real time (issue 15) ------------------------

std::uint64_t clock_fast_rejections(const FrameValidator& v) {
  for (std::size_t i = 0; i < kRejectReasonCount; ++i) {
    if (std::string(to_string(static_cast<RejectReason>(i))) == "source_clock_fast") {
      return v.counters().by_reason[i];
    }
  }
  return 0;  // no such reason
}

// Frames with the recorded 9 ms spacing of their source timestamps, arriving at host time
// host_ns(k).
template <class HostNs>
int feed_stream(FrameValidator& v, int from, int to, HostNs host_ns, int* accepted_last = nullptr,
                int last_n = 0) {
  int accepted = 0;
  HandFrame out;
  for (int k = from; k < to; ++k) {
    const FrameCandidate c = frame(k, {good_hand(HandType::kRight, 2)});
    Verdict r;
    {
      test::NoAllocGuard g;
      r = v.validate(c, host_ns(k), out);
    }
    accepted += r.accepted ? 1 : 0;
    if (accepted_last != nullptr && k >= to - last_n) {
      *accepted_last += r.accepted ? 1 : 0;
    }
  }
  return accepted;
}

// A flood at 30x the recorded rate with the recorded timestamps: on main every frame was
// accepted (the source-time rate and intervals are normal) and the arms followed a
// fast-forward. Only the first max_source_lead_us (250 ms) of source time gets through.
TEST(ValidatorClockRate, AFloodAtThirtyTimesRealTimeIsRejected) {
  FrameValidator v;
  const int accepted =
      feed_stream(v, 0, 600, [](int k) { return 10'000'000'000 + k * kDtUs * 1000 / 30; });
  // About 30 frames against the anchor, and about as many again at the start of the
  // second bucket (W/32 = 31 ms), whose reference is the first bucket's newest frame.
  const int per_lead = 1 + 250'000 / (kDtUs - kDtUs / 30) + 1;
  EXPECT_LE(accepted, 2 * per_lead);
  EXPECT_GE(clock_fast_rejections(v), 600U - 2U * static_cast<unsigned>(per_lead));
  EXPECT_EQ(v.counters().frames_rejected, 600U - static_cast<std::uint64_t>(accepted));
}

// A real-time stream with arrival jitter (up to 40 ms late) and a 200 ms burst (frames held
// back by the network and delivered at once) loses nothing.
TEST(ValidatorClockRate, JitterAndShortBurstsAreAccepted) {
  FrameValidator v;
  std::uint64_t seed = 12345;
  auto host_ns = [&seed](int k) {
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    const std::int64_t jitter_ns = static_cast<std::int64_t>((seed >> 33) % 40'000'000);
    std::int64_t t = 10'000'000'000 + static_cast<std::int64_t>(k) * kDtUs * 1000 + jitter_ns;
    if (k >= 300 && k < 322) {  // held back until frame 322 would have arrived
      t = 10'000'000'000 + 322LL * kDtUs * 1000 + (k - 300) * 10'000;
    }
    return t;
  };
  // The jitter is drawn so that host times still increase (40 ms > one 9 ms interval would
  // not): keep them monotonic as a real receiver's are.
  std::int64_t last = 0;
  auto mono = [&](int k) {
    last = std::max(last + 1000, host_ns(k));
    return last;
  };
  EXPECT_EQ(feed_stream(v, 0, 1000, mono), 1000);
  EXPECT_EQ(clock_fast_rejections(v), 0U);
}

// A source that ran ahead and then continues at real time is followed again once the
// fast part is older than source_lead_window_us (1 s); a stall followed by a long burst
// likewise.
TEST(ValidatorClockRate, RecoversOneWindowAfterTheFastPart) {
  FrameValidator v;
  // 100 frames at real time, 200 at 30x, then real time again.
  std::int64_t t = 10'000'000'000;
  auto host_ns = [&t](int k) {
    t += (k >= 100 && k < 300) ? kDtUs * 1000 / 30 : kDtUs * 1000;
    return t;
  };
  int last_accepted = 0;
  feed_stream(v, 0, 700, host_ns, &last_accepted, 250);
  EXPECT_GT(clock_fast_rejections(v), 150U);
  EXPECT_EQ(last_accepted, 250);  // the last 2.25 s (> 1 s after the flood) all accepted
}

// A receiver or network stall longer than max_source_lead_us (here 600 ms, frames then
// delivered at once) followed by real-time frames is not a fast source: the stalled frames
// arrived late, the later ones on time. Referenced to the most delayed frame (the first
// version of this check), every frame for a window after the stall was refused.
TEST(ValidatorClockRate, AStallLongerThanTheLeadIsNotAFastSource) {
  FrameValidator v;
  constexpr std::int64_t kT0 = 10'000'000'000;
  auto host_ns = [](int k) {
    const std::int64_t on_time = kT0 + static_cast<std::int64_t>(k) * kDtUs * 1000;
    const std::int64_t stall_end = kT0 + 300LL * kDtUs * 1000 + 600'000'000;
    if (on_time >= kT0 + 300LL * kDtUs * 1000 && on_time < stall_end) {
      return stall_end + (k - 300) * 20'000;  // held back, then delivered in a burst
    }
    return on_time;
  };
  std::int64_t last = 0;
  auto mono = [&](int k) {
    last = std::max(last + 1000, host_ns(k));
    return last;
  };
  EXPECT_EQ(feed_stream(v, 0, 800, mono), 800);
  EXPECT_EQ(clock_fast_rejections(v), 0U);
}

TEST(ValidatorClockRate, ScaleAndOffAreHonoured) {
  // A replay at speed 2 runs its source clock twice as fast as real time: with the scale
  // the replay source sets, nothing is rejected; without it, it is.
  auto twice = [](int k) { return 10'000'000'000 + k * kDtUs * 1000 / 2; };
  ValidatorConfig scaled;
  scaled.source_time_scale = 2.0;
  FrameValidator a(scaled);
  EXPECT_EQ(feed_stream(a, 0, 400, twice), 400);
  FrameValidator b;
  EXPECT_LT(feed_stream(b, 0, 400, twice), 100);
  ValidatorConfig off;
  off.max_source_lead_us = 0;
  FrameValidator c(off);
  EXPECT_EQ(feed_stream(c, 0, 400, [](int k) { return 10'000'000'000 + k * 1000; }), 400);
  ValidatorConfig bad;
  bad.source_lead_window_us = 0;
  ASSERT_FALSE(bad.validate().ok());
  EXPECT_NE(bad.validate().message().find("input.validation.source_lead_window_ms"),
            std::string::npos);
}

// The lead is host time: a replay at 3x whose receiver falls 150 ms behind (a loaded host)
// and catches up frame by frame is accepted, as a live stream would be, where measuring the
// lead in source time made it 450 ms and rejected a third of a second of frames. A source
// 30 % faster than its scale is still refused.
TEST(ValidatorClockRate, TheLeadIsHostTimeAtAnyScale) {
  constexpr std::int64_t kT0 = 10'000'000'000;
  constexpr std::int64_t kHostDtNs = kDtUs * 1000 / 3;
  auto late_then_catching_up = [&](int k) {
    const std::int64_t on_time = kT0 + k * kHostDtNs;
    const int behind = k - 100;  // 150 ms late at frame 100, on time again at frame 200
    return behind >= 0 && behind < 100 ? on_time + (100 - behind) * 1'500'000 : on_time;
  };
  ValidatorConfig scaled;
  scaled.source_time_scale = 3.0;
  FrameValidator v(scaled);
  std::int64_t last = 0;
  EXPECT_EQ(feed_stream(v, 0, 600,
                        [&](int k) {
                          last = std::max(last + 1000, late_then_catching_up(k));
                          return last;
                        }),
            600);
  EXPECT_EQ(clock_fast_rejections(v), 0U);
  FrameValidator fast(scaled);
  EXPECT_LT(
      feed_stream(fast, 0, 1200, [&](int k) { return kT0 + k * kDtUs * 1000 * 10 / 39; }),  // 3.9x
      450);  // about the first 0.83 s of host time: 361 frames
  EXPECT_GT(clock_fast_rejections(fast), 700U);
}

TEST(ValidatorConfig, DefaultsAreValidAndBadValuesNamed) {
  EXPECT_TRUE(ValidatorConfig{}.validate().ok());
  ValidatorConfig c;
  c.max_speed_mm_s = -1.0;
  ASSERT_FALSE(c.validate().ok());
  EXPECT_NE(c.validate().message().find("input.validation.max_speed_mm_s"), std::string::npos);
  c = ValidatorConfig{};
  c.position_min_mm[2] = 900.0;
  EXPECT_NE(c.validate().message().find("position_min_mm"), std::string::npos);
  c = ValidatorConfig{};
  c.max_rate_hz = 10.0;  // below min_rate_hz
  EXPECT_NE(c.validate().message().find("max_rate_hz"), std::string::npos);
  c = ValidatorConfig{};
  c.gap_interval_us = 1000;
  EXPECT_NE(c.validate().message().find("gap_interval_ms"), std::string::npos);
  c = ValidatorConfig{};
  c.resync_frames = 0;
  EXPECT_NE(c.validate().message().find("resync_frames"), std::string::npos);
  c = ValidatorConfig{};
  c.unit_tolerance = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(c.validate().ok());
}

TEST(ValidatorNames, EveryReasonHasAName) {
  for (std::size_t i = 0; i < kRejectReasonCount; ++i) {
    EXPECT_STRNE(to_string(static_cast<RejectReason>(i)), "unknown") << i;
  }
}

TEST(ValidatorCheckFrame, FindsBadFieldsInAPublishedFrame) {
  HandFrame f;
  f.hands[1].present = true;
  f.hands[1].tracking_id = 3;
  f.hands[1].palm_position_mm = {0.0, 200.0, 0.0};
  EXPECT_EQ(FrameValidator::check_frame(f, {}), RejectReason::kNone);
  f.hands[1].palm_normal = {0.0, 0.0, -1.0};  // parallel to direction
  EXPECT_EQ(FrameValidator::check_frame(f, {}), RejectReason::kNotPerpendicular);
}

// --- the stages of validate(), one by one ------------------------------------------------

namespace st = validator_stages;

TEST(ValidatorStages, MarkDuplicatesMarksBothOfOneTypeThenOneId) {
  FrameCandidate c = frame(0, {good_hand(HandType::kLeft, 1), good_hand(HandType::kLeft, 2),
                               good_hand(HandType::kRight, 3), good_hand(HandType::kRight, 3)});
  st::HandReasons reason{};
  reason[1] = RejectReason::kNonFinite;  // a field error is kept, not overwritten
  st::mark_duplicates(c, c.hand_count, reason);
  EXPECT_EQ(reason[0], RejectReason::kDuplicateHandType);
  EXPECT_EQ(reason[1], RejectReason::kNonFinite);
  // Same type and same id: the type is named.
  EXPECT_EQ(reason[2], RejectReason::kDuplicateHandType);
  EXPECT_EQ(reason[3], RejectReason::kDuplicateHandType);

  c = frame(0, {good_hand(HandType::kLeft, 7), good_hand(HandType::kRight, 7)});
  reason = {};
  st::mark_duplicates(c, c.hand_count, reason);
  EXPECT_EQ(reason[0], RejectReason::kDuplicateTrackingId);
  EXPECT_EQ(reason[1], RejectReason::kDuplicateTrackingId);

  c = frame(0, {good_hand(HandType::kLeft, 1), good_hand(HandType::kRight, 2)});
  reason = {};
  st::mark_duplicates(c, c.hand_count, reason);
  EXPECT_EQ(reason[0], RejectReason::kNone);
  EXPECT_EQ(reason[1], RejectReason::kNone);
  // Only the first n hands count.
  c = frame(0, {good_hand(HandType::kLeft, 1), good_hand(HandType::kLeft, 2)});
  reason = {};
  st::mark_duplicates(c, 1, reason);
  EXPECT_EQ(reason[0], RejectReason::kNone);
}

TEST(ValidatorStages, AssignSlotsSortsByTypeAndSkipsRejected) {
  const FrameCandidate c =
      frame(0, {good_hand(HandType::kRight, 2), good_hand(HandType::kLeft, 1)});
  st::HandReasons reason{};
  EXPECT_EQ(st::assign_slots(c, c.hand_count, reason), (std::array<int, kin::kHands>{1, 0}));
  reason[0] = RejectReason::kLowConfidence;
  EXPECT_EQ(st::assign_slots(c, c.hand_count, reason), (std::array<int, kin::kHands>{1, -1}));
  EXPECT_EQ(st::assign_slots(c, 0, reason), (std::array<int, kin::kHands>{-1, -1}));
}

TEST(ValidatorStages, IntervalAverageStartsWithTheFirstInterval) {
  EXPECT_EQ(st::next_interval_ema_us(123.0, 0, 9000.0, 10), 9000.0);
  EXPECT_DOUBLE_EQ(st::next_interval_ema_us(9000.0, 1, 10000.0, 10), 9100.0);
  EXPECT_DOUBLE_EQ(st::next_interval_ema_us(9000.0, 5, 10000.0, 1), 10000.0);
}

TEST(ValidatorStages, RateIsJudgedOnlyAfterAFullWindow) {
  ValidatorConfig cfg;
  cfg.rate_window = 4;
  cfg.min_rate_hz = 50.0;
  cfg.max_rate_hz = 200.0;
  EXPECT_FALSE(st::rate_out_of_range(10.0, 3, cfg));
  EXPECT_TRUE(st::rate_out_of_range(10.0, 4, cfg));
  EXPECT_TRUE(st::rate_out_of_range(250.0, 4, cfg));
  EXPECT_FALSE(st::rate_out_of_range(50.0, 4, cfg));
  EXPECT_FALSE(st::rate_out_of_range(200.0, 9, cfg));
}

TEST(ValidatorStages, PositionJumpAllowsSpeedTimesTimePlusSlack) {
  ValidatorConfig cfg;
  cfg.max_speed_mm_s = 1000.0;
  cfg.jump_slack_mm = 5.0;
  const Vec3 ref{0.0, 0.0, 0.0};
  // 10 ms at 1 m/s = 10 mm, + 5 mm slack.
  EXPECT_FALSE(st::is_position_jump({0.0, 14.9, 0.0}, ref, 0.010, cfg));
  EXPECT_TRUE(st::is_position_jump({0.0, 15.1, 0.0}, ref, 0.010, cfg));
  // No time passed: the slack alone, against the Euclidean distance (5 mm).
  cfg.jump_slack_mm = 4.9;
  EXPECT_TRUE(st::is_position_jump({3.0, 4.0, 0.0}, ref, 0.0, cfg));
  cfg.jump_slack_mm = 5.1;
  EXPECT_FALSE(st::is_position_jump({3.0, 4.0, 0.0}, ref, 0.0, cfg));
}

TEST(ValidatorStages, HandSwapNeedsTheOtherSlotsId) {
  EXPECT_TRUE(st::is_hand_swap(2, 1, 2));
  EXPECT_FALSE(st::is_hand_swap(2, 2, 2));    // this slot had it too: no swap
  EXPECT_FALSE(st::is_hand_swap(3, 1, 2));    // a new id: a re-acquisition, not a swap
  EXPECT_FALSE(st::is_hand_swap(-1, 1, -1));  // no id on the other side
}

TEST(ValidatorStages, PublishedSampleClampsStrengthsAndFingers) {
  CandidateHand h = good_hand(HandType::kRight, 4);
  h.grab_strength = 1.0000004;
  h.pinch_strength = -0.0000004;
  h.extended_fingers = -1;
  const HandSample o = st::published_sample(h, 17);
  EXPECT_TRUE(o.present);
  EXPECT_EQ(o.tracking_id, 4);
  EXPECT_EQ(o.palm_position_mm, h.palm_position_mm);
  EXPECT_EQ(o.direction, h.direction);
  EXPECT_EQ(o.grab_strength, 1.0F);
  EXPECT_EQ(o.pinch_strength, 0.0F);
  EXPECT_EQ(o.confidence, static_cast<float>(0.9));
  EXPECT_EQ(o.extended_fingers, 0);
  EXPECT_EQ(o.acquisition, 17U);
}

}  // namespace
}  // namespace c3::comms
