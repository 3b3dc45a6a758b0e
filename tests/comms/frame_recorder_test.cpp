// FrameRecorder (issue 10 item 4): a recorded candidate parses back to the same candidate,
// field by field and to the last bit of every double; untyped hands stay untyped, the
// extended-finger count survives, the "c3" flags say what the live validator decided; a
// recorded file loads as a recording.
#include "c3/comms/frame_recorder.hpp"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "c3/comms/leap_json.hpp"
#include "c3/comms/recording.hpp"

namespace c3::comms {
namespace {

FrameCandidate sample() {
  FrameCandidate c;
  c.source_timestamp_us = 123'456'789'012;
  c.source_frame_id = 4242;
  c.hand_count = 2;
  c.hands[0].type = HandType::kLeft;
  c.hands[0].tracking_id = 7;
  c.hands[0].palm_position_mm = {-70.123456789012345, 169.0, 6.8927612345};
  c.hands[0].palm_velocity_mm_s = {118.1, 1e-7, -0.1};
  c.hands[0].palm_normal = {0.1, -0.98994949366116653, 0.1};
  c.hands[0].direction = {0.0, 0.0, -1.0};
  c.hands[0].grab_strength = 0.3333333333333333;
  c.hands[0].pinch_strength = 0.9;
  c.hands[0].confidence = 0.75;
  c.hands[0].extended_fingers = 3;
  c.hands[1] = c.hands[0];
  c.hands[1].type = HandType::kUntyped;  // a v1-v5 protocol hand: no "type"
  c.hands[1].tracking_id = 8;
  c.hands[1].extended_fingers = 0;
  return c;
}

void expect_same(const CandidateHand& a, const CandidateHand& b) {
  EXPECT_EQ(a.type, b.type);
  EXPECT_EQ(a.tracking_id, b.tracking_id);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(a.palm_position_mm[i], b.palm_position_mm[i]);
    EXPECT_EQ(a.palm_velocity_mm_s[i], b.palm_velocity_mm_s[i]);
    EXPECT_EQ(a.palm_normal[i], b.palm_normal[i]);
    EXPECT_EQ(a.direction[i], b.direction[i]);
  }
  EXPECT_EQ(a.grab_strength, b.grab_strength);
  EXPECT_EQ(a.pinch_strength, b.pinch_strength);
  EXPECT_EQ(a.confidence, b.confidence);
  EXPECT_EQ(a.extended_fingers, b.extended_fingers);
}

TEST(FrameRecorder, ALineParsesBackToTheSameCandidate) {
  const FrameCandidate c = sample();
  Verdict v;
  v.accepted = false;
  v.frame_reason = RejectReason::kRateOutOfRange;
  const std::string line = candidate_line(c, 99, v);
  ParsedMessage m;
  ASSERT_EQ(parse_leap_message(line, m), ParseStatus::kOk) << line;
  ASSERT_EQ(m.kind, MessageKind::kFrame);
  EXPECT_EQ(m.frame.source_timestamp_us, c.source_timestamp_us);
  EXPECT_EQ(m.frame.source_frame_id, c.source_frame_id);
  ASSERT_EQ(m.frame.hand_count, 2);
  expect_same(m.frame.hands[0], c.hands[0]);
  expect_same(m.frame.hands[1], c.hands[1]);
  EXPECT_NE(line.find("\"c3\":{\"accepted\":false"), std::string::npos) << line;
  EXPECT_NE(line.find(std::string("\"reason\":\"") + to_string(v.frame_reason) + "\""),
            std::string::npos)
      << line;
  EXPECT_NE(line.find("\"host_ns\":99"), std::string::npos) << line;
}

TEST(FrameRecorder, ANonFiniteValueIsWrittenAsNullAndRefusedByTheParser) {
  FrameCandidate c = sample();
  c.hands[0].palm_position_mm.x = std::numeric_limits<double>::quiet_NaN();
  ParsedMessage m;
  EXPECT_EQ(parse_leap_message(candidate_line(c, 1, Verdict{}), m), ParseStatus::kWrongType);
}

TEST(FrameRecorder, AWrittenFileLoadsAsARecording) {
  const std::filesystem::path p =
      std::filesystem::temp_directory_path() /
      ("c3-frame-recorder-" + std::to_string(getpid()) + ".v6.jsonl.gz");
  FrameRecorder r;
  std::string err;
  ASSERT_TRUE(r.open(p.string(), &err)) << err;
  FrameCandidate c = sample();
  c.hand_count = 1;
  c.hands[0].confidence = 1.0;
  Verdict ok;
  ok.accepted = true;
  for (int i = 0; i < 50; ++i) {
    c.source_timestamp_us += 10'000;
    c.source_frame_id += 1;
    r.write(c, i, ok);
  }
  EXPECT_TRUE(r.close());
  EXPECT_EQ(r.written(), 50U);
  EXPECT_EQ(r.failed(), 0U);
  const auto rec = load_recording(p.string(), LoadOptions{});
  ASSERT_TRUE(rec.ok());
  EXPECT_EQ(rec.value().stats.frame_messages, 50U);
  EXPECT_EQ(rec.value().frames.size(), 50U);
  std::filesystem::remove(p);
  FrameRecorder bad;
  EXPECT_FALSE(bad.open("/nonexistent-dir/x.gz", &err));
  EXPECT_NE(err.find("/nonexistent-dir/x.gz"), std::string::npos) << err;
}

}  // namespace
}  // namespace c3::comms
