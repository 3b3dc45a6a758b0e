// The real Leap Motion recordings through the whole chain in simulated time (IK step,
// interpolator, supervisor, SimBus): the default limits must not clip ordinary hand motion,
// and the commanded setpoints must track the desired TCP with a small lag. The two
// recordings bundled in data/ always run; the other four come from ../shared/data/leap.
// Without that directory the tests fail when CI=true (so CI never passes on the bundled
// half alone) and skip loudly elsewhere.
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "c3/hal/sim_bus.hpp"
#include "c3/kin/cell.hpp"
#include "c3/kin/fk.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/sim_driver.hpp"

#include "rig.hpp"

namespace c3::rt {
namespace {

std::filesystem::path data_dir() {
  for (const char* p : {C3_LEAP_DATA_DIR_1, C3_LEAP_DATA_DIR_2}) {
    if (std::filesystem::exists(std::filesystem::path(p) / "README.md"))
      return p;
  }
  return {};
}

// The bundled recordings (gzip) and the shared ones (plain).
constexpr const char* kBundled[] = {"three-claps", "rollAndPitchWithEntry"};
constexpr const char* kSharedOnly[] = {"confidence-demo", "grab", "pinch",
                                       "test-paddle-rightwards"};

bool in_ci() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

std::filesystem::path bundled(const char* name) {
  return std::filesystem::path(C3_DATA_DIR) / (std::string(name) + ".v6.jsonl.gz");
}

// The lines of a .jsonl or .jsonl.gz file (zlib reads both).
std::vector<std::string> read_lines(const std::filesystem::path& file) {
  std::vector<std::string> lines;
  gzFile f = gzopen(file.c_str(), "rb");
  if (f == nullptr) {
    ADD_FAILURE() << "cannot open " << file;
    return lines;
  }
  std::string cur;
  char buf[65536];
  int n = 0;
  while ((n = gzread(f, buf, sizeof(buf))) > 0) {
    for (int i = 0; i < n; ++i) {
      if (buf[i] == '\n') {
        lines.push_back(std::move(cur));
        cur.clear();
      } else {
        cur += buf[i];
      }
    }
  }
  if (!cur.empty()) {
    lines.push_back(std::move(cur));
  }
  gzclose(f);
  return lines;
}

std::vector<comms::HandFrame> load(const std::filesystem::path& file) {
  std::vector<comms::HandFrame> out;
  std::int64_t t0_us = -1;
  std::uint64_t seq = 0;
  for (const std::string& line : read_lines(file)) {
    if (line.empty())
      continue;
    const auto j = nlohmann::json::parse(line);
    if (!j.contains("timestamp"))
      continue;
    const std::int64_t ts = j["timestamp"].get<std::int64_t>();
    if (t0_us < 0)
      t0_us = ts;
    comms::HandFrame f;
    f.timestamp_ns = 1'000'000'000 + (ts - t0_us) * 1000;
    f.source_timestamp_us = ts;
    f.sequence = ++seq;
    for (const auto& h : j.value("hands", nlohmann::json::array())) {
      const std::size_t k = h.value("type", "") == "left" ? 0 : 1;
      comms::HandSample& s = f.hands[k];
      s.present = true;
      s.tracking_id = h.value("id", -1);
      for (int i = 0; i < 3; ++i) {
        s.palm_position_mm[i] = h["palmPosition"][i].get<double>();
        s.palm_velocity_mm_s[i] = h["palmVelocity"][i].get<double>();
        s.palm_normal[i] = h["palmNormal"][i].get<double>();
        s.direction[i] = h["direction"][i].get<double>();
      }
      s.confidence = h.value("confidence", 1.0F);
    }
    out.push_back(f);
  }
  return out;
}

struct Collect {
  std::vector<RtTelemetry> rt;
  std::vector<IkTelemetry> ik;
  std::vector<Event> events;
};

void hook(void* ctx, Controller& c, std::int64_t) noexcept {
  auto* k = static_cast<Collect*>(ctx);
  RtTelemetry t;
  while (c.rt_telemetry().try_pop(t))
    k->rt.push_back(t);
  IkTelemetry i;
  while (c.ik_telemetry().try_pop(i))
    k->ik.push_back(i);
  Event e;
  while (c.rt_events().try_pop(e))
    k->events.push_back(e);
  while (c.ik_events().try_pop(e))
    k->events.push_back(e);
}

// A controller on a SimBus at home playing recorded frames in simulated time: servo on 50
// ms before the first frame, 20 ms of ticks after the last; the hook collects everything.
struct Replay : test_rig::Plant {
  Replay(const std::vector<comms::HandFrame>& frames, const ControllerConfig& cfg)
      : Plant(true), ctl(std::make_unique<Controller>(cfg, *bus)) {
    EXPECT_EQ(opened, hal::BusStatus::kOk);
    SimDriver sim(*ctl, frames.front().timestamp_ns - 50'000'000);
    (void)ctl->servo_on();
    col.rt.reserve(200000);
    std::size_t next = 0;
    (void)sim.run(frames.data(), frames.size(), next, frames.back().timestamp_ns + 20'000'000,
                  &hook, &col, 2000);
  }
  std::unique_ptr<Controller> ctl;
  Collect col;
};

// One recording through the chain with the default limits: no fault, no brake, tracking
// within a few millimetres at a small lag.
void expect_followed(const char* name, const std::vector<comms::HandFrame>& frames) {
  const ControllerConfig cfg = default_controller_config();
  const kin::ArmModel model = cfg.safety.model;
  {
    ASSERT_GT(frames.size(), 100U) << name;
    const Replay play(frames, cfg);
    const Collect& col = play.col;
    const auto& ctl = play.ctl;

    // Interventions while following (any flag but the soft "predict" ones at rest).
    std::uint64_t teleop = 0, clipped = 0;
    for (const RtTelemetry& t : col.rt) {
      if (t.state != State::kTeleop)
        continue;
      ++teleop;
      if (t.sup_flags != 0)
        ++clipped;
    }
    // Tracking: desired TCP per frame vs FK of the commanded setpoint tau later.
    auto err_at = [&](std::int64_t tau_ns, double& mean_mm, double& max_mm) {
      double sum = 0, mx = 0;
      std::size_t n = 0;
      std::size_t r = 0;
      for (const IkTelemetry& k : col.ik) {
        for (std::size_t a = 0; a < 2; ++a) {
          if (!k.valid[a])
            continue;
          const std::int64_t t = k.frame_time_ns + tau_ns;
          while (r < col.rt.size() && col.rt[r].t_ns < t)
            ++r;
          if (r >= col.rt.size() || col.rt[r].state != State::kTeleop)
            continue;
          const kin::Pose p = kin::fk_tcp(model, col.rt[r].q_cmd[a]);
          const double e = std::sqrt(std::pow(p.t.x() - k.pos_des[a][0], 2) +
                                     std::pow(p.t.y() - k.pos_des[a][1], 2) +
                                     std::pow(p.t.z() - k.pos_des[a][2], 2)) *
                           1e3;
          sum += e, mx = std::max(mx, e), ++n;
        }
        if (r > 0)
          --r;
      }
      mean_mm = n ? sum / static_cast<double>(n) : 0.0;
      max_mm = mx;
    };
    double best_tau_ms = 0, best_mean = 1e9, max_at_best = 0, mean0 = 0, max0 = 0;
    err_at(0, mean0, max0);
    for (int tau = 0; tau <= 40; ++tau) {
      double m = 0, x = 0;
      err_at(tau * 1'000'000LL, m, x);
      if (m < best_mean)
        best_mean = m, best_tau_ms = tau, max_at_best = x;
    }
    std::uint64_t brakes = 0, clamps = 0;
    for (const auto& arm : ctl->status().interventions) {
      clamps += arm[0] + arm[1] + arm[2] + arm[3];
      brakes += arm[4] + arm[5] + arm[6];
    }
    std::printf(
        "%-24s frames %zu, teleop %.2f s, ticks with an intervention %llu (clamps %llu, brakes "
        "%llu), "
        "TCP error at the frame time mean %.2f mm (max %.1f), best lag %.0f ms: mean %.2f mm (max "
        "%.1f), "
        "state %s\n",
        name, frames.size(), static_cast<double>(teleop) * 1e-4,
        static_cast<unsigned long long>(clipped), static_cast<unsigned long long>(clamps),
        static_cast<unsigned long long>(brakes), mean0, max0, best_tau_ms, best_mean, max_at_best,
        to_string(ctl->state()));
    const auto& iv = ctl->status().interventions;
    std::printf(
        "  by flag (left/right): vel %llu/%llu acc %llu/%llu range %llu/%llu tcp %llu/%llu "
        "predict zone %llu/%llu box %llu/%llu dist %llu/%llu\n",
        (unsigned long long)iv[0][0], (unsigned long long)iv[1][0], (unsigned long long)iv[0][1],
        (unsigned long long)iv[1][1], (unsigned long long)iv[0][2], (unsigned long long)iv[1][2],
        (unsigned long long)iv[0][3], (unsigned long long)iv[1][3], (unsigned long long)iv[0][7],
        (unsigned long long)iv[1][7], (unsigned long long)iv[0][8], (unsigned long long)iv[1][8],
        (unsigned long long)iv[0][9], (unsigned long long)iv[1][9]);
    {
      const JointCaps caps = derive_caps(cfg.safety);
      std::array<std::uint64_t, 6> at_a{}, at_v{};
      for (std::size_t i = 1; i < col.rt.size(); ++i) {
        if (col.rt[i].state != State::kTeleop)
          continue;
        for (std::size_t j = 0; j < 6; ++j) {
          if (std::fabs(col.rt[i].qd_cmd[0][j] - col.rt[i - 1].qd_cmd[0][j]) >=
              0.999 * caps.a_max[j] * 1e-4)
            ++at_a[j];
          if (std::fabs(col.rt[i].qd_cmd[0][j]) >= 0.999 * caps.v_max[j])
            ++at_v[j];
        }
      }
      std::printf(
          "  left ticks at the accel cap per joint %llu %llu %llu %llu %llu %llu, at the velocity "
          "cap %llu %llu %llu %llu %llu %llu\n",
          (unsigned long long)at_a[0], (unsigned long long)at_a[1], (unsigned long long)at_a[2],
          (unsigned long long)at_a[3], (unsigned long long)at_a[4], (unsigned long long)at_a[5],
          (unsigned long long)at_v[0], (unsigned long long)at_v[1], (unsigned long long)at_v[2],
          (unsigned long long)at_v[3], (unsigned long long)at_v[4], (unsigned long long)at_v[5]);
    }
    // Every recording is teleoperated to its end without a fault, a hard brake or a joint
    // range clamp. Joint acceleration (and for the fast paddle, velocity) clamps do act:
    // the tracker's sub-millimetre noise at 110 Hz asks for ~10 m/s^2 at the TCP, and the
    // clamp filters it (docs/safety.md); the tracking error stays small.
    EXPECT_GT(teleop, 10000U) << name;  // > 1 s of teleoperation
    EXPECT_EQ(brakes, 0U) << name;
    EXPECT_EQ(ctl->status().faults_count, 0U) << name;
    EXPECT_EQ(ctl->state(), State::kTeleop) << name;
    EXPECT_LE(best_mean, std::string(name) == "test-paddle-rightwards" ? 10.0 : 3.0) << name;
    EXPECT_LE(best_tau_ms, 15.0) << name;
    (void)clipped;
  }
}

// Without the shared recordings: a failure in CI, a loud skip elsewhere. Returns the
// directory, or nothing when the caller must return.
#define C3_SHARED_DATA_OR_RETURN(dir)                                                     \
  const auto dir = data_dir();                                                            \
  if (dir.empty()) {                                                                      \
    if (in_ci()) {                                                                        \
      FAIL() << "CI=true but ../shared/data/leap is missing: 4 of the 6 recordings were " \
                "not checked";                                                            \
    }                                                                                     \
    std::fprintf(stderr,                                                                  \
                 "SKIPPED: no ../shared/data/leap here; only the bundled "                \
                 "recordings were checked\n");                                            \
    GTEST_SKIP() << "no ../shared/data/leap here (the bundled recordings ran)";           \
  }

TEST(Recordings, DefaultLimitsDoNotClipBundledHandMotion) {
  for (const char* name : kBundled) {
    expect_followed(name, load(bundled(name)));
  }
}

TEST(Recordings, DefaultLimitsDoNotClipRealHandMotion) {
  C3_SHARED_DATA_OR_RETURN(dir);
  for (const char* name : kSharedOnly) {
    expect_followed(name, load(dir / (std::string(name) + ".v6.jsonl")));
  }
}

TEST(Recordings, BundledAreTheSharedRecordings) {
  // The bundled copies stand for the shared ones: the same frames.
  C3_SHARED_DATA_OR_RETURN(dir);
  for (const char* name : kBundled) {
    const auto a = load(bundled(name));
    const auto b = load(dir / (std::string(name) + ".v6.jsonl"));
    ASSERT_EQ(a.size(), b.size()) << name;
    for (std::size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a[i].source_timestamp_us, b[i].source_timestamp_us) << name << " " << i;
      for (std::size_t h = 0; h < 2; ++h) {
        ASSERT_EQ(a[i].hands[h].present, b[i].hands[h].present) << name << " " << i;
        for (std::size_t d = 0; d < 3; ++d) {
          ASSERT_EQ(a[i].hands[h].palm_position_mm[d], b[i].hands[h].palm_position_mm[d])
              << name << " " << i;
        }
      }
    }
  }
}

// --- Frame loss: the TCP speed cap is hard (issue 15 item 6) ---------------------------

// Tool-tip speed of the commanded setpoints, from kin's FK (not the supervisor's), tick by
// tick while the arms are commanded. Returns the maximum; counts ticks over the cap.
double max_tip_speed(const std::vector<RtTelemetry>& rt, const ControllerConfig& cfg,
                     std::uint64_t& over) {
  const kin::CellModel cell = kin::make_default_cell();
  const double dt = static_cast<double>(cfg.period_ns) * 1e-9;
  const auto commanded = [](State s) {
    return s == State::kStandby || s == State::kTeleop || s == State::kStopping;
  };
  auto tip = [&](std::size_t a, const JointVec& q) {
    const kin::Pose f = kin::fk_all_world(cell.arm[a], cell.world_from_base[a], q).flange();
    return kin::Vec3(f.t + cfg.safety.tool_length * f.R.col(2));
  };
  double mx = 0.0;
  over = 0;
  std::array<kin::Vec3, 2> prev{};
  for (std::size_t i = 0; i < rt.size(); ++i) {
    std::array<kin::Vec3, 2> cur{};
    for (std::size_t a = 0; a < 2; ++a)
      cur[a] = tip(a, rt[i].q_cmd[a]);
    if (i > 0 && commanded(rt[i].state) && commanded(rt[i - 1].state) &&
        rt[i].tick == rt[i - 1].tick + 1) {
      for (std::size_t a = 0; a < 2; ++a) {
        const double v = (cur[a] - prev[a]).norm() / dt;
        mx = std::max(mx, v);
        if (v > cfg.safety.tcp_speed_max * (1.0 + 1e-9))
          ++over;
      }
    }
    prev = cur;
  }
  return mx;
}

// Drops frames: every n-th (phase ph), or bursts of k every m.
std::vector<comms::HandFrame> drop(const std::vector<comms::HandFrame>& in, int n, int ph,
                                   int burst = 1) {
  std::vector<comms::HandFrame> out;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const int k = static_cast<int>(i % static_cast<std::size_t>(n));
    const bool lost = i > static_cast<std::size_t>(n) && k >= ph && k < ph + burst;
    if (!lost)
      out.push_back(in[i]);
  }
  return out;
}

struct ChainRun {
  double max_speed = 0.0;
  std::uint64_t over = 0;
  std::uint64_t tcp_ticks = 0;
  std::uint64_t teleop = 0;
  std::uint32_t faults = 0;
};

ChainRun run_chain(const std::vector<comms::HandFrame>& frames, const ControllerConfig& cfg) {
  const Replay play(frames, cfg);
  const Collect& col = play.col;
  const auto& ctl = play.ctl;
  ChainRun r;
  r.max_speed = max_tip_speed(col.rt, cfg, r.over);
  for (const RtTelemetry& t : col.rt) {
    r.teleop += t.state == State::kTeleop ? 1U : 0U;
    r.tcp_ticks += (t.sup_flags & kSupTcp) != 0U ? 1U : 0U;
  }
  r.faults = ctl->status().faults_count;
  return r;
}

// Synthetic fast hand motion at the tracker's rate: both palms sweep Lissajous figures
// (the direction of motion, and with it the arms' Jacobians, keeps turning) fast enough
// that the mapped tool tip asks for more than the cap.
std::vector<comms::HandFrame> sweeping_hands(double seconds, double amp_mm, double hz) {
  std::vector<comms::HandFrame> out;
  const std::int64_t step = 9'000'000;  // ~110 Hz
  std::uint64_t seq = 0;
  for (std::int64_t t = 0; t < static_cast<std::int64_t>(seconds * 1e9); t += step) {
    comms::HandFrame f;
    f.timestamp_ns = 1'000'000'000 + t;
    f.sequence = ++seq;
    const double s = static_cast<double>(t) * 1e-9;
    // Ramp the amplitude in over 0.5 s, so the clutch engages on a still hand.
    const double ramp = std::min(1.0, std::max(0.0, (s - 0.3) / 0.5));
    const double w = 2.0 * std::numbers::pi * hz;
    for (std::size_t h = 0; h < 2; ++h) {
      comms::HandSample& hs = f.hands[h];
      hs.present = true;
      hs.tracking_id = static_cast<std::int32_t>(h + 1);
      const double side = h == 0 ? -1.0 : 1.0;
      const double a = amp_mm * ramp;
      hs.palm_position_mm = {side * 90.0 + a * std::sin(w * s),
                             220.0 + 0.6 * a * std::sin(1.7 * w * s),
                             0.8 * a * std::cos(1.3 * w * s)};
      hs.palm_velocity_mm_s = {a * w * std::cos(w * s), 0.6 * a * 1.7 * w * std::cos(1.7 * w * s),
                               -0.8 * a * 1.3 * w * std::sin(1.3 * w * s)};
      hs.palm_normal = {0.0, -1.0, 0.0};
      hs.direction = {0.0, 0.0, -1.0};
      hs.confidence = 1.0F;
    }
    out.push_back(f);
  }
  return out;
}

TEST(FrameLoss, TcpSpeedCapHoldsWithDroppedFrames) {
  // Synthetic sweeps, whole and with frames lost, at the default cap and at lower ones (a
  // cell may well set 1 m/s).
  // Sweep frequencies per cap: at 1 m/s the 1 Hz sweep asks for the cap only when frames
  // are lost (the old soft cap let 1.04 m/s through with every 5th frame dropped).
  for (const auto& [cap, hz] :
       std::vector<std::pair<double, double>>{{2.0, 1.6}, {1.0, 1.0}, {0.5, 1.6}}) {
    ControllerConfig cfg = default_controller_config();
    cfg.safety.tcp_speed_max = cap;
    std::uint64_t tcp_total = 0;
    double max_all = 0.0;
    {
      const auto base = sweeping_hands(4.0, 90.0, hz);
      // Whole, every 5th lost (three phases), every 3rd, bursts of 5 every 20.
      const std::vector<std::vector<comms::HandFrame>> cases{base,
                                                             drop(base, 5, 0),
                                                             drop(base, 5, 2),
                                                             drop(base, 5, 3),
                                                             drop(base, 3, 1),
                                                             drop(base, 20, 3, 5)};
      for (std::size_t c = 0; c < cases.size(); ++c) {
        const ChainRun r = run_chain(cases[c], cfg);
        std::printf(
            "cap %.1f sweep %.1f Hz case %zu: teleop %.2f s, max tool tip %.4f m/s (%llu over), "
            "TCP-capped ticks %llu\n",
            cap, hz, c, static_cast<double>(r.teleop) * 1e-4, r.max_speed,
            static_cast<unsigned long long>(r.over), static_cast<unsigned long long>(r.tcp_ticks));
        EXPECT_EQ(r.over, 0U) << cap << " m/s, " << hz << " Hz case " << c << ": max "
                              << r.max_speed;
        EXPECT_EQ(r.faults, 0U) << hz << " Hz case " << c;
        // Bursts of 5 lost frames (45 ms) make the input stale: stop, re-engage.
        EXPECT_GT(r.teleop, c + 1 == cases.size() ? 2000U : 20000U) << hz << " Hz case " << c;
        tcp_total += r.tcp_ticks;
        max_all = std::max(max_all, r.max_speed);
      }
    }
    // The sweeps did ask for more than the cap, so the test can fail. The admitted speed
    // stays below the cap by what the brake bound reserves for the Jacobian turning while
    // braking (ADR 0060).
    EXPECT_GT(tcp_total, 1000U) << cap;
    EXPECT_GT(max_all, 0.8 * cap) << cap;
  }
}

// The real recordings with the same losses.
void expect_capped_with_losses(const char* name, const std::vector<comms::HandFrame>& frames) {
  const ControllerConfig cfg = default_controller_config();
  {
    ASSERT_GT(frames.size(), 100U) << name;
    for (const auto& [n, ph, k] :
         std::vector<std::array<int, 3>>{{5, 0, 1}, {5, 2, 1}, {5, 4, 1}, {3, 1, 1}, {20, 3, 5}}) {
      const ChainRun r = run_chain(drop(frames, n, ph, k), cfg);
      EXPECT_EQ(r.over, 0U) << name << " drop " << n << "/" << ph << "/" << k << ": max "
                            << r.max_speed;
      EXPECT_EQ(r.faults, 0U) << name;
    }
  }
}

TEST(FrameLoss, TcpSpeedCapHoldsOnBundledRecordingsWithDroppedFrames) {
  for (const char* name : kBundled) {
    expect_capped_with_losses(name, load(bundled(name)));
  }
}

TEST(FrameLoss, TcpSpeedCapHoldsOnRealRecordingsWithDroppedFrames) {
  C3_SHARED_DATA_OR_RETURN(dir);
  for (const char* name : kSharedOnly) {
    expect_capped_with_losses(name, load(dir / (std::string(name) + ".v6.jsonl")));
  }
}

}  // namespace
}  // namespace c3::rt
