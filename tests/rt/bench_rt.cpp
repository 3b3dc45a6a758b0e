// Benchmarks of the RT core (run from the release preset, see docs/realtime.md):
//   BM_RtStep        Controller::rt_step, both arms following moving targets, the full
//                    supervisor (joint caps, TCP, zones, box, capsules), MockBus
//   BM_RtStepSimBus  the same on the SimBus plant (what simulation runs)
//   BM_IkStep        Controller::ik_process, both hands moving: clutch, mapping, all-branch
//                    IK, branch selection, DLS end velocity for both arms
//   BM_Supervisor    Supervisor::step alone
//   BM_SupervisorTcpCapped  the same with the TCP cap acting on most ticks (bisection)
//   BM_CatchUpPlan   ArmInterpolator::start_segment for a target beyond the caps: the
//                    six-joint jerk-limited plan (ADR 0091) the RT task makes on a frame's
//                    tick when the hand outran the arm, from a moving state
// Each reports, besides Google Benchmark's mean, per-call percentiles measured with
// CLOCK_MONOTONIC around every call (p50_ns, p99_ns, p999_ns, max_ns).
#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include <benchmark/benchmark.h>

#include "c3/hal/mock_bus.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/clock.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/interpolator.hpp"
#include "c3/rt/supervisor.hpp"

#include "plant.hpp"

namespace c3::rt {
namespace {

void percentiles(benchmark::State& state, std::vector<std::int64_t>& ns) {
  if (ns.empty())
    return;
  std::sort(ns.begin(), ns.end());
  auto at = [&](double p) {
    return static_cast<double>(
        ns[std::min(ns.size() - 1, static_cast<std::size_t>(p * static_cast<double>(ns.size())))]);
  };
  state.counters["p50_ns"] = at(0.50);
  state.counters["p99_ns"] = at(0.99);
  state.counters["p999_ns"] = at(0.999);
  state.counters["max_ns"] = static_cast<double>(ns.back());
}

comms::HandFrame hands_at(std::int64_t t_ns, std::uint64_t seq) {
  comms::HandFrame f;
  f.timestamp_ns = t_ns;
  f.sequence = seq;
  const double t = static_cast<double>(t_ns) * 1e-9;
  for (std::size_t h = 0; h < 2; ++h) {
    comms::HandSample& s = f.hands[h];
    s.present = true;
    s.tracking_id = static_cast<std::int32_t>(h + 1);
    const double sx = h == 0 ? -80.0 : 80.0;
    s.palm_position_mm = {sx + 40.0 * std::sin(2.0 * t), 220.0 + 30.0 * std::sin(3.0 * t),
                          25.0 * std::cos(2.0 * t)};
    s.palm_velocity_mm_s = {80.0 * std::cos(2.0 * t), 90.0 * std::cos(3.0 * t),
                            -50.0 * std::sin(2.0 * t)};
    s.confidence = 1.0F;
  }
  return f;
}

// A controller in Teleop with both arms following frames every 9 ms.
struct Bench : test_rig::Plant {
  explicit Bench(bool sim)
      : Plant(sim, 0.001),
        cfg(default_controller_config()),
        ctl(std::make_unique<Controller>(cfg, *bus)) {
    (void)ctl->servo_on();
    for (int i = 0; i < 20000 && ctl->state() != State::kTeleop; ++i)
      tick();
  }
  void tick() {
    if (now >= next_frame) {
      ctl->ik_process(hands_at(now, ++seq), now);
      next_frame = now + 9'000'000;
    }
    ctl->rt_step(now);
    now += cfg.period_ns;
    if ((now / cfg.period_ns) % 4096 == 0)
      drain();
  }
  void drain() {
    RtTelemetry t;
    while (ctl->rt_telemetry().try_pop(t)) {
    }
    IkTelemetry k;
    while (ctl->ik_telemetry().try_pop(k)) {
    }
    Event e;
    while (ctl->rt_events().try_pop(e)) {
    }
    while (ctl->ik_events().try_pop(e)) {
    }
  }
  ControllerConfig cfg;
  std::unique_ptr<Controller> ctl;
  std::int64_t now = 1'000'000'000;
  std::int64_t next_frame = 0;
  std::uint64_t seq = 0;
};

void rt_step_bench(benchmark::State& state, bool sim) {
  Bench b(sim);
  if (b.ctl->state() != State::kTeleop) {
    state.SkipWithError("controller did not reach Teleop");
    return;
  }
  std::vector<std::int64_t> ns;
  ns.reserve(4'000'000);
  for (auto _ : state) {
    if (b.now >= b.next_frame) {  // the IK step is not part of the RT step's time
      state.PauseTiming();
      b.ctl->ik_process(hands_at(b.now, ++b.seq), b.now);
      b.next_frame = b.now + 9'000'000;
      b.drain();
      state.ResumeTiming();
    }
    const std::int64_t t0 = monotonic_ns();
    b.ctl->rt_step(b.now);
    const std::int64_t t1 = monotonic_ns();
    b.now += b.cfg.period_ns;
    if (ns.size() < ns.capacity())
      ns.push_back(t1 - t0);
  }
  state.counters["teleop"] = b.ctl->state() == State::kTeleop ? 1 : 0;
  percentiles(state, ns);
}

void BM_RtStep(benchmark::State& state) {
  rt_step_bench(state, false);
}
void BM_RtStepSimBus(benchmark::State& state) {
  rt_step_bench(state, true);
}

void BM_IkStep(benchmark::State& state) {
  Bench b(false);
  std::vector<std::int64_t> ns;
  ns.reserve(1'000'000);
  for (auto _ : state) {
    const comms::HandFrame f = hands_at(b.now, ++b.seq);
    const std::int64_t t0 = monotonic_ns();
    b.ctl->ik_process(f, b.now);
    const std::int64_t t1 = monotonic_ns();
    state.PauseTiming();
    // Keep the RT side consuming targets (one frame interval of ticks is too slow for a
    // benchmark loop; one tick keeps the queue from filling).
    b.ctl->rt_step(b.now);
    b.now += 9'000'000;
    if (b.seq % 512 == 0)
      b.drain();
    state.ResumeTiming();
    if (ns.size() < ns.capacity())
      ns.push_back(t1 - t0);
  }
  state.counters["engaged"] = b.ctl->ik().arm_status(0) == IkArmStatus::kEngaged &&
                                      b.ctl->ik().arm_status(1) == IkArmStatus::kEngaged
                                  ? 1
                                  : 0;
  percentiles(state, ns);
}

void BM_Supervisor(benchmark::State& state) {
  SafetyConfig sc = default_controller_config().safety;
  Supervisor s(sc);
  (void)s.reset_arm(0, default_home_q(), true);
  (void)s.reset_arm(1, default_home_q(), true);
  std::int64_t k = 0;
  for (auto _ : state) {
    const double t = static_cast<double>(k) * 1e-4;
    std::array<JointVec, 2> want{default_home_q(), default_home_q()};
    for (std::size_t j = 0; j < 6; ++j) {
      want[0][j] += 0.1 * std::sin(2.0 * t + static_cast<double>(j));
      want[1][j] -= 0.1 * std::sin(2.0 * t + static_cast<double>(j));
    }
    benchmark::DoNotOptimize(s.step(k, k * 100'000, want, nullptr));
    ++k;
  }
}

// Worst case of the TCP layer (ADR 0060): both arms swing fast against a low TCP cap, so
// the bisection toward the brake step runs on nearly every tick.
void BM_SupervisorTcpCapped(benchmark::State& state) {
  SafetyConfig sc = default_controller_config().safety;
  sc.tcp_speed_max = 0.3;
  Supervisor s(sc);
  (void)s.reset_arm(0, default_home_q(), true);
  (void)s.reset_arm(1, default_home_q(), true);
  std::int64_t k = 0;
  std::uint64_t capped = 0;
  for (auto _ : state) {
    const double t = static_cast<double>(k) * 1e-4;
    std::array<JointVec, 2> want{default_home_q(), default_home_q()};
    for (std::size_t j = 0; j < 3; ++j) {
      want[0][j] += 0.4 * std::sin(6.0 * t + static_cast<double>(j));
      want[1][j] -= 0.4 * std::sin(6.0 * t + static_cast<double>(j));
    }
    const SupervisorResult r = s.step(k, k * 100'000, want, nullptr);
    capped += (r.flags & kSupTcp) != 0U ? 1U : 0U;
    benchmark::DoNotOptimize(r);
    ++k;
  }
  state.counters["tcp_capped_share"] =
      static_cast<double>(capped) / static_cast<double>(std::max<std::int64_t>(k, 1));
}

void BM_CatchUpPlan(benchmark::State& state) {
  const ControllerConfig cfg = default_controller_config();
  const JointCaps caps = derive_caps(cfg.safety);
  InterpolatorConfig ic = cfg.interp;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    ic.accel_limit[j] = ic.accel_limit_fraction * caps.a_max[j];
    ic.vel_limit[j] = ic.vel_limit_fraction * caps.v_max[j];
  }
  ArmInterpolator ip(ic);
  std::vector<std::int64_t> ns;
  ns.reserve(1'000'000);
  std::uint64_t k = 0;
  std::uint64_t catch_ups = 0;
  for (auto _ : state) {
    // A moving start and a target 0.2-0.4 rad away per joint, varied per call.
    JointVec q0{}, qd0{}, qdd0{}, qf{}, vf{};
    for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
      const double u = std::sin(0.37 * static_cast<double>(k) + static_cast<double>(j));
      q0[j] = 0.1 * u;
      qd0[j] = 0.5 * ic.vel_limit[j] * u;
      qdd0[j] = 0.3 * ic.accel_limit[j] * std::cos(0.71 * static_cast<double>(k));
      qf[j] = q0[j] + (0.3 + 0.1 * u) * (j % 2 == 0 ? 1.0 : -1.0);
      vf[j] = 0.3 * ic.vel_limit[j] * u;
    }
    const std::uint64_t before = ip.plan_limits().catch_ups;
    const std::int64_t t0 = monotonic_ns();
    ip.start_segment(0, q0, qd0, qdd0, qf, vf, 0.009);
    const std::int64_t t1 = monotonic_ns();
    catch_ups += ip.plan_limits().catch_ups - before;
    ++k;
    if (ns.size() < ns.capacity())
      ns.push_back(t1 - t0);
  }
  state.counters["catch_up_share"] =
      static_cast<double>(catch_ups) / static_cast<double>(std::max<std::uint64_t>(k, 1));
  percentiles(state, ns);
}

BENCHMARK(BM_RtStep)->Iterations(2'000'000);
BENCHMARK(BM_RtStepSimBus)->Iterations(2'000'000);
BENCHMARK(BM_IkStep)->Iterations(200'000);
BENCHMARK(BM_Supervisor);
BENCHMARK(BM_SupervisorTcpCapped);
BENCHMARK(BM_CatchUpPlan)->Iterations(200'000);

}  // namespace
}  // namespace c3::rt

BENCHMARK_MAIN();
