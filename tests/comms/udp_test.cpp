// UDP datagram transport: layout round trip, authentication, replay window, truncation,
// oversize, allow-list, clock skew, key files, and the UdpSource over a real localhost
// socket with a UdpSender (wrong key, replay, truncated and oversize datagrams rejected
// and counted by reason, never published).
#include "c3/comms/udp.hpp"

#include <arpa/inet.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "c3/comms/net_sources.hpp"
#include "c3/kin/robot.hpp"
#include "c3/test/alloc_guard.hpp"

#include "eventually.hpp"

namespace c3::comms {
namespace {

UdpKey key_of(std::uint8_t fill) {
  UdpKey k;
  for (std::size_t i = 0; i < k.bytes.size(); ++i) {
    k.bytes[i] = static_cast<std::uint8_t>(fill + i);
  }
  return k;
}

CandidateHand hand(HandType t, std::int32_t id) {
  CandidateHand h;
  h.type = t;
  h.tracking_id = id;
  h.palm_position_mm = {12.5, 180.25, -30.0};
  h.palm_velocity_mm_s = {100.0, -50.0, 2.0};
  h.palm_normal = {0.0, -1.0, 0.0};
  h.direction = {0.0, 0.0, -1.0};
  h.grab_strength = 0.25;
  h.pinch_strength = 0.5;
  h.confidence = 0.75;
  h.extended_fingers = 4;
  return h;
}

sockaddr_in addr4(const char* ip, std::uint16_t port = 40000) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  inet_pton(AF_INET, ip, &a.sin_addr);
  return a;
}

struct Built {
  std::array<std::uint8_t, kUdpMaxDatagramBytes + 64> bytes{};
  std::size_t len = 0;
};

Built build(std::uint64_t seq, std::int64_t send_us, const UdpKey& key, std::uint8_t hands = 2,
            std::uint32_t sender = 1) {
  DatagramHeader h;
  h.hand_count = hands;
  h.sender_id = sender;
  h.sequence = seq;
  h.send_time_unix_us = send_us;
  h.source_timestamp_us = 1'000'000 + static_cast<std::int64_t>(seq) * 9000;
  h.source_frame_id = static_cast<std::int64_t>(seq);
  const std::array<CandidateHand, 2> hs{hand(HandType::kLeft, 5), hand(HandType::kRight, 6)};
  Built b;
  b.len = encode_datagram(h, hs.data(), key, b.bytes);
  return b;
}

TEST(UdpCodec, SizesAndRoundTrip) {
  EXPECT_EQ(udp_datagram_bytes(0), 76U);
  EXPECT_EQ(udp_datagram_bytes(1), 144U);
  EXPECT_EQ(kUdpMaxDatagramBytes, 212U);
  const UdpKey k = key_of(1);
  const Built b = build(42, 1234, k);
  ASSERT_EQ(b.len, 212U);
  EXPECT_EQ(std::memcmp(b.bytes.data(), "C3HF", 4), 0);  // magic bytes on the wire
  DatagramHeader h;
  FrameCandidate c;
  {
    c3::test::NoAllocGuard g;
    ASSERT_EQ(decode_datagram(std::span<const std::uint8_t>(b.bytes.data(), b.len), k, h, c),
              DatagramStatus::kOk);
  }
  EXPECT_EQ(h.sequence, 42U);
  EXPECT_EQ(h.send_time_unix_us, 1234);
  EXPECT_EQ(h.sender_id, 1U);
  EXPECT_EQ(c.source_frame_id, 42);
  EXPECT_EQ(c.source_timestamp_us, 1'000'000 + 42 * 9000);
  ASSERT_EQ(c.hand_count, 2);
  EXPECT_EQ(c.hands[0].type, HandType::kLeft);
  EXPECT_EQ(c.hands[1].type, HandType::kRight);
  EXPECT_EQ(c.hands[1].tracking_id, 6);
  EXPECT_DOUBLE_EQ(c.hands[0].palm_position_mm[1], 180.25);  // exact in float32
  EXPECT_DOUBLE_EQ(c.hands[0].confidence, 0.75);
  EXPECT_EQ(c.hands[0].extended_fingers, 4);
}

TEST(UdpCodec, WrongKeyAndAnyFlippedBitFailAuthentication) {
  const Built b = build(1, 0, key_of(1));
  DatagramHeader h;
  FrameCandidate c;
  EXPECT_EQ(decode_datagram(std::span<const std::uint8_t>(b.bytes.data(), b.len), key_of(2), h, c),
            DatagramStatus::kBadMac);
  // Every byte after the checked header fields is covered by the MAC.
  for (std::size_t i = 8; i < b.len; ++i) {
    Built m = b;
    m.bytes[i] ^= 0x01;
    EXPECT_EQ(
        decode_datagram(std::span<const std::uint8_t>(m.bytes.data(), m.len), key_of(1), h, c),
        DatagramStatus::kBadMac)
        << "byte " << i;
  }
}

TEST(UdpCodec, TruncatedOversizeAndBadHeader) {
  const UdpKey k = key_of(1);
  const Built b = build(1, 0, k);
  DatagramHeader h;
  FrameCandidate c;
  auto dec = [&](const Built& x, std::size_t len) {
    return decode_datagram(std::span<const std::uint8_t>(x.bytes.data(), len), k, h, c);
  };
  EXPECT_EQ(dec(b, 0), DatagramStatus::kTruncated);
  EXPECT_EQ(dec(b, 75), DatagramStatus::kTruncated);
  EXPECT_EQ(dec(b, b.len - 1), DatagramStatus::kTruncated);  // says 2 hands, has less
  EXPECT_EQ(dec(b, b.len + 1), DatagramStatus::kOversize);
  EXPECT_EQ(dec(b, kUdpMaxDatagramBytes + 10), DatagramStatus::kOversize);
  const Built one = build(1, 0, k, 1);
  EXPECT_EQ(dec(one, one.len + 68), DatagramStatus::kOversize);  // says 1 hand, has 2
  for (std::size_t i : {0U, 3U, 4U, 5U, 6U, 7U}) {
    Built m = b;
    m.bytes[i] = static_cast<std::uint8_t>(m.bytes[i] + 7);
    EXPECT_EQ(dec(m, m.len), DatagramStatus::kBadHeader) << "byte " << i;
  }
}

TEST(UdpReplayWindow, NewLateAndReplayed) {
  ReplayWindow w;
  EXPECT_EQ(w.check(0), DatagramStatus::kReplayed);
  EXPECT_EQ(w.check(100), DatagramStatus::kOk);
  w.accept(100);
  EXPECT_EQ(w.check(100), DatagramStatus::kReplayed);
  EXPECT_EQ(w.check(99), DatagramStatus::kLate);
  w.accept(99);
  EXPECT_EQ(w.check(99), DatagramStatus::kReplayed);
  EXPECT_EQ(w.check(100 - 63), DatagramStatus::kLate);
  EXPECT_EQ(w.check(100 - 64), DatagramStatus::kReplayed);  // older than the window
  w.accept(1000);                                           // a big step clears the window
  EXPECT_EQ(w.check(999), DatagramStatus::kLate);
  EXPECT_EQ(w.check(1000), DatagramStatus::kReplayed);
  EXPECT_EQ(w.check(100), DatagramStatus::kReplayed);
}

TEST(UdpAllowList, AddressesPrefixesAndMappedV4) {
  AllowList a;
  std::string err;
  ASSERT_TRUE(a.add("192.168.1.20", &err));
  ASSERT_TRUE(a.add("10.0.0.0/24", &err));
  ASSERT_TRUE(a.add("fd00::/8", &err));
  EXPECT_FALSE(a.add("10.0.0.0/33", &err));
  EXPECT_NE(err.find("input.udp.allow"), std::string::npos);
  EXPECT_FALSE(a.add("tracker.local", &err));
  EXPECT_FALSE(a.add("1.2.3.4/x", &err));
  auto ok4 = [&](const char* ip) {
    const sockaddr_in s = addr4(ip);
    return a.allows(reinterpret_cast<const sockaddr*>(&s), sizeof(s));
  };
  EXPECT_TRUE(ok4("192.168.1.20"));
  EXPECT_FALSE(ok4("192.168.1.21"));
  EXPECT_TRUE(ok4("10.0.0.255"));
  EXPECT_FALSE(ok4("10.0.1.0"));
  sockaddr_in6 s6{};
  s6.sin6_family = AF_INET6;
  inet_pton(AF_INET6, "::ffff:10.0.0.7", &s6.sin6_addr);
  EXPECT_TRUE(a.allows(reinterpret_cast<const sockaddr*>(&s6), sizeof(s6)));
  inet_pton(AF_INET6, "fd12::1", &s6.sin6_addr);
  EXPECT_TRUE(a.allows(reinterpret_cast<const sockaddr*>(&s6), sizeof(s6)));
  inet_pton(AF_INET6, "fe80::1", &s6.sin6_addr);
  EXPECT_FALSE(a.allows(reinterpret_cast<const sockaddr*>(&s6), sizeof(s6)));
}

class ReceiverTest : public ::testing::Test {
 protected:
  ReceiverTest() : rx_(key_of(1), allow(), 1, 1'000'000) {}
  static AllowList allow() {
    AllowList a;
    (void)a.add("127.0.0.1", nullptr);
    return a;
  }
  // frame_valid: what the frame validator decides for a datagram that passed (the source
  // commits the sequence only then).
  DatagramStatus feed(const Built& b, const char* from = "127.0.0.1", std::size_t len = 0,
                      bool frame_valid = true) {
    const sockaddr_in s = addr4(from);
    FrameCandidate c;
    const std::size_t n = len == 0 ? b.len : len;
    c3::test::NoAllocGuard g;
    const DatagramStatus st = rx_.process(
        reinterpret_cast<const sockaddr*>(&s), sizeof(s),
        std::span<const std::uint8_t>(b.bytes.data(), std::min(n, b.bytes.size())), n, now_us_, c);
    if (st == DatagramStatus::kOk && frame_valid) {
      rx_.commit();
    }
    return st;
  }
  std::uint64_t count(DatagramStatus s) const { return rx_.counts()[static_cast<std::size_t>(s)]; }

  DatagramReceiver rx_;
  std::int64_t now_us_ = 1'700'000'000'000'000;
};

TEST_F(ReceiverTest, EveryRejectionIsCountedByReason) {
  const UdpKey k = key_of(1);
  EXPECT_EQ(feed(build(10, now_us_, k)), DatagramStatus::kOk);
  EXPECT_EQ(feed(build(10, now_us_, k)), DatagramStatus::kReplayed);
  EXPECT_EQ(feed(build(9, now_us_, k)), DatagramStatus::kLate);
  EXPECT_EQ(feed(build(9, now_us_, k)), DatagramStatus::kReplayed);  // the late one, again
  EXPECT_EQ(feed(build(11, now_us_, key_of(7))), DatagramStatus::kBadMac);
  EXPECT_EQ(feed(build(11, now_us_, k), "127.0.0.2"), DatagramStatus::kSourceNotAllowed);
  EXPECT_EQ(feed(build(11, now_us_, k), "127.0.0.1", 100), DatagramStatus::kTruncated);
  EXPECT_EQ(feed(build(11, now_us_, k), "127.0.0.1", 4000), DatagramStatus::kOversize);
  EXPECT_EQ(feed(build(11, now_us_, k, 2, 99)), DatagramStatus::kWrongSender);
  EXPECT_EQ(feed(build(11, now_us_ - 5'000'000, k)), DatagramStatus::kClockSkew);
  EXPECT_EQ(feed(build(11, now_us_ + 5'000'000, k)), DatagramStatus::kClockSkew);
  EXPECT_EQ(feed(build(11, INT64_MIN, k)), DatagramStatus::kClockSkew);  // no overflow
  // None of the rejected ones moved the window: 11 is still new.
  EXPECT_EQ(feed(build(11, now_us_ + 900'000, k)), DatagramStatus::kOk);
  EXPECT_EQ(rx_.highest_sequence(), 11U);
  EXPECT_EQ(count(DatagramStatus::kOk), 2U);
  EXPECT_EQ(count(DatagramStatus::kReplayed), 2U);
  EXPECT_EQ(count(DatagramStatus::kLate), 1U);
  EXPECT_EQ(count(DatagramStatus::kBadMac), 1U);
  EXPECT_EQ(count(DatagramStatus::kSourceNotAllowed), 1U);
  EXPECT_EQ(count(DatagramStatus::kTruncated), 1U);
  EXPECT_EQ(count(DatagramStatus::kOversize), 1U);
  EXPECT_EQ(count(DatagramStatus::kWrongSender), 1U);
  EXPECT_EQ(count(DatagramStatus::kClockSkew), 3U);
}

TEST_F(ReceiverTest, ClockSkewCheckHasNoOverflowAtTheExtremes) {
  // Found by fuzz_udp_datagram: now - max_skew overflowed for a clock near INT64_MIN.
  const UdpKey k = key_of(1);
  now_us_ = INT64_MIN;
  EXPECT_EQ(feed(build(20, INT64_MAX, k)), DatagramStatus::kClockSkew);
  EXPECT_EQ(feed(build(21, INT64_MIN + 5, k)), DatagramStatus::kOk);
  now_us_ = INT64_MAX;
  EXPECT_EQ(feed(build(22, INT64_MIN, k)), DatagramStatus::kClockSkew);
  EXPECT_EQ(feed(build(23, INT64_MAX - 5, k)), DatagramStatus::kOk);
}

TEST_F(ReceiverTest, AForgedHighSequenceCannotBlockTheSender) {
  const UdpKey k = key_of(1);
  EXPECT_EQ(feed(build(5, now_us_, k)), DatagramStatus::kOk);
  // Without the key, a huge sequence number is just a bad MAC.
  EXPECT_EQ(feed(build(UINT64_MAX, now_us_, key_of(9))), DatagramStatus::kBadMac);
  EXPECT_EQ(feed(build(6, now_us_, k)), DatagramStatus::kOk);
}

// Issue 15: an authenticated datagram whose frame the validator refuses must not move the
// window, or one datagram with sequence 2^64-1 locks its sender out until a restart.
TEST_F(ReceiverTest, OnlyACommittedSequenceMovesTheWindow) {
  const UdpKey k = key_of(1);
  EXPECT_EQ(feed(build(5, now_us_, k)), DatagramStatus::kOk);
  EXPECT_EQ(feed(build(UINT64_MAX, now_us_, k), "127.0.0.1", 0, false), DatagramStatus::kOk);
  EXPECT_EQ(rx_.highest_sequence(), 5U);
  EXPECT_EQ(feed(build(6, now_us_, k)), DatagramStatus::kOk);
  EXPECT_EQ(rx_.highest_sequence(), 6U);
  // A refused frame's datagram may come again (it is judged again); a committed one not.
  EXPECT_EQ(feed(build(8, now_us_, k), "127.0.0.1", 0, false), DatagramStatus::kOk);
  EXPECT_EQ(feed(build(8, now_us_, k)), DatagramStatus::kOk);
  EXPECT_EQ(feed(build(8, now_us_, k)), DatagramStatus::kReplayed);
  // commit() without a pending datagram (or twice) does nothing.
  rx_.commit();
  EXPECT_EQ(rx_.highest_sequence(), 8U);
  EXPECT_EQ(feed(build(7, now_us_, k)), DatagramStatus::kLate);
}

// ADR 0110: a sender below the window re-synchronises after kResyncDatagrams datagrams
// that could only come from a live sender (sequence and send time increasing, send time
// later than every accepted one, within the skew), and a replay never qualifies.
TEST_F(ReceiverTest, AValidFarAheadSequenceLocksTheSenderOutOnlyBriefly) {
  const UdpKey k = key_of(1);
  std::int64_t t = now_us_;
  for (std::uint64_t q = 100; q < 110; ++q) {
    EXPECT_EQ(feed(build(q, t += 10'000, k)), DatagramStatus::kOk);
  }
  // Someone with the key: a valid frame with sequence near 2^64, accepted.
  EXPECT_EQ(feed(build(UINT64_MAX - 10, t += 10'000, k)), DatagramStatus::kOk);
  EXPECT_EQ(rx_.highest_sequence(), UINT64_MAX - 10);
  // The real sender: refused twice, then followed (before ADR 0110: refused for good).
  int replayed = 0;
  int ok = 0;
  int resynced = 0;
  for (std::uint64_t q = 110; q < 130; ++q) {
    now_us_ = t += 10'000;
    const DatagramStatus st = feed(build(q, t, k));
    replayed += st == DatagramStatus::kReplayed ? 1 : 0;
    ok += st == DatagramStatus::kOk ? 1 : 0;
    resynced += rx_.resynced() ? 1 : 0;
  }
  EXPECT_EQ(replayed, DatagramReceiver::kResyncDatagrams - 1);
  EXPECT_EQ(ok, 20 - (DatagramReceiver::kResyncDatagrams - 1));
  EXPECT_EQ(resynced, 1);
  EXPECT_EQ(rx_.resyncs(), 1U);
  EXPECT_EQ(rx_.highest_sequence(), 129U);
}

TEST_F(ReceiverTest, ASenderRestartedBelowTheWindowIsFollowedAgain) {
  const UdpKey k = key_of(1);
  std::int64_t t = now_us_;
  for (std::uint64_t q = 1'000'000; q < 1'000'050; ++q) {
    EXPECT_EQ(feed(build(q, t += 10'000, k)), DatagramStatus::kOk);
  }
  // Restarted with a lower sequence (its wall clock was stepped back), sending on.
  int refused = 0;
  for (std::uint64_t q = 500; q < 550; ++q) {
    now_us_ = t += 10'000;
    refused += feed(build(q, t, k)) != DatagramStatus::kOk ? 1 : 0;
  }
  EXPECT_EQ(refused, DatagramReceiver::kResyncDatagrams - 1);
  EXPECT_EQ(rx_.highest_sequence(), 549U);
}

TEST_F(ReceiverTest, AReplayOfCapturedTrafficNeverReopensTheWindow) {
  const UdpKey k = key_of(1);
  std::int64_t t = now_us_;
  std::vector<Built> captured;
  for (std::uint64_t q = 100; q < 200; ++q) {
    captured.push_back(build(q, t += 10'000, k));
    EXPECT_EQ(feed(captured.back()), DatagramStatus::kOk);
  }
  // Lock the window far ahead (a key holder), then replay every capture, twice: their
  // send times are not later than the newest accepted one, so none counts for a resync.
  EXPECT_EQ(feed(build(UINT64_MAX - 1, t, k)), DatagramStatus::kOk);
  for (int round = 0; round < 2; ++round) {
    for (const Built& b : captured) {
      EXPECT_NE(feed(b), DatagramStatus::kOk);
    }
  }
  EXPECT_EQ(rx_.resyncs(), 0U);
  // Nor do datagrams whose send time is outside the skew (a sender with a wrong clock).
  for (std::uint64_t q = 300; q < 310; ++q) {
    EXPECT_NE(feed(build(q, t + 5'000'000 + static_cast<std::int64_t>(q), k)), DatagramStatus::kOk);
  }
  EXPECT_EQ(rx_.resyncs(), 0U);
}

// --- key files --------------------------------------------------------------------------

class KeyFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/c3-udp-key-XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    for (const char* f : {"/k", "/hex", "/raw", "/bad", "/open"}) {
      unlink((dir_ + f).c_str());
    }
    rmdir(dir_.c_str());
  }
  void write(const std::string& name, const std::string& content, mode_t mode) {
    std::ofstream(dir_ + name, std::ios::binary) << content;
    chmod((dir_ + name).c_str(), mode);
  }
  std::string dir_;
};

TEST_F(KeyFileTest, GenerateLoadAndRefuse) {
  std::string err;
  ASSERT_TRUE(generate_udp_key_file(dir_ + "/k", &err)) << err;
  struct stat st {};
  ASSERT_EQ(stat((dir_ + "/k").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600U);
  EXPECT_FALSE(generate_udp_key_file(dir_ + "/k", &err));  // never overwrites
  UdpKey a;
  UdpKey b;
  ASSERT_TRUE(load_udp_key(dir_ + "/k", a, &err)) << err;
  EXPECT_NE(a.bytes, UdpKey{}.bytes);

  write("/hex", std::string(64, 'a') + "\n", 0600);
  ASSERT_TRUE(load_udp_key(dir_ + "/hex", b, &err)) << err;
  EXPECT_EQ(b.bytes[0], 0xAA);
  write("/raw", std::string(32, '\x11'), 0600);
  ASSERT_TRUE(load_udp_key(dir_ + "/raw", b, &err)) << err;
  EXPECT_EQ(b.bytes[31], 0x11);
  write("/bad", "too short", 0600);
  EXPECT_FALSE(load_udp_key(dir_ + "/bad", b, &err));
  write("/open", std::string(64, 'b'), 0644);
  EXPECT_FALSE(load_udp_key(dir_ + "/open", b, &err));
  EXPECT_NE(err.find("chmod 600"), std::string::npos);
  EXPECT_FALSE(load_udp_key(dir_ + "/missing", b, &err));
}

// --- over a real socket -----------------------------------------------------------------

HandFrame sample_frame(std::int64_t k) {
  HandFrame f;
  f.source_timestamp_us = 5'000'000 + k * 9000;
  f.source_frame_id = 100 + k;
  HandSample& r = f.hand(kin::Hand::kRight);
  r.present = true;
  r.tracking_id = 8;
  r.palm_position_mm = {10.0 + static_cast<double>(k), 150.0, 0.0};
  r.confidence = 1.0F;
  r.extended_fingers = 5;
  return f;
}

using test::eventually;

TEST(UdpSource, LocalhostEndToEndWithAttacks) {
  const UdpKey key = key_of(3);
  UdpReceiverConfig cfg;
  cfg.bind_address = "127.0.0.1";
  UdpSource src(0, key, cfg, ValidatorConfig{});
  std::string err;
  ASSERT_TRUE(src.start(&err)) << err;
  ASSERT_NE(src.bound_port(), 0);
  const std::string dest = "127.0.0.1:" + std::to_string(src.bound_port());

  UdpSender good;
  ASSERT_TRUE(good.open(dest, key, 1, &err)) << err;
  UdpSender wrong_key;
  ASSERT_TRUE(wrong_key.open(dest, key_of(4), 1, &err)) << err;

  // Good frames.
  for (int k = 0; k < 5; ++k) {
    ASSERT_TRUE(good.send(sample_frame(k)));
  }
  ASSERT_TRUE(eventually([&] { return src.status().published == 5; }));
  HandFrame f;
  ASSERT_EQ(src.frames().wait_next(0, 1'000'000'000, f), WaitStatus::kOk);
  EXPECT_EQ(f.source_frame_id, 104);
  EXPECT_DOUBLE_EQ(f.hand(kin::Hand::kRight).palm_position_mm[0], 14.0);
  EXPECT_FALSE(f.hand(kin::Hand::kLeft).present);

  // Attacks: wrong key, a captured datagram replayed, truncated and oversize copies.
  std::array<std::uint8_t, kUdpMaxDatagramBytes> captured{};
  const std::size_t n = good.encode(sample_frame(5), captured);
  ASSERT_GT(n, 0U);
  ASSERT_TRUE(good.send_bytes(std::span<const std::uint8_t>(captured.data(), n)));
  ASSERT_TRUE(good.send_bytes(std::span<const std::uint8_t>(captured.data(), n)));  // replay
  ASSERT_TRUE(wrong_key.send(sample_frame(6)));
  ASSERT_TRUE(good.send_bytes(std::span<const std::uint8_t>(captured.data(), n - 10)));
  std::array<std::uint8_t, 1500> big{};
  std::memcpy(big.data(), captured.data(), n);
  ASSERT_TRUE(good.send_bytes(big));
  ASSERT_TRUE(good.send(sample_frame(7)));

  ASSERT_TRUE(eventually([&] { return src.status().messages >= 11; }));
  const SourceStatus s = src.status();
  auto count = [&](DatagramStatus d) { return s.datagrams[static_cast<std::size_t>(d)]; };
  EXPECT_EQ(count(DatagramStatus::kOk), 7U);  // 0..5 and 7
  EXPECT_EQ(count(DatagramStatus::kReplayed), 1U);
  EXPECT_EQ(count(DatagramStatus::kBadMac), 1U);
  EXPECT_EQ(count(DatagramStatus::kTruncated), 1U);
  EXPECT_EQ(count(DatagramStatus::kOversize), 1U);
  EXPECT_EQ(s.published, 7U);  // nothing rejected was published
  ASSERT_EQ(src.frames().wait_next(f.sequence, 1'000'000'000, f), WaitStatus::kOk);
  EXPECT_EQ(f.source_frame_id, 107);
  EXPECT_NE(format_status(s).find("input.udp.replayed 1"), std::string::npos) << format_status(s);
  src.stop();
  EXPECT_EQ(src.frames().wait_next(f.sequence, 0, f), WaitStatus::kClosed);
}

// A UdpSource started on a loopback port with key 3, and a sender with that key aimed at it.
class UdpLoopback : public ::testing::Test {
 protected:
  void SetUp() override {
    UdpReceiverConfig cfg;
    cfg.bind_address = "127.0.0.1";
    src = std::make_unique<UdpSource>(0, key, cfg, ValidatorConfig{});
    std::string err;
    ASSERT_TRUE(src->start(&err)) << err;
    ASSERT_TRUE(tx.open("127.0.0.1:" + std::to_string(src->bound_port()), key, 1, &err)) << err;
  }
  void TearDown() override { src->stop(); }

  const UdpKey key = key_of(3);
  std::unique_ptr<UdpSource> src;
  UdpSender tx;
};

// Issue 15, end to end: the sender (holding the key) sends one datagram with sequence
// 2^64-1 whose frame the validator refuses (its timestamp repeats the previous frame's). The
// sender's next datagrams must still be accepted.
TEST_F(UdpLoopback, ARefusedFrameDoesNotLockItsSenderOut) {
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(tx.send(sample_frame(k)));
  }
  ASSERT_TRUE(eventually([&] { return src->status().published == 3; }));
  const std::uint64_t next = tx.next_sequence();
  tx.set_next_sequence(UINT64_MAX);
  ASSERT_TRUE(tx.send(sample_frame(2)));  // authenticated, but timestamp_repeated
  ASSERT_TRUE(eventually([&] { return src->status().validation.frames_rejected == 1; }));
  tx.set_next_sequence(next);
  for (int k = 3; k < 6; ++k) {
    ASSERT_TRUE(tx.send(sample_frame(k)));
  }
  ASSERT_TRUE(eventually([&] { return src->status().messages >= 7; }));
  EXPECT_TRUE(eventually([&] { return src->status().published == 6; }, 5'000))
      << format_status(src->status());
  const SourceStatus s = src->status();
  EXPECT_EQ(s.datagrams[static_cast<std::size_t>(DatagramStatus::kReplayed)], 0U);
}

// Issue 15: frames with recorded 9 ms timestamps sent as fast as the socket takes them (a
// flood replaying a recording) are refused once their source clock has run more than
// max_source_lead_us (250 ms) ahead of their arrival: the arms must not fast-forward.
TEST_F(UdpLoopback, AFloodFasterThanRealTimeIsRejected) {
  for (int k = 0; k < 200; ++k) {  // 1.8 s of source time, sent in a few ms
    ASSERT_TRUE(tx.send(sample_frame(k)));
  }
  // Localhost may drop a few datagrams on a loaded machine.
  ASSERT_TRUE(eventually([&] { return src->status().frames_in >= 150; }, 5'000))
      << format_status(src->status());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const SourceStatus s = src->status();
  // However slow the host, 200 datagrams take far less than the 1.55 s it would need for
  // more than ~60 of them to pass.
  EXPECT_LT(s.published, 100U) << format_status(s);
  EXPECT_NE(format_status(s).find("input.validation.rejected.source_clock_fast"), std::string::npos)
      << format_status(s);
}

TEST(UdpSource, RefusesToStartWithoutAGoodKeyFileOrAllowList) {
  UdpReceiverConfig cfg;
  UdpSource no_key(0, cfg, ValidatorConfig{});
  std::string err;
  EXPECT_FALSE(no_key.start(&err));
  EXPECT_NE(err.find("input.udp.key_file"), std::string::npos) << err;
  cfg.key_file = "/nonexistent/c3.key";
  UdpSource missing(0, cfg, ValidatorConfig{});
  EXPECT_FALSE(missing.start(&err));
  EXPECT_NE(err.find("input.udp.key_file"), std::string::npos) << err;
  EXPECT_EQ(missing.status().state, SourceState::kFailed);
  UdpReceiverConfig c2;
  c2.allow.clear();
  EXPECT_NE(c2.validate().message().find("input.udp.allow"), std::string::npos);
  c2 = UdpReceiverConfig{};
  c2.bind_address = "any";
  EXPECT_NE(c2.validate().message().find("input.udp.bind_address"), std::string::npos);
}

}  // namespace
}  // namespace c3::comms
