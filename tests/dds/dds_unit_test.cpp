// The DDS bridge's parts that need no participant: ROS 2 names, the dds.* checks, the pose
// to palm axes rule and the frame assembly of --input dds:.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "c3/comms/dds_bridge.hpp"
#include "c3/comms/dds_source.hpp"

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

TEST(DdsFrames, OneTrackedHandGivesAFramePerSample) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  for (int i = 0; i < 5; ++i) {
    const auto r = a.add(sample(0, 1000 + i * 10'000, i * 10 * kMs, 0.001 * i));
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
  ASSERT_EQ(a.add(sample(1, 1000, 0)).count, 1U);
  // Then both at stamp 11000: the left waits for the right.
  EXPECT_EQ(a.add(sample(0, 11'000, 10 * kMs)).count, 0U);
  EXPECT_EQ(a.deadline_ns(), 12 * kMs);
  const auto r = a.add(sample(1, 11'000, 10 * kMs + 300'000, 0.01));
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
  ASSERT_EQ(a.add(sample(1, 1000, 0, 0.05)).count, 1U);
  EXPECT_EQ(a.add(sample(0, 11'000, 10 * kMs)).count, 0U);
  EXPECT_FALSE(a.poll(11 * kMs).has_value());  // still waiting
  const auto f = a.poll(12 * kMs);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->hand_count, 2U);
  ASSERT_NE(hand_of(*f, HandType::kRight), nullptr);
  EXPECT_NEAR(hand_of(*f, HandType::kRight)->palm_position_mm.x, 50.0, 1e-9);  // carried
  // The right hand's late sample of that stamp makes no frame of its own (it would repeat
  // the stamp); it is carried into the next one.
  EXPECT_EQ(a.add(sample(1, 11'000, 13 * kMs, 0.06)).count, 0U);
  const auto r = a.add(sample(0, 21'000, 20 * kMs));
  EXPECT_EQ(r.count, 0U);  // waits for the right hand, which is live
  const auto g = a.poll(22 * kMs);
  ASSERT_TRUE(g.has_value());
  EXPECT_NEAR(hand_of(*g, HandType::kRight)->palm_position_mm.x, 60.0, 1e-9);
}

TEST(DdsFrames, ANewerStampClosesTheOpenFrame) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  ASSERT_EQ(a.add(sample(1, 1000, 0)).count, 1U);
  EXPECT_EQ(a.add(sample(0, 11'000, 10 * kMs)).count, 0U);
  // The right hand's next sample is already a newer stamp: the open frame goes first.
  const auto r = a.add(sample(1, 21'000, 10 * kMs + 500'000));
  ASSERT_EQ(r.count, 1U);
  EXPECT_EQ(r.frame[0].source_timestamp_us, 11'000);
  EXPECT_EQ(a.deadline_ns(), 10 * kMs + 500'000 + 2 * kMs);  // 21000 waits for the left
}

TEST(DdsFrames, ASilentHandIsLostAndReacquiredWithANewId) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  const auto first = a.add(sample(1, 1000, 0));
  ASSERT_EQ(first.count, 1U);
  const std::int32_t id = first.frame[0].hands[0].tracking_id;
  // 150 ms later the right hand is no longer live: the left's frames do not wait for it.
  const auto r = a.add(sample(0, 151'000, 150 * kMs));
  ASSERT_EQ(r.count, 1U);
  EXPECT_EQ(r.frame[0].hand_count, 1U);
  EXPECT_EQ(hand_of(r.frame[0], HandType::kRight), nullptr);
  // Back: its frame waits for the left hand (live), then carries it.
  EXPECT_EQ(a.add(sample(1, 161'000, 160 * kMs)).count, 0U);
  const auto back = a.poll(162 * kMs);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(back->hand_count, 2U);
  ASSERT_NE(hand_of(*back, HandType::kRight), nullptr);
  EXPECT_NE(hand_of(*back, HandType::kRight)->tracking_id, id);
  EXPECT_EQ(hand_of(*back, HandType::kRight)->palm_velocity_mm_s.x, 0.0);
}

TEST(DdsFrames, ANonFinitePositionDoesNotPoisonTheNextVelocity) {
  HandFrameAssembler a(2 * kMs, 100 * kMs);
  (void)a.add(sample(0, 1000, 0));
  (void)a.add(sample(0, 11'000, 10 * kMs, std::numeric_limits<double>::quiet_NaN()));
  const auto r = a.add(sample(0, 21'000, 20 * kMs, 0.01));
  ASSERT_EQ(r.count, 1U);
  EXPECT_TRUE(std::isfinite(r.frame[0].hands[0].palm_velocity_mm_s.x));
  EXPECT_EQ(r.frame[0].hands[0].palm_velocity_mm_s.x, 0.0);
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
