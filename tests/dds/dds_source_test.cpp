// --input dds: against hostile publishers, in one process over Cyclone DDS (loopback,
// unicast discovery, a domain of its own): the real DdsSource with its thread, and writers
// on its topics with explicit stamps. Each test reports what was sent against the
// source's counters (accepted and refused by reason) and checks that the source recovers
// from every sample it refused (issue 30 item 7, ADR 0110).
//
// Timing: writers pace samples with sleeps (a 100 Hz stream, stamps 10 ms apart), but no
// assertion is about wall time: counts are bounded and every wait has a generous limit.
#include "c3/comms/dds_source.hpp"

#include <dds/dds.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "c3/comms/input_source.hpp"

#include "ros2_messages.h"

namespace c3::comms {
namespace {

constexpr std::int64_t kStamp0Us = 1'000'000'000;  // 1000 s of the tracker's clock

int test_domain() {
  return 100 + static_cast<int>(getpid() % 60) + 60;  // beside dds_test.py's, per process
}

void set_loopback_discovery() {
  // Before the first participant: loopback only, no multicast (as tests/dds/dds_test.py).
  (void)setenv("CYCLONEDDS_URI",
               "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/>"
               "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
               "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40"
               "</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>"
               "</Discovery></Domain></CycloneDDS>",
               1);
}

// One publishing participant with a writer per hand topic of "hands".
class Writer {
 public:
  explicit Writer(int domain) {
    participant_ = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 10);
    for (std::size_t h = 0; h < 2; ++h) {
      const std::string name = h == 0 ? "rt/hands/left" : "rt/hands/right";
      const dds_entity_t t = dds_create_topic(
          participant_, &geometry_msgs_msg_dds__PoseStamped__desc, name.c_str(), nullptr, nullptr);
      hand_[h] = dds_create_writer(participant_, t, q, nullptr);
    }
    dds_delete_qos(q);
  }
  ~Writer() { kill(); }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  [[nodiscard]] bool ok() const { return participant_ > 0 && hand_[0] > 0 && hand_[1] > 0; }
  // Both hand writers matched with the source's readers, at most ~20 s.
  bool wait_matched() const {
    for (int i = 0; i < 2000; ++i) {
      bool all = true;
      for (const dds_entity_t h : hand_) {
        dds_publication_matched_status_t st{};
        (void)dds_get_publication_matched_status(h, &st);
        all = all && st.current_count > 0;
      }
      if (all) {
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  void send(std::size_t hand, std::int64_t stamp_us, double x_m, const char* frame = "leap",
            double qw = 1.0) const {
    geometry_msgs_msg_dds__PoseStamped_ m{};
    m.header.stamp.sec = static_cast<std::int32_t>(stamp_us / 1'000'000);
    m.header.stamp.nanosec = static_cast<std::uint32_t>(stamp_us % 1'000'000) * 1000U;
    m.header.frame_id = const_cast<char*>(frame);
    m.pose.position = {x_m, 0.2, 0.0};
    m.pose.orientation = {0.0, 0.0, 0.0, qw};
    (void)dds_write(hand_[hand], &m);
  }
  // The writer's process is gone (killed mid-motion): its entities disappear.
  void kill() {
    if (participant_ > 0) {
      (void)dds_delete(participant_);
    }
    participant_ = 0;
  }

 private:
  dds_entity_t participant_ = 0;
  std::array<dds_entity_t, 2> hand_{};
};

class DdsSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    set_loopback_discovery();
    DdsConfig dds;
    dds.domain_id = test_domain();
    std::string err;
    const auto spec = parse_source_spec("dds:hands", &err);
    ASSERT_TRUE(spec.has_value()) << err;
    src_ = make_dds_source(*spec, InputConfig{}, dds, &err);
    ASSERT_NE(src_, nullptr) << err;
    ASSERT_TRUE(src_->start(&err)) << err;
  }
  void TearDown() override {
    if (src_) {
      src_->stop();
    }
  }
  // Waits (at most ~20 s) until the source has taken `messages` samples and is idle.
  SourceStatus settle(std::uint64_t messages) {
    SourceStatus s = src_->status();
    for (int i = 0; i < 2000 && s.messages < messages; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      s = src_->status();
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the last pair wait
    return src_->status();
  }
  static void pace() { std::this_thread::sleep_for(std::chrono::milliseconds(10)); }
  static void report(const char* what, const SourceStatus& s) {
    std::printf("[%s]\n%s", what, format_status(s).c_str());
  }

  std::unique_ptr<InputSource> src_;
};

TEST_F(DdsSourceTest, AFarFutureStampDoesNotFreezeTheInput) {
  // Issue 30 item 7: the tracker publishes the left hand at 100 Hz; another participant
  // publishes one right-hand sample 10^6 s ahead. Before the fix no frame was built again.
  Writer w(test_domain());
  Writer hostile(test_domain());
  ASSERT_TRUE(w.ok() && hostile.ok());
  ASSERT_TRUE(w.wait_matched() && hostile.wait_matched());
  constexpr int kN = 100;
  std::int64_t stamp = kStamp0Us;
  for (int i = 0; i < kN; ++i, stamp += 10'000) {
    w.send(0, stamp, 0.0);
    pace();
  }
  const SourceStatus before = settle(kN);
  hostile.send(1, stamp + 1'000'000'000'000, 0.0);  // 10^6 s ahead
  for (int i = 0; i < kN; ++i, stamp += 10'000) {
    w.send(0, stamp, 0.0);
    pace();
  }
  const SourceStatus after = settle(2 * kN + 1);
  report("far-future: before", before);
  report("far-future: after", after);
  EXPECT_EQ(after.messages, 2U * kN + 1);
  // Sent after the far sample: kN good samples. One can be lost to the far frame's pair
  // wait (it is behind the open far frame); the far frame is refused once.
  EXPECT_GE(after.published - before.published, static_cast<std::uint64_t>(kN - 2));
  EXPECT_EQ(after.validation.rejected(RejectReason::kTimestampJump), 1U);
  EXPECT_EQ(after.validation.frames_rejected, 1U);
  EXPECT_EQ(after.validation.rejected(RejectReason::kHostTimeBackwards), 0U);
  EXPECT_EQ(after.state, SourceState::kStreaming);
  EXPECT_FALSE(after.starved);
}

TEST_F(DdsSourceTest, HostileSamplesAreCountedAndLeaveNoState) {
  Writer w(test_domain());
  Writer second(test_domain());
  ASSERT_TRUE(w.ok() && second.ok());
  ASSERT_TRUE(w.wait_matched() && second.wait_matched());
  std::int64_t stamp = kStamp0Us;
  double x = 0.0;
  int good = 0;
  auto step = [&](int n) {
    for (int i = 0; i < n; ++i, ++good) {
      stamp += 10'000;
      x += 0.001;  // 100 mm/s
      w.send(0, stamp, x);
      pace();
    }
  };
  step(30);
  stamp += 10'000;
  w.send(0, stamp, std::numeric_limits<double>::quiet_NaN());  // non_finite
  pace();
  step(5);
  stamp += 10'000;
  w.send(0, stamp, 2.0);  // a 2 m teleport: position_out_of_range
  pace();
  step(5);
  stamp += 10'000;
  w.send(0, stamp, 1e308);  // 1e311 mm: non_finite
  pace();
  step(5);
  stamp += 10'000;
  w.send(0, stamp, x, "world");  // wrong frame id
  pace();
  stamp += 10'000;
  w.send(0, stamp, x, "leap", 2.0);  // not a unit quaternion
  pace();
  for (int i = 0; i < 5; ++i) {  // a second writer while the first is alive
    second.send(0, stamp + 1000 + i, 0.3);
  }
  step(5);
  stamp += 10'000;
  w.send(0, stamp - 1'000'000'000, x);  // 1000 s in the past: stale
  pace();
  step(5);
  constexpr int kFlood = 200;  // a 10 kHz flood: stamps 0.1 ms apart, sent at once
  for (int k = 1; k <= kFlood; ++k) {
    w.send(0, stamp + k * 100, x);
  }
  stamp += kFlood * 100;
  pace();
  step(30);
  const SourceStatus s = settle(0);
  report("hostile", s);
  const ValidatorCounters& v = s.validation;
  EXPECT_EQ(v.rejected(RejectReason::kNonFinite), 2U);
  EXPECT_EQ(v.rejected(RejectReason::kPositionOutOfRange), 1U);
  // The good sample after each refused one is judged against the last accepted sample.
  EXPECT_EQ(v.rejected(RejectReason::kVelocityOutOfRange), 0U);
  EXPECT_EQ(v.rejected(RejectReason::kPositionJump), 0U);
  EXPECT_EQ(s.dds.wrong_frame, 1U);
  EXPECT_EQ(s.dds.bad_orientation, 1U);
  EXPECT_EQ(s.dds.foreign_writer, 5U);
  EXPECT_EQ(s.dds.stale, 1U);
  EXPECT_EQ(s.dds.resyncs, 0U);
  // The reader keeps 32 samples per topic: a flood may lose some before they are taken,
  // never more than it sent.
  EXPECT_LE(s.messages, static_cast<std::uint64_t>(good + 3 + 2 + 5 + 1 + kFlood));
  EXPECT_GE(s.messages, static_cast<std::uint64_t>(good + 3 + 2 + 5 + 1));
  EXPECT_GE(v.rejected(RejectReason::kIntervalTooShort), 1U);
  // Every good sample made an accepted frame with the hand present (the flood's accepted
  // frames come on top).
  EXPECT_GE(v.hands_accepted, static_cast<std::uint64_t>(good));
  EXPECT_EQ(s.state, SourceState::kStreaming);

  // The writer is killed mid-motion; a new one takes the hand over once the first has been
  // silent for dds.input_writer_timeout_ms, with a new track.
  w.kill();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  Writer next(test_domain());
  ASSERT_TRUE(next.ok() && next.wait_matched());
  const std::uint64_t published = s.published;
  for (int i = 0; i < 20; ++i) {
    stamp += 10'000;
    next.send(0, stamp, x);
    pace();
  }
  const SourceStatus t = settle(s.messages + 20);
  report("after the writer was killed", t);
  EXPECT_GE(t.dds.writer_switches, 1U);
  EXPECT_GE(t.published - published, 19U);
  EXPECT_GT(t.validation.acquisitions, v.acquisitions);  // a new track: the clutch re-captures
}

TEST_F(DdsSourceTest, AWriterWhoseClockSteppedBackIsFollowedAgain) {
  // The same writer's stamps step back from 1000 s to 10 s: before the fix every later
  // sample was "stale" for good.
  Writer w(test_domain());
  ASSERT_TRUE(w.ok() && w.wait_matched());
  constexpr int kN = 50;
  for (int i = 0; i < kN; ++i) {
    w.send(0, kStamp0Us + i * 10'000, 0.0);
    pace();
  }
  const SourceStatus before = settle(kN);
  for (int i = 0; i < kN; ++i) {
    w.send(0, 10'000'000 + i * 10'000, 0.0);
    pace();
  }
  const SourceStatus after = settle(2 * kN);
  report("clock stepped back: after", after);
  EXPECT_EQ(after.dds.stale, 5U);  // then the assembler starts afresh
  EXPECT_EQ(after.dds.resyncs, 1U);
  EXPECT_EQ(after.published - before.published, static_cast<std::uint64_t>(kN - 5));
  EXPECT_GT(after.validation.acquisitions, before.validation.acquisitions);  // re-capture
}

TEST_F(DdsSourceTest, ABurstOfGoodSamplesIsAccepted) {
  // Samples taken in one batch (a burst the network held back, a receiver scheduled late)
  // got one host time: every frame after the first was refused as host_time_backwards.
  Writer w(test_domain());
  ASSERT_TRUE(w.ok() && w.wait_matched());
  for (int i = 0; i < 10; ++i) {
    w.send(0, kStamp0Us + i * 10'000, 0.0);
    pace();
  }
  const SourceStatus before = settle(10);
  for (int i = 10; i < 20; ++i) {  // 100 ms of stamps at once: within the lead allowed
    w.send(0, kStamp0Us + i * 10'000, 0.0);
  }
  const SourceStatus after = settle(20);
  report("burst", after);
  EXPECT_EQ(after.validation.rejected(RejectReason::kHostTimeBackwards), 0U);
  EXPECT_EQ(after.published - before.published, 10U);
}

TEST_F(DdsSourceTest, ASourceThatRefusesEverythingIsStarvedNotStreaming) {
  // A clock running twice as fast as real time: the validator refuses it
  // (source_clock_fast) for as long as it keeps running fast. The status says so.
  Writer w(test_domain());
  ASSERT_TRUE(w.ok() && w.wait_matched());
  for (int i = 0; i < 150; ++i) {
    w.send(0, kStamp0Us + i * 20'000, 0.0);
    pace();
  }
  const SourceStatus s = settle(150);
  report("fast clock", s);
  EXPECT_GE(s.validation.rejected(RejectReason::kSourceClockFast), 50U);
  EXPECT_TRUE(s.starved);
  EXPECT_EQ(s.starvations, 1U);
  EXPECT_EQ(s.state, SourceState::kStalled);
  EXPECT_GE(s.refused_streak, 50U);
}

}  // namespace
}  // namespace c3::comms
