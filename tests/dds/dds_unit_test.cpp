// The DDS bridge's parts that need no participant: ROS 2 names, the dds.* checks, the pose
// to palm axes rule and the frame assembly of --input dds:.
#include <cmath>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "c3/comms/dds_bridge.hpp"
#include "c3/comms/dds_source.hpp"
#include "c3/comms/validator.hpp"

namespace c3::comms {
namespace {

TEST(DdsNames, RosNamespacesAndTopics) {
  EXPECT_TRUE(valid_ros_namespace(""));
  EXPECT_TRUE(valid_ros_namespace("/c3"));
  EXPECT_TRUE(valid_ros_namespace("/cell_1/c3"));
  for (const char* bad : {"c3", "/", "/c3/", "//c3", "/1c3", "/c-3", "/a__b", "/c 3"}) {
    EXPECT_FALSE(valid_ros_namespace(bad)) << bad;
  }
  EXPECT_TRUE(valid_ros_topic("hands"));
  EXPECT_TRUE(valid_ros_topic("/tracker/hands"));
  for (const char* bad : {"", "/", "hands/", "9hands", "ha nds", "a//b"}) {
    EXPECT_FALSE(valid_ros_topic(bad)) << bad;
  }
}

TEST(DdsNames, DdsTopicHasTheRtPrefix) {
  EXPECT_EQ(dds_topic_name("", "joint_states"), "rt/joint_states");
  EXPECT_EQ(dds_topic_name("/c3", "joint_states"), "rt/c3/joint_states");
  EXPECT_EQ(dds_topic_name("/c3", "/tracker/hands"), "rt/tracker/hands");
  EXPECT_EQ(dds_joint_name(0), "left_joint_1");
  EXPECT_EQ(dds_joint_name(5), "left_joint_6");
  EXPECT_EQ(dds_joint_name(6), "right_joint_1");
  EXPECT_EQ(dds_joint_name(11), "right_joint_6");
}

TEST(DdsConfigCheck, NamesTheKey) {
  EXPECT_TRUE(DdsConfig{}.validate().ok());
  DdsConfig c;
  c.ros_namespace = "no_slash";
  EXPECT_NE(c.validate().message().find("dds.namespace"), std::string::npos);
  c = DdsConfig{};
  c.state_qos = "best";
  EXPECT_NE(c.validate().message().find("dds.state_qos"), std::string::npos);
  c = DdsConfig{};
  c.domain_id = 233;
  EXPECT_NE(c.validate().message().find("dds.domain_id"), std::string::npos);
  c = DdsConfig{};
  c.input_pair_wait_s = 0.02;
  c.input_hand_timeout_s = 0.01;
  EXPECT_NE(c.validate().message().find("dds.input_hand_timeout_ms"), std::string::npos);
  c = DdsConfig{};
  c.input_frame_id.clear();
  EXPECT_NE(c.validate().message().find("dds.input_frame_id"), std::string::npos);
  EXPECT_EQ(DdsConfig{}.state_ros_qos().reliable, true);
  c = DdsConfig{};
  c.state_qos = "sensor_data";
  EXPECT_EQ(c.state_ros_qos().reliable, false);
  EXPECT_EQ(c.state_ros_qos().depth, 5);
}

void expect_near(const Vec3& a, const Vec3& b) {
  EXPECT_NEAR(a.x, b.x, 1e-12);
  EXPECT_NEAR(a.y, b.y, 1e-12);
  EXPECT_NEAR(a.z, b.z, 1e-12);
}

TEST(DdsPose, IdentityIsTheLeapRestPose) {
  Vec3 n;
  Vec3 d;
  palm_axes(RosQuaternion{}, n, d);
  expect_near(n, {0.0, -1.0, 0.0});
  expect_near(d, {0.0, 0.0, -1.0});
  // 90 deg about +y: the fingers (-z) turn to -x.
  const double h = std::sqrt(0.5);
  palm_axes(RosQuaternion{0.0, h, 0.0, h}, n, d);
  expect_near(n, {0.0, -1.0, 0.0});
  expect_near(d, {-1.0, 0.0, 0.0});
}

TEST(DdsPose, UnitQuaternionCheck) {
  EXPECT_TRUE(unit_quaternion({0.0, 0.0, 0.0, 1.0}));
  EXPECT_TRUE(unit_quaternion({0.0, 0.0, 0.0, 1.0005}));
  EXPECT_FALSE(unit_quaternion({0.0, 0.0, 0.0, 2.0}));
  EXPECT_FALSE(unit_quaternion({0.0, 0.0, 0.0, 0.0}));
  EXPECT_FALSE(unit_quaternion({std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0, 1.0}));
  EXPECT_FALSE(unit_quaternion({std::numeric_limits<double>::infinity(), 0.0, 0.0, 1.0}));
}

constexpr std::int64_t kMs = 1'000'000;

HandPoseSample sample(std::size_t hand, std::int64_t stamp_us, std::int64_t arrival_ns,
                      double x_m = 0.0) {
  HandPoseSample s;
  s.hand = hand;
  s.stamp_us = stamp_us;
  s.arrival_ns = arrival_ns;
  s.position_m = {x_m, 0.2, 0.0};
  return s;
}

const CandidateHand* hand_of(const FrameCandidate& f, HandType t) {
  for (std::size_t i = 0; i < f.hand_count; ++i) {
    if (f.hands[i].type == t) {
      return &f.hands[i];
    }
  }
  return nullptr;
}

// The validator's verdict as DdsSource reports it, here: every hand of f accepted.
HandFrame all_accepted(const FrameCandidate& f) {
  HandFrame out;
  for (std::size_t i = 0; i < f.hand_count; ++i) {
    out.hands[f.hands[i].type == HandType::kLeft ? 0 : 1].present = true;
  }
  return out;
}

// add() and poll() with every frame they make judged accepted (a well-behaved stream).
HandFrameAssembler::Ready add_ok(HandFrameAssembler& a, const HandPoseSample& s) {
  const HandFrameAssembler::Ready r = a.add(s);
  for (std::size_t i = 0; i < r.count; ++i) {
    a.judged(r.frame[i], true, all_accepted(r.frame[i]));
  }
  return r;
}

std::optional<FrameCandidate> poll_ok(HandFrameAssembler& a, std::int64_t now_ns) {
  std::optional<FrameCandidate> f = a.poll(now_ns);
  if (f) {
    a.judged(*f, true, all_accepted(*f));
  }
  return f;
}

TEST(DdsFrames, OneTrackedHandGivesAFramePerSample) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  for (int i = 0; i < 5; ++i) {
    const auto r = add_ok(a, sample(0, 1000 + i * 10'000, i * 10 * kMs, 0.001 * i));
    ASSERT_EQ(r.count, 1U) << i;
    EXPECT_EQ(r.frame[0].hand_count, 1U);
    EXPECT_EQ(r.frame[0].source_timestamp_us, 1000 + i * 10'000);
    EXPECT_EQ(r.frame[0].source_frame_id, i + 1);
    EXPECT_EQ(r.frame[0].hands[0].type, HandType::kLeft);
    EXPECT_NEAR(r.frame[0].hands[0].palm_position_mm.x, 1.0 * i, 1e-9);
    EXPECT_NEAR(r.frame[0].hands[0].palm_normal.y, -1.0, 1e-12);
  }
  EXPECT_EQ(a.deadline_ns(), std::numeric_limits<std::int64_t>::max());
}

TEST(DdsFrames, BothHandsOfOneStampFormOneFrame) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  // The right hand is seen first, alone.
  ASSERT_EQ(add_ok(a, sample(1, 1000, 0)).count, 1U);
  // Then both at stamp 11000: the left waits for the right.
  EXPECT_EQ(add_ok(a, sample(0, 11'000, 10 * kMs)).count, 0U);
  EXPECT_EQ(a.deadline_ns(), 12 * kMs);
  const auto r = add_ok(a, sample(1, 11'000, 10 * kMs + 300'000, 0.01));
  ASSERT_EQ(r.count, 1U);
  EXPECT_EQ(r.frame[0].hand_count, 2U);
  EXPECT_EQ(r.frame[0].source_timestamp_us, 11'000);
  ASSERT_NE(hand_of(r.frame[0], HandType::kRight), nullptr);
  EXPECT_NEAR(hand_of(r.frame[0], HandType::kRight)->palm_position_mm.x, 10.0, 1e-9);
  // 10 mm in 10 ms of stamps: 1000 mm/s.
  EXPECT_NEAR(hand_of(r.frame[0], HandType::kRight)->palm_velocity_mm_s.x, 1000.0, 1e-6);
}

TEST(DdsFrames, PairWaitEndsWithTheOtherHandCarried) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  ASSERT_EQ(add_ok(a, sample(1, 1000, 0, 0.05)).count, 1U);
  EXPECT_EQ(add_ok(a, sample(0, 11'000, 10 * kMs)).count, 0U);
  EXPECT_FALSE(poll_ok(a, 11 * kMs).has_value());  // still waiting
  const auto f = poll_ok(a, 12 * kMs);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->hand_count, 2U);
  ASSERT_NE(hand_of(*f, HandType::kRight), nullptr);
  EXPECT_NEAR(hand_of(*f, HandType::kRight)->palm_position_mm.x, 50.0, 1e-9);  // carried
  // The right hand's late sample of that stamp makes no frame of its own (it would repeat
  // the stamp); it is carried into the next one.
  EXPECT_EQ(add_ok(a, sample(1, 11'000, 13 * kMs, 0.06)).count, 0U);
  const auto r = add_ok(a, sample(0, 21'000, 20 * kMs));
  EXPECT_EQ(r.count, 0U);  // waits for the right hand, which is live
  const auto g = poll_ok(a, 22 * kMs);
  ASSERT_TRUE(g.has_value());
  EXPECT_NEAR(hand_of(*g, HandType::kRight)->palm_position_mm.x, 60.0, 1e-9);
}

TEST(DdsFrames, ANewerStampClosesTheOpenFrame) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  ASSERT_EQ(add_ok(a, sample(1, 1000, 0)).count, 1U);
  EXPECT_EQ(add_ok(a, sample(0, 11'000, 10 * kMs)).count, 0U);
  // The right hand's next sample is already a newer stamp: the open frame goes first.
  const auto r = add_ok(a, sample(1, 21'000, 10 * kMs + 500'000));
  ASSERT_EQ(r.count, 1U);
  EXPECT_EQ(r.frame[0].source_timestamp_us, 11'000);
  EXPECT_EQ(a.deadline_ns(), 10 * kMs + 500'000 + 2 * kMs);  // 21000 waits for the left
}

TEST(DdsFrames, ASilentHandIsLostAndReacquiredWithANewId) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  const auto first = add_ok(a, sample(1, 1000, 0));
  ASSERT_EQ(first.count, 1U);
  const std::int32_t id = first.frame[0].hands[0].tracking_id;
  // 150 ms later the right hand is no longer live: the left's frames do not wait for it.
  const auto r = add_ok(a, sample(0, 151'000, 150 * kMs));
  ASSERT_EQ(r.count, 1U);
  EXPECT_EQ(r.frame[0].hand_count, 1U);
  EXPECT_EQ(hand_of(r.frame[0], HandType::kRight), nullptr);
  // Back: its frame waits for the left hand (live), then carries it.
  EXPECT_EQ(add_ok(a, sample(1, 161'000, 160 * kMs)).count, 0U);
  const auto back = poll_ok(a, 162 * kMs);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->hand_count, 2U);
  ASSERT_NE(hand_of(*back, HandType::kRight), nullptr);
  EXPECT_NE(hand_of(*back, HandType::kRight)->tracking_id, id);
  EXPECT_EQ(hand_of(*back, HandType::kRight)->palm_velocity_mm_s.x, 0.0);
}

TEST(DdsFrames, ANonFinitePositionDoesNotPoisonTheNextVelocity) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  (void)add_ok(a, sample(0, 1000, 0));
  (void)add_ok(a, sample(0, 11'000, 10 * kMs, std::numeric_limits<double>::quiet_NaN()));
  const auto r = add_ok(a, sample(0, 21'000, 20 * kMs, 0.01));
  ASSERT_EQ(r.count, 1U);
  EXPECT_TRUE(std::isfinite(r.frame[0].hands[0].palm_velocity_mm_s.x));
  EXPECT_EQ(r.frame[0].hands[0].palm_velocity_mm_s.x, 0.0);
}

// An assembler driven as DdsSource drives it: every frame through a FrameValidator and the
// verdict back to the assembler, a resync marked as a discontinuity. Explicit stamps and
// arrival times: nothing here reads a clock.
struct Pipeline {
  HandFrameAssembler a{2 * kMs, 100 * kMs, 6};
  FrameValidator v;
  int accepted = 0;
  int refused = 0;
  std::vector<HandFrame> out;

  void judge(const FrameCandidate& f, std::int64_t now_ns) {
    HandFrame h;
    const Verdict vd = v.validate(f, now_ns, h);
    a.judged(f, vd.accepted, h);
    if (vd.accepted) {
      ++accepted;
      out.push_back(h);
    } else {
      ++refused;
    }
  }
  HandFrameAssembler::Ready add(const HandPoseSample& s) {
    const HandFrameAssembler::Ready r = a.add(s);
    if (r.resync) {
      v.mark_discontinuity();
    }
    for (std::size_t i = 0; i < r.count; ++i) {
      judge(r.frame[i], s.arrival_ns);
    }
    return r;
  }
  void poll(std::int64_t now_ns) {
    if (const auto f = a.poll(now_ns)) {
      judge(*f, now_ns);
    }
  }
  [[nodiscard]] std::uint64_t rejected(RejectReason r) const { return v.counters().rejected(r); }
};

// A left-hand sample i of a 100 Hz stream starting at stamp0_us: stamp and arrival agree.
HandPoseSample at(int i, std::int64_t stamp0_us = 1'000'000, double x_m = 0.0,
                  std::size_t hand = 0) {
  return sample(hand, stamp0_us + i * 10'000, i * 10 * kMs, x_m);
}

TEST(DdsRefused, AFarFutureStampIsForgottenOnceRefused) {
  // Issue 30 item 7: one sample 10^6 s ahead froze the input for good (the assembler kept
  // its stamp; no frame was built again).
  Pipeline p;
  for (int i = 0; i < 100; ++i) {
    (void)p.add(at(i));
  }
  HandPoseSample far = at(99);
  far.stamp_us += 1'000'000'000'000;  // 10^6 s
  far.arrival_ns += 5 * kMs;
  (void)p.add(far);
  for (int i = 100; i < 200; ++i) {
    (void)p.add(at(i));
  }
  EXPECT_EQ(p.accepted, 200);
  EXPECT_EQ(p.refused, 1);
  EXPECT_EQ(p.rejected(RejectReason::kTimestampJump), 1U);
  EXPECT_EQ(p.a.resyncs(), 0U);
}

TEST(DdsRefused, ARefusedPositionIsNotTheNextVelocitysReference) {
  // A 2 m teleport and a 1e308 m sample are refused; the good sample after each must not
  // fail the speed check against them (velocity from the last accepted sample).
  Pipeline p;
  int sent = 0;
  for (int i = 0; i < 20; ++i, ++sent) {
    (void)p.add(at(i, 1'000'000, 0.001 * i));
  }
  (void)p.add(at(20, 1'000'000, 2.0));  // 2 m: outside the box
  (void)p.add(at(21, 1'000'000, 0.021));
  (void)p.add(at(22, 1'000'000, 1e308));  // 1e311 mm: not finite
  for (int i = 23; i < 40; ++i) {
    (void)p.add(at(i, 1'000'000, 0.001 * i));
  }
  sent = 40;
  const ValidatorCounters c = p.v.counters();
  EXPECT_EQ(c.rejected(RejectReason::kPositionOutOfRange), 1U);
  EXPECT_EQ(c.rejected(RejectReason::kNonFinite), 1U);
  EXPECT_EQ(c.rejected(RejectReason::kVelocityOutOfRange), 0U);
  EXPECT_EQ(c.hands_accepted, static_cast<std::uint64_t>(sent - 2));
  // Both frames are published with the hand absent; the sample after the teleport moved
  // 2 mm from sample 19 in 20 ms: 100 mm/s.
  ASSERT_EQ(p.out.size(), 40U);
  EXPECT_FALSE(p.out[20].hands[0].present);
  EXPECT_FALSE(p.out[22].hands[0].present);
  EXPECT_NEAR(p.out[21].hands[0].palm_velocity_mm_s.x, 100.0, 1e-6);
  // The teleport never reached a published frame: the published palm moved by at most
  // 2 mm from one present sample to the next.
  double prev = 0.0;
  for (const HandFrame& f : p.out) {
    if (f.hands[0].present) {
      EXPECT_LE(std::abs(f.hands[0].palm_position_mm.x - prev), 2.0 + 1e-9);
      prev = f.hands[0].palm_position_mm.x;
    }
  }
}

TEST(DdsRefused, ARefusedHandIsNotCarriedIntoLaterFrames) {
  Pipeline p;
  for (int i = 0; i < 5; ++i) {
    (void)p.add(at(i, 1'000'000, 0.0, 0));
    (void)p.add(at(i, 1'000'000, 0.0, 1));
  }
  (void)p.add(at(5, 1'000'000, std::numeric_limits<double>::quiet_NaN(), 0));
  (void)p.add(at(5, 1'000'000, 0.0, 1));
  // The left hand is silent (still live) for 3 frames of the right hand: it must not be
  // carried from its refused sample (that would refuse it again in every frame).
  for (int i = 6; i < 9; ++i) {
    (void)p.add(at(i, 1'000'000, 0.0, 1));
    p.poll(i * 10 * kMs + 2 * kMs);
  }
  EXPECT_EQ(p.rejected(RejectReason::kNonFinite), 1U);
  EXPECT_EQ(p.refused, 0);
  ASSERT_EQ(p.out.size(), 9U);
  EXPECT_FALSE(p.out.back().hands[0].present);
  EXPECT_TRUE(p.out.back().hands[1].present);
}

TEST(DdsRefused, AStreamRestartedBelowIsFollowedAfterResyncSamples) {
  // The writer's clock steps back from 1000 s to 10 s (same writer): its samples are stale
  // against what the assembler holds. After 6 of them it starts afresh.
  Pipeline p;
  for (int i = 0; i < 50; ++i) {
    (void)p.add(at(i, 1'000'000'000));
  }
  int stale = 0;
  int resyncs = 0;
  for (int i = 50; i < 100; ++i) {
    const auto r = p.add(at(i, 10'000'000 - 500'000));
    stale += r.stale ? 1 : 0;
    resyncs += r.resync ? 1 : 0;
  }
  EXPECT_EQ(stale, 5);
  EXPECT_EQ(resyncs, 1);
  EXPECT_EQ(p.accepted, 50 + 45);
  EXPECT_EQ(p.refused, 0);
  // A new track: the clutch re-captures instead of following the restart.
  EXPECT_NE(p.out[49].hands[0].tracking_id, p.out[50].hands[0].tracking_id);
  EXPECT_NE(p.out[49].hands[0].acquisition, p.out[50].hands[0].acquisition);
}

TEST(DdsRefused, AFarFutureFirstSampleAcceptedIsLeftBehindAfterResyncSamples) {
  // The first sample of a stream has nothing to be judged against: the validator accepts a
  // far-future one. The real stream after it is followed again after 6 samples.
  Pipeline p;
  HandPoseSample far = at(0);
  far.stamp_us += 1'000'000'000'000;
  (void)p.add(far);
  for (int i = 1; i < 21; ++i) {
    (void)p.add(at(i));
  }
  EXPECT_EQ(p.a.resyncs(), 1U);
  EXPECT_EQ(p.accepted, 1 + 15);
}

TEST(DdsFrames, SamplesBehindTheFrameClockRestartItWithoutAValidator) {
  // The same rule with no verdicts at all (today's callers of add() alone): a frame at a
  // far stamp, then samples below it; frames resume after 6 samples.
  HandFrameAssembler a(2 * kMs, 100 * kMs, 6);
  HandPoseSample far = at(0);
  far.stamp_us += 1'000'000'000'000;
  ASSERT_EQ(add_ok(a, far).count, 1U);
  std::size_t frames = 0;
  for (int i = 1; i < 21; ++i) {
    frames += add_ok(a, at(i)).count;
  }
  EXPECT_EQ(frames, 15U);
}

TEST(DdsRefused, AFloodIsRefusedAndTheStreamGoesOn) {
  // 200 samples 0.1 ms apart (a 10 kHz flood) in the middle of a 100 Hz stream.
  Pipeline p;
  for (int i = 0; i < 50; ++i) {
    (void)p.add(at(i));
  }
  const HandPoseSample last = at(49);
  for (int k = 1; k <= 200; ++k) {
    HandPoseSample f = last;
    f.stamp_us += k * 100;
    f.arrival_ns += k * 100'000;
    (void)p.add(f);
  }
  const int flood_accepted = p.accepted - 50;
  for (int i = 52; i < 100; ++i) {
    (void)p.add(at(i));
  }
  // At most one frame per min_interval (2 ms) of the flood's 20 ms gets through.
  EXPECT_LE(flood_accepted, 10);
  EXPECT_GE(p.rejected(RejectReason::kIntervalTooShort), 190U);
  EXPECT_EQ(p.accepted - 50 - flood_accepted, 48);  // every sample after the flood
}

TEST(DdsSourceSpec, BadTopicsAndKindsAreRefused) {
  std::string err;
  SourceSpec s;
  s.kind = SourceKind::kDds;
  s.topic = "9hands";
  EXPECT_EQ(make_dds_source(s, InputConfig{}, DdsConfig{}, &err), nullptr);
  EXPECT_NE(err.find("not a ROS topic"), std::string::npos);
  s.kind = SourceKind::kUdp;
  EXPECT_EQ(make_dds_source(s, InputConfig{}, DdsConfig{}, &err), nullptr);
  const auto spec = parse_source_spec("dds:", &err);
  EXPECT_FALSE(spec.has_value());
  const auto ok = parse_source_spec("dds:/tracker/hands", &err);
  ASSERT_TRUE(ok.has_value());
  EXPECT_EQ(ok->kind, SourceKind::kDds);
  EXPECT_EQ(ok->topic, "/tracker/hands");
  EXPECT_EQ(make_source(*ok, InputConfig{}, &err), nullptr);  // only make_dds_source builds it
}

}  // namespace
}  // namespace c3::comms
