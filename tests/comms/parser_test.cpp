// The Leap v6 parser and the recording loader on real recordings: frame counts, hand types,
// ids, spot values, finger counts and interval statistics for every recording; the
// bundled ones (data/) always, the shared set (../shared/data/leap or
// $C3_LEAP_RECORDINGS) when it is present, also stripped to what protocols v1 to v5 carry.
// Then the parser's handling of optional,
// missing, mistyped and hostile input, and the loader's errors.
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include <gtest/gtest.h>

#include "c3/comms/leap_json.hpp"
#include "c3/comms/recording.hpp"
#include "c3/kin/robot.hpp"

namespace c3::comms {
namespace {

struct Expect {
  const char* name;  // file stem
  bool bundled;      // in data/ as .v6.jsonl.gz
  std::size_t frames;
  std::size_t left_frames;
  std::size_t right_frames;
  std::int64_t first_id, first_ts, last_id, last_ts;
  HandType first_type;
  std::int32_t first_hand_id;
  Vec3 first_pos, first_normal;
  double first_conf;
  Vec3 mid_pos, mid_dir;  // last hand of frame frames/2
  double mid_grab, mid_pinch;
  std::map<int, std::size_t> extended;  // extended-finger count -> hands
  std::int64_t dt_min, dt_median, dt_max;
};

// Values read from the recordings themselves (python3 json, independent of this parser).
const Expect kRecordings[] = {
    {"three-claps",
     true,
     403,
     403,
     403,
     156264,
     5321563039,
     156666,
     5325286856,
     HandType::kLeft,
     23,
     {-70.9099, 169.014, 6.89276},
     {0.731741, -0.593277, -0.335526},
     0.989423,
     {51.7363, 161.518, 9.29592},
     {-0.0670741, 0.106759, -0.99202},
     0,
     0,
     {{5, 806}},
     8842,
     9026,
     27208},
    {"rollAndPitchWithEntry",
     true,
     808,
     0,
     808,
     142744,
     12516330162,
     143551,
     12523467506,
     HandType::kRight,
     11,
     {-64.1042, 121.586, 121.606},
     {-0.286229, -0.860736, -0.42096},
     0.857079,
     {38.2261, 168.24, -7.10306},
     {-0.0634498, 0.580611, -0.811705},
     0,
     0,
     {{4, 2}, {5, 806}},
     4782,
     8650,
     26070},
    {"confidence-demo",
     false,
     1080,
     0,
     1080,
     130830,
     4875127412,
     131909,
     4885097011,
     HandType::kRight,
     17,
     {68.2497, 140.545, 26.2992},
     {-0.390859, -0.82475, -0.408676},
     0.813022,
     {24.508, 103.422, 3.75236},
     {-0.168002, 0.55379, -0.815532},
     0.104966,
     0,
     {{1, 286}, {2, 14}, {3, 6}, {4, 10}, {5, 764}},
     8766,
     9032,
     36113},
    {"grab",
     false,
     374,
     0,
     374,
     139225,
     12439534551,
     139598,
     12442838692,
     HandType::kRight,
     12,
     {70.998, 185.083, 12.2664},
     {-0.131365, -0.683878, -0.717673},
     0.988509,
     {69.1408, 196.591, 24.3534},
     {-0.235113, 0.484581, -0.842558},
     0,
     0,
     {{0, 171}, {1, 13}, {2, 7}, {3, 3}, {4, 35}, {5, 145}},
     8426,
     8668,
     25989},
    {"pinch",
     false,
     307,
     0,
     307,
     132892,
     12281639066,
     133198,
     12284327437,
     HandType::kRight,
     31,
     {38.4326, 155.332, 54.9802},
     {0.0210362, -0.689633, -0.723854},
     1,
     {37.168, 157.32, 59.4249},
     {-0.205924, 0.736632, -0.64418},
     0,
     1,
     {{3, 131}, {4, 49}, {5, 127}},
     8447,
     8660,
     26089},
    {"test-paddle-rightwards",
     false,
     367,
     0,
     367,
     139203,
     5007213866,
     139569,
     5010922712,
     HandType::kRight,
     17,
     {6.62046, 159.342, -19.8996},
     {-0.968758, -0.129835, -0.211306},
     0.716355,
     {128.693, 143.375, 13.0386},
     {0.831878, -0.14725, -0.535067},
     0.96071,
     0.0825784,
     {{0, 29}, {1, 179}, {2, 17}, {3, 19}, {4, 6}, {5, 117}},
     9928,
     10126,
     10449},
};

bool exists(const std::string& p) {
  struct stat st {};
  return stat(p.c_str(), &st) == 0;
}

std::string shared_dir() {
  if (const char* env = std::getenv("C3_LEAP_RECORDINGS"); env != nullptr && exists(env)) {
    return env;
  }
  for (const char* d : {C3_SHARED_LEAP_DIR, "/work/shared/data/leap"}) {
    if (exists(d)) {
      return d;
    }
  }
  return {};
}

// The files a recording is checked on: the bundled .gz and/or the shared plain file.
std::vector<std::string> files_for(const Expect& e) {
  std::vector<std::string> files;
  if (e.bundled) {
    files.push_back(std::string(C3_DATA_DIR) + "/" + e.name + ".v6.jsonl.gz");
  }
  if (const std::string d = shared_dir(); !d.empty()) {
    const std::string f = d + "/" + e.name + ".v6.jsonl";
    if (exists(f)) {
      files.push_back(f);
    }
  }
  return files;
}

void expect_vec(const Vec3& a, const Vec3& b, const char* what) {
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(a[i], b[i]) << what << "[" << i << "]";
  }
}

class RecordingTest : public ::testing::TestWithParam<Expect> {};

TEST_P(RecordingTest, ParserReadsEveryFrame) {
  const Expect& e = GetParam();
  const auto files = files_for(e);
  if (files.empty()) {
    GTEST_SKIP() << e.name << ": not bundled and the shared recordings (" << C3_SHARED_LEAP_DIR
                 << ", $C3_LEAP_RECORDINGS) are absent";
  }
  for (const std::string& file : files) {
    SCOPED_TRACE(file);
    std::vector<std::string> lines;
    std::string err;
    ASSERT_EQ(read_lines(file, lines, &err), LoadStatus::kOk) << err;
    std::vector<FrameCandidate> frames;
    ParsedMessage m;
    std::size_t left = 0;
    std::size_t right = 0;
    std::map<int, std::size_t> ext;
    for (const std::string& l : lines) {
      if (l.empty()) {
        continue;
      }
      ASSERT_EQ(parse_leap_message(l, m), ParseStatus::kOk);
      ASSERT_EQ(m.kind, MessageKind::kFrame);
      frames.push_back(m.frame);
      for (std::size_t i = 0; i < m.frame.hand_count; ++i) {
        const CandidateHand& h = m.frame.hands[i];
        left += h.type == HandType::kLeft ? 1 : 0;
        right += h.type == HandType::kRight ? 1 : 0;
        ++ext[h.extended_fingers];
      }
    }
    ASSERT_EQ(frames.size(), e.frames);
    EXPECT_EQ(left, e.left_frames);
    EXPECT_EQ(right, e.right_frames);
    EXPECT_EQ(ext, e.extended);
    const FrameCandidate& f0 = frames.front();
    EXPECT_EQ(f0.source_frame_id, e.first_id);
    EXPECT_EQ(f0.source_timestamp_us, e.first_ts);
    EXPECT_EQ(frames.back().source_frame_id, e.last_id);
    EXPECT_EQ(frames.back().source_timestamp_us, e.last_ts);
    EXPECT_EQ(f0.hands[0].type, e.first_type);
    EXPECT_EQ(f0.hands[0].tracking_id, e.first_hand_id);
    expect_vec(f0.hands[0].palm_position_mm, e.first_pos, "first palmPosition");
    expect_vec(f0.hands[0].palm_normal, e.first_normal, "first palmNormal");
    EXPECT_DOUBLE_EQ(f0.hands[0].confidence, e.first_conf);
    const FrameCandidate& fm = frames[frames.size() / 2];
    const CandidateHand& hm = fm.hands[fm.hand_count - 1];
    expect_vec(hm.palm_position_mm, e.mid_pos, "mid palmPosition");
    expect_vec(hm.direction, e.mid_dir, "mid direction");
    EXPECT_DOUBLE_EQ(hm.grab_strength, e.mid_grab);
    EXPECT_DOUBLE_EQ(hm.pinch_strength, e.mid_pinch);
  }
}

TEST_P(RecordingTest, LoaderAcceptsEveryFrameWithDerivedTimes) {
  const Expect& e = GetParam();
  const auto files = files_for(e);
  if (files.empty()) {
    GTEST_SKIP() << e.name << ": shared recordings absent";
  }
  for (const std::string& file : files) {
    SCOPED_TRACE(file);
    LoadOptions opt;
    opt.start_ns = 5'000'000'000;
    std::string err;
    auto r = load_recording(file, opt, &err);
    ASSERT_TRUE(r.ok()) << err;
    const Recording& rec = r.value();
    // The default validation accepts all of this real data: no frame and no hand dropped.
    ASSERT_EQ(rec.frames.size(), e.frames);
    EXPECT_EQ(rec.validation.frames_rejected, 0U);
    EXPECT_EQ(rec.validation.hands_rejected, 0U);
    EXPECT_EQ(rec.stats.parse_errors, 0U);
    EXPECT_EQ(rec.stats.frames_with_left, e.left_frames);
    EXPECT_EQ(rec.stats.frames_with_right, e.right_frames);
    EXPECT_EQ(rec.stats.interval_min_us, e.dt_min);
    EXPECT_EQ(rec.stats.interval_median_us, e.dt_median);
    EXPECT_EQ(rec.stats.interval_max_us, e.dt_max);
    EXPECT_NEAR(rec.stats.duration_s(), static_cast<double>(e.last_ts - e.first_ts) * 1e-6, 1e-9);
    // One track per hand over the whole recording (no re-acquisition).
    EXPECT_EQ(rec.validation.acquisitions,
              (e.left_frames > 0 ? 1U : 0U) + (e.right_frames > 0 ? 1U : 0U));
    for (std::size_t i = 0; i < rec.frames.size(); ++i) {
      const HandFrame& f = rec.frames[i];
      ASSERT_EQ(f.sequence, i + 1);
      ASSERT_EQ(f.timestamp_ns, opt.start_ns + (f.source_timestamp_us - e.first_ts) * 1000);
    }
    const HandFrame& f0 = rec.frames.front();
    const HandSample& h0 =
        f0.hand(e.first_type == HandType::kLeft ? kin::Hand::kLeft : kin::Hand::kRight);
    EXPECT_TRUE(h0.present);
    EXPECT_EQ(h0.tracking_id, e.first_hand_id);
    expect_vec(h0.palm_position_mm, e.first_pos, "loaded first palmPosition");
    EXPECT_EQ(h0.acquisition, 1U);
  }
}

// The recording as a protocol v1-v5 service sends it (issue 11 item 6): no hand type and none
// of the 2.0 fields (confidence, grab, pinch, extended). The validator infers the types
// (validator_stages::infer_types): every hand is kept, each track stays on one side, and
// where both hands are seen they land on their true sides.
TEST_P(RecordingTest, WithoutHandTypesEveryHandIsKept) {
  const Expect& e = GetParam();
  const auto files = files_for(e);
  if (files.empty()) {
    GTEST_SKIP() << e.name << ": shared recordings absent";
  }
  std::vector<std::string> lines;
  ASSERT_EQ(read_lines(files.front(), lines), LoadStatus::kOk);
  const std::string path = ::testing::TempDir() + "/untyped-" + e.name + ".jsonl";
  {
    std::ofstream o(path);
    o << "{\"version\":3}\n";
    for (const std::string& l : lines) {
      if (l.empty()) {
        continue;
      }
      nlohmann::json j = nlohmann::json::parse(l);
      for (auto& h : j["hands"]) {
        for (const char* k : {"type", "confidence", "grabStrength", "pinchStrength"}) {
          h.erase(k);
        }
      }
      for (auto& pt : j["pointables"]) {
        pt.erase("extended");
      }
      o << j.dump() << "\n";
    }
  }
  auto typed = load_recording(files.front());
  std::string err;
  auto untyped = load_recording(path, {}, &err);
  unlink(path.c_str());
  ASSERT_TRUE(typed.ok());
  ASSERT_TRUE(untyped.ok()) << err;
  const Recording& rt = typed.value();
  const Recording& ru = untyped.value();
  ASSERT_EQ(ru.frames.size(), e.frames);
  EXPECT_EQ(ru.stats.parse_errors, 0U);
  EXPECT_EQ(ru.validation.hands_rejected, 0U);
  EXPECT_EQ(ru.validation.hands_accepted, e.left_frames + e.right_frames);
  EXPECT_EQ(ru.validation.acquisitions, rt.validation.acquisitions);
  const bool both = e.left_frames > 0 && e.right_frames > 0;
  for (std::size_t i = 0; i < ru.frames.size(); ++i) {
    for (const kin::Hand side : {kin::Hand::kLeft, kin::Hand::kRight}) {
      const HandSample& a = ru.frames[i].hand(side);
      const HandSample& b = rt.frames[i].hand(side);
      if (both) {
        ASSERT_EQ(a.present, b.present) << "frame " << i;
        ASSERT_EQ(a.tracking_id, b.tracking_id) << "frame " << i;
      }
      if (a.present) {
        EXPECT_DOUBLE_EQ(a.confidence, 1.0F);
        EXPECT_EQ(a.grab_strength, 0.0F);
        EXPECT_EQ(a.extended_fingers, 0);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Recordings, RecordingTest, ::testing::ValuesIn(kRecordings),
                         [](const ::testing::TestParamInfo<Expect>& i) {
                           std::string n = i.param.name;
                           for (char& c : n) {
                             c = c == '-' ? '_' : c;
                           }
                           return n;
                         });

TEST(Recordings, BundledFilesEqualTheSharedOnes) {
  const std::string d = shared_dir();
  if (d.empty()) {
    GTEST_SKIP() << "shared recordings absent";
  }
  for (const char* n : {"three-claps", "rollAndPitchWithEntry"}) {
    std::vector<std::string> a;
    std::vector<std::string> b;
    ASSERT_EQ(read_lines(std::string(C3_DATA_DIR) + "/" + n + ".v6.jsonl.gz", a), LoadStatus::kOk);
    ASSERT_EQ(read_lines(d + "/" + n + ".v6.jsonl", b), LoadStatus::kOk);
    EXPECT_EQ(a, b) << n;
  }
}

// --- parser cases -----------------------------------------------------------------------

std::string first_line() {
  std::vector<std::string> lines;
  EXPECT_EQ(read_lines(std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz", lines),
            LoadStatus::kOk);
  return lines.at(0);
}

using json = nlohmann::json;

ParseStatus parse(const std::string& s, ParsedMessage& m) {
  return parse_leap_message(s, m);
}

TEST(LeapParser, VersionAndEventMessages) {
  ParsedMessage m;
  ASSERT_EQ(parse(R"({"serviceVersion":"2.3.1+33747","version":6})", m), ParseStatus::kOk);
  EXPECT_EQ(m.kind, MessageKind::kVersion);
  EXPECT_EQ(m.version, 6);
  EXPECT_EQ(m.service_version, "2.3.1+33747");
  ASSERT_EQ(parse(R"({"version":7})", m), ParseStatus::kOk);
  EXPECT_EQ(m.version, 7);
  EXPECT_TRUE(m.service_version.empty());
  EXPECT_EQ(parse(R"({"version":"six"})", m), ParseStatus::kWrongType);
  ASSERT_EQ(parse(R"({"event":{"type":"deviceEvent","state":{"streaming":true}}})", m),
            ParseStatus::kOk);
  EXPECT_EQ(m.kind, MessageKind::kEvent);
  ASSERT_EQ(parse(R"({"something":"else"})", m), ParseStatus::kOk);
  EXPECT_EQ(m.kind, MessageKind::kOther);
}

TEST(LeapParser, OptionalFieldsMayBeAbsent) {
  ParsedMessage full;
  ASSERT_EQ(parse(first_line(), full), ParseStatus::kOk);
  json j = json::parse(first_line());
  // What newer services omit, and everything beyond the hand pose.
  for (const char* k :
       {"interactionBox", "r", "s", "t", "pointables", "gestures", "currentFrameRate"}) {
    j.erase(k);
  }
  for (auto& h : j["hands"]) {
    for (const char* k :
         {"stabilizedPalmPosition", "r", "s", "t", "sphereCenter", "sphereRadius", "timeVisible"}) {
      h.erase(k);
    }
  }
  ParsedMessage slim;
  ASSERT_EQ(parse(j.dump(), slim), ParseStatus::kOk);
  ASSERT_EQ(slim.frame.hand_count, 2);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(slim.frame.hands[i].palm_position_mm, full.frame.hands[i].palm_position_mm);
    EXPECT_EQ(slim.frame.hands[i].direction, full.frame.hands[i].direction);
    EXPECT_EQ(slim.frame.hands[i].extended_fingers, -1);  // unknown without pointables
    EXPECT_EQ(full.frame.hands[i].extended_fingers, 5);
  }
  // Strengths and confidence are optional too (services before 2.0): 0, 0, 1.
  for (auto& h : j["hands"]) {
    h.erase("grabStrength");
    h.erase("pinchStrength");
    h.erase("confidence");
  }
  ASSERT_EQ(parse(j.dump(), slim), ParseStatus::kOk);
  EXPECT_EQ(slim.frame.hands[0].grab_strength, 0.0);
  EXPECT_EQ(slim.frame.hands[0].confidence, 1.0);
  // A frame without hands is a frame.
  ASSERT_EQ(parse(R"({"id":5,"timestamp":100,"hands":[]})", slim), ParseStatus::kOk);
  EXPECT_EQ(slim.kind, MessageKind::kFrame);
  EXPECT_EQ(slim.frame.hand_count, 0);
}

TEST(LeapParser, RequiredFieldsAndTypes) {
  const json base = json::parse(first_line());
  ParsedMessage m;
  auto with = [&](auto edit) {
    json j = base;
    edit(j);
    return parse(j.dump(), m);
  };
  EXPECT_EQ(with([](json& j) { j.erase("timestamp"); }), ParseStatus::kMissingField);
  EXPECT_EQ(with([](json& j) { j.erase("id"); }), ParseStatus::kMissingField);
  EXPECT_EQ(with([](json& j) { j.erase("hands"); }), ParseStatus::kMissingField);
  EXPECT_EQ(with([](json& j) { j["hands"] = "none"; }), ParseStatus::kWrongType);
  for (const char* k : {"id", "palmPosition", "palmVelocity", "palmNormal", "direction"}) {
    EXPECT_EQ(with([&](json& j) { j["hands"][1].erase(k); }), ParseStatus::kMissingField) << k;
  }
  // No type (protocols v1 to v5), or a null one: untyped, for the validator to infer.
  EXPECT_EQ(with([](json& j) { j["hands"][1].erase("type"); }), ParseStatus::kOk);
  EXPECT_EQ(m.frame.hands[1].type, HandType::kUntyped);
  EXPECT_EQ(m.frame.hands[0].type, HandType::kLeft);
  EXPECT_EQ(with([](json& j) { j["hands"][0]["type"] = nullptr; }), ParseStatus::kOk);
  EXPECT_EQ(m.frame.hands[0].type, HandType::kUntyped);
  EXPECT_EQ(with([](json& j) {
              j["hands"][0]["palmPosition"] = {1.0, 2.0};
            }),
            ParseStatus::kWrongType);
  EXPECT_EQ(with([](json& j) { j["hands"][0]["palmNormal"] = "up"; }), ParseStatus::kWrongType);
  EXPECT_EQ(with([](json& j) { j["hands"][0]["direction"][2] = "x"; }), ParseStatus::kWrongType);
  EXPECT_EQ(with([](json& j) { j["hands"][0]["type"] = 1; }), ParseStatus::kWrongType);
  EXPECT_EQ(with([](json& j) { j["hands"][0]["grabStrength"] = "tight"; }),
            ParseStatus::kWrongType);
  EXPECT_EQ(with([](json& j) { j["hands"][0] = 3; }), ParseStatus::kWrongType);
  EXPECT_EQ(with([](json& j) { j["timestamp"] = 1.5; }), ParseStatus::kOutOfRange);
  EXPECT_EQ(with([](json& j) { j["timestamp"] = 1e30; }), ParseStatus::kOutOfRange);
  EXPECT_EQ(with([](json& j) { j["timestamp"] = 18446744073709551615ULL; }),
            ParseStatus::kOutOfRange);
  EXPECT_EQ(with([](json& j) { j["hands"][0]["id"] = 4294967296LL; }), ParseStatus::kOutOfRange);
  EXPECT_EQ(with([](json& j) { j["pointables"] = 7; }), ParseStatus::kWrongType);
  EXPECT_EQ(with([](json& j) { j["pointables"][0]["extended"] = "yes"; }), ParseStatus::kWrongType);
  // An integral float is an integer (some services print ids so).
  EXPECT_EQ(with([](json& j) { j["id"] = 156264.0; }), ParseStatus::kOk);
  EXPECT_EQ(m.frame.source_frame_id, 156264);
  // An unknown hand type parses; the validator drops that hand.
  EXPECT_EQ(with([](json& j) { j["hands"][0]["type"] = "middle"; }), ParseStatus::kOk);
  EXPECT_EQ(m.frame.hands[0].type, HandType::kUnknown);
  // More hands than the candidate can hold.
  EXPECT_EQ(with([](json& j) {
              for (int i = 0; i < 3; ++i) {
                j["hands"].push_back(j["hands"][0]);
              }
            }),
            ParseStatus::kTooManyHands);
}

TEST(LeapParser, HostileInput) {
  ParsedMessage m;
  EXPECT_EQ(parse("", m), ParseStatus::kNotJson);
  EXPECT_EQ(parse("{\"id\":1,", m), ParseStatus::kNotJson);
  EXPECT_EQ(parse("NaN", m), ParseStatus::kNotJson);
  EXPECT_EQ(parse("[1,2,3]", m), ParseStatus::kNotObject);
  EXPECT_EQ(parse("\"hands\"", m), ParseStatus::kNotObject);
  EXPECT_EQ(
      parse(R"({"id":1,"timestamp":2,"hands":[{"id":1,"type":"left","palmPosition":[NaN,0,0]}]})",
            m),
      ParseStatus::kNotJson);
  // Deep nesting must not overflow the stack.
  const std::string deep = std::string(200'000, '[') + std::string(200'000, ']');
  EXPECT_EQ(parse_leap_message(deep, m, 1U << 20), ParseStatus::kNotObject);
  EXPECT_EQ(parse_leap_message(std::string(100, ' '), m, 50), ParseStatus::kTooLarge);
  // A huge number parses as inf (or fails); either way no frame value is trusted here.
  const ParseStatus s = parse(
      R"({"id":1,"timestamp":2,"hands":[{"id":1,"type":"left","palmPosition":[1e999,0,0],"palmVelocity":[0,0,0],"palmNormal":[0,-1,0],"direction":[0,0,-1]}]})",
      m);
  if (s == ParseStatus::kOk) {
    EXPECT_FALSE(std::isfinite(m.frame.hands[0].palm_position_mm[0]));
  }
}

// --- loader errors ----------------------------------------------------------------------

class LoaderFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/c3-rec-XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    for (const std::string& f : made_) {
      unlink(f.c_str());
    }
    rmdir(dir_.c_str());
  }
  std::string file(const std::string& name, const std::string& content) {
    const std::string p = dir_ + "/" + name;
    std::ofstream(p, std::ios::binary) << content;
    made_.push_back(p);
    return p;
  }
  std::string dir_;
  std::vector<std::string> made_;
};

TEST_F(LoaderFiles, HandshakeEventsAndBadLinesAreCountedAndSkipped) {
  std::vector<std::string> lines;
  ASSERT_EQ(read_lines(std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz", lines),
            LoadStatus::kOk);
  std::string content = "{\"serviceVersion\":\"2.0.0\",\"version\":6}\r\n\n";
  content += "{\"event\":{\"type\":\"deviceEvent\"}}\n";
  content += "not json\n";
  for (std::size_t i = 0; i < 50; ++i) {
    content += lines[i] + "\n";
  }
  content += "{\"id\":1,\"timestamp\":5}";  // no final newline; a frame without hands
  const std::string p = file("mixed.v6.jsonl", content);
  std::string err;
  auto r = load_recording(p, {}, &err);
  ASSERT_TRUE(r.ok()) << err;
  EXPECT_EQ(r.value().frames.size(), 50U);
  EXPECT_EQ(r.value().stats.version_messages, 1U);
  EXPECT_EQ(r.value().stats.other_messages, 1U);
  EXPECT_EQ(r.value().stats.parse_errors, 2U);
  EXPECT_EQ(r.value().parse_errors[static_cast<std::size_t>(ParseStatus::kNotJson)], 1U);
  EXPECT_EQ(r.value().parse_errors[static_cast<std::size_t>(ParseStatus::kMissingField)], 1U);
  LoadOptions few;
  few.max_frames = 10;
  EXPECT_EQ(load_recording(p, few).value().frames.size(), 10U);
}

TEST_F(LoaderFiles, PlainAndGzipReadTheSame) {
  std::vector<std::string> gz;
  ASSERT_EQ(read_lines(std::string(C3_DATA_DIR) + "/rollAndPitchWithEntry.v6.jsonl.gz", gz),
            LoadStatus::kOk);
  std::string content;
  for (const std::string& l : gz) {
    content += l + "\n";
  }
  const std::string p = file("plain.v6.jsonl", content);
  std::vector<std::string> plain;
  ASSERT_EQ(read_lines(p, plain), LoadStatus::kOk);
  EXPECT_EQ(plain, gz);
}

// A Leap v6 frame with one right hand held still at x_mm (generated recordings).
std::string still_frame(std::int64_t id, std::int64_t ts_us, double x_mm = 0.0) {
  return "{\"id\":" + std::to_string(id) + ",\"timestamp\":" + std::to_string(ts_us) +
         ",\"hands\":[{\"id\":7,\"type\":\"right\",\"palmPosition\":[" + std::to_string(x_mm) +
         ",200,0],\"palmVelocity\":[0,0,0],\"palmNormal\":[0,-1,0],\"direction\":[0,0,-1]," +
         "\"confidence\":1}]}";
}

// 100 frames at 10 ms, a clock step of `jump_us`, 100 more frames at 10 ms.
std::string jumped_recording(std::int64_t jump_us) {
  std::string content;
  std::int64_t ts = 1'000'000'000;
  for (int i = 0; i < 200; ++i) {
    if (i == 100) {
      ts += jump_us;
    } else if (i > 0) {
      ts += 10'000;
    }
    content += still_frame(1000 + i, ts) + "\n";
  }
  return content;
}

// Issue 15 item 7: a clock that jumps (a day forwards or backwards) is followed by the
// validator as a resync; the derived (simulated) clock must not run through the jump but
// show it as one gap of max_jump_us, so that a simulation stays short and the controller
// sees the frames before and after as separate (input loss, new acquisition epochs).
TEST_F(LoaderFiles, ClockJumpIsOneGapInDerivedTime) {
  constexpr std::int64_t kDayUs = 86'400'000'000;
  for (const std::int64_t jump : {kDayUs, -kDayUs}) {
    SCOPED_TRACE(jump);
    LoadOptions opt;
    opt.start_ns = 300'000'000;
    std::string err;
    auto r = load_recording(
        file("jump" + std::to_string(jump > 0) + ".v6.jsonl", jumped_recording(jump)), opt, &err);
    ASSERT_TRUE(r.ok()) << err;
    const Recording& rec = r.value();
    EXPECT_EQ(rec.validation.resyncs, 1U);
    // resync_frames (3) frames after the jump: the first two are rejected, the third is the
    // resync; every later one is accepted.
    ASSERT_EQ(rec.frames.size(), 198U);
    const std::int64_t gap_ns = opt.validation.max_jump_us * 1000;
    for (std::size_t i = 1; i < rec.frames.size(); ++i) {
      const std::int64_t d = rec.frames[i].timestamp_ns - rec.frames[i - 1].timestamp_ns;
      ASSERT_EQ(d, i == 100 ? gap_ns : 10'000'000) << "frame " << i;
    }
    EXPECT_EQ(rec.frames.front().timestamp_ns, opt.start_ns);
    // The statistics describe the stream, not the jump.
    EXPECT_EQ(rec.stats.interval_max_us, 10'000);
    EXPECT_NEAR(rec.stats.duration_s(), 196 * 0.010 + 1.0, 1e-9);  // 197 intervals, one the gap
    // The hand is re-acquired after the jump: the frames after it are a new track.
    EXPECT_EQ(rec.frames[99].hand(kin::Hand::kRight).acquisition, 1U);
    EXPECT_EQ(rec.frames[100].hand(kin::Hand::kRight).acquisition, 2U);
  }
}

// Bytes after the end of the gzip stream are not part of the recording: refused, not
// silently ignored.
TEST_F(LoaderFiles, GzipWithTrailingJunkIsRefused) {
  std::ifstream in(std::string(C3_DATA_DIR) + "/rollAndPitchWithEntry.v6.jsonl.gz",
                   std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 100U);
  std::string err;
  std::vector<std::string> lines;
  EXPECT_EQ(read_lines(file("ok.v6.jsonl.gz", bytes), lines, &err), LoadStatus::kOk) << err;
  const std::size_t n = lines.size();
  EXPECT_GT(n, 100U);
  for (const std::string& junk :
       {std::string("garbage after the stream\n"), std::string(1, '\0')}) {
    err.clear();
    EXPECT_EQ(read_lines(file("junk.v6.jsonl.gz", bytes + junk), lines, &err),
              LoadStatus::kReadFailed)
        << junk.size();
    EXPECT_NE(err.find("junk.v6.jsonl.gz"), std::string::npos) << err;
    EXPECT_NE(err.find("after the gzip stream"), std::string::npos) << err;
  }
  // The start of a second member that ends early is a truncated stream.
  EXPECT_EQ(read_lines(file("half.v6.jsonl.gz", bytes + bytes.substr(0, 12)), lines, &err),
            LoadStatus::kReadFailed);
  // Two gzip members one after the other are one valid stream (gzip(1) concatenation).
  EXPECT_EQ(read_lines(file("twice.v6.jsonl.gz", bytes + bytes), lines, &err), LoadStatus::kOk)
      << err;
  EXPECT_EQ(lines.size(), 2 * n);
}

TEST_F(LoaderFiles, Errors) {
  std::string err;
  auto missing = load_recording(dir_ + "/nope.v6.jsonl", {}, &err);
  EXPECT_EQ(missing.error(), LoadStatus::kOpenFailed);
  EXPECT_NE(err.find("nope.v6.jsonl"), std::string::npos);
  auto junk = load_recording(file("junk.v6.jsonl", "a\nb\n{\"version\":6}\n"), {}, &err);
  EXPECT_EQ(junk.error(), LoadStatus::kNoFrames);
  EXPECT_NE(err.find("no valid frames"), std::string::npos) << err;
  // A truncated gzip stream is an error, not a short recording.
  std::ifstream in(std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto cut = load_recording(file("cut.v6.jsonl.gz", bytes.substr(0, bytes.size() / 2)), {}, &err);
  EXPECT_EQ(cut.error(), LoadStatus::kReadFailed) << err;
  LoadOptions bad;
  bad.validation.max_speed_mm_s = 0.0;
  EXPECT_EQ(
      load_recording(std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz", bad, &err).error(),
      LoadStatus::kBadConfig);
  EXPECT_NE(err.find("max_speed_mm_s"), std::string::npos);
}

}  // namespace
}  // namespace c3::comms
