// Cyclic HAL cost: one RT tick of CanOpenBus (read_feedback + write_setpoints) for 12 axes
// on two virtual buses, with 12 fake drives following CSP. BM_CanOpenCyclicTick and
// BM_CanOpenExchangeTick time only what the RT task runs (manual timing around the two
// calls; the simulated wire and drives step outside); BM_CanOpenSyncCycle is a whole
// 25-tick SYNC cycle including the simulation.
// Run from the release preset:
//   ./build/release/bin/bench_hal_canopen --benchmark_repetitions=5
//       --benchmark_report_aggregates_only=true   (one command line)
#include <cmath>
#include <cstdio>
#include <ctime>

#include <benchmark/benchmark.h>

#include "c3/hal/can/virtual_can.hpp"
#include "c3/hal/canopen/canopen_bus.hpp"
#include "c3/hal/canopen/fake_drive.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace {

using namespace c3::hal;

struct World {
  VirtualCanWorld world{2, VirtualBusConfig{}, c3::cfg::kRtPeriodNs};
  std::vector<std::unique_ptr<VirtualCanPort>> ports;
  std::vector<std::unique_ptr<FakeDrive>> drives;
  CanOpenConfig cfg = make_default_canopen_config();
  std::unique_ptr<CanOpenBus> bus;
  Feedback fb{};
  Setpoints sp{};
  std::int64_t t = 0;

  World() {
    for (std::size_t j = 0; j < c3::kin::kJoints; ++j) {
      const JointBinding& jb = cfg.joints[j];
      ports.push_back(world.bus(jb.bus).attach(FakeDrive::default_rx_filter(jb.node_id, 127)));
      FakeDriveConfig dc;
      dc.node_id = jb.node_id;
      drives.push_back(std::make_unique<FakeDrive>(dc, *ports.back()));
      world.add_participant(drives.back().get());
    }
    bus = std::make_unique<CanOpenBus>(cfg, world);
    if (bus->open() != BusStatus::kOk) {
      std::fprintf(stderr, "open failed: %s\n", bus->boot_report().message.c_str());
      std::abort();
    }
    t = world.now();
    tick();
    (void)bus->request_power(c3::kin::Arm::kLeft, true);
    (void)bus->request_power(c3::kin::Arm::kRight, true);
    for (int i = 0; i < 400; ++i) {
      tick();
    }
    sp.active = {true, true};
    sp.q_rad = fb.q_rad;
  }
  void tick() {
    t += c3::cfg::kRtPeriodNs;
    world.advance_to(t);
    (void)bus->read_feedback(t, fb);
    (void)bus->write_setpoints(t, sp);
  }
};

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// One benchmark iteration = one RT tick; only read_feedback + write_setpoints are timed
// (manual time), the world (wire model + 12 drives) advances outside the timed region.
// only_exchange: time just the exchange ticks (1 in 25: SYNC + 6 RPDOs per bus sent, the
// TPDOs of the previous cycle processed), the RT task's worst tick.
void cyclic(benchmark::State& state, bool only_exchange) {
  World w;
  if (w.fb.power[0] != PowerState::kOn || w.fb.power[1] != PowerState::kOn) {
    state.SkipWithError("servo on failed");
    return;
  }
  std::int64_t k = 0;
  for (auto _ : state) {
    double elapsed = 0.0;
    do {
      w.t += c3::cfg::kRtPeriodNs;
      w.world.advance_to(w.t);
      for (std::size_t j = 0; j < c3::kin::kJoints; ++j) {
        w.sp.q_rad[j] = w.fb.q_rad[j] + 1e-4 * std::sin(static_cast<double>(k) * 1e-3);
      }
      const bool exchange = k % c3::hal::kBusExchangeTicks == 0;
      ++k;
      const std::int64_t t0 = now_ns();
      benchmark::DoNotOptimize(w.bus->read_feedback(w.t, w.fb));
      benchmark::DoNotOptimize(w.bus->write_setpoints(w.t, w.sp));
      const std::int64_t t1 = now_ns();
      if (!only_exchange || exchange) {
        elapsed = static_cast<double>(t1 - t0) * 1e-9;
        break;
      }
    } while (true);
    state.SetIterationTime(elapsed);
  }
  state.counters["faults"] = static_cast<double>(w.fb.faults);
}

void BM_CanOpenCyclicTick(benchmark::State& state) {
  cyclic(state, false);
}
BENCHMARK(BM_CanOpenCyclicTick)->UseManualTime();

void BM_CanOpenExchangeTick(benchmark::State& state) {
  cyclic(state, true);
}
BENCHMARK(BM_CanOpenExchangeTick)->UseManualTime();

void BM_CanOpenSyncCycle(benchmark::State& state) {
  World w;
  std::int64_t k = 0;
  for (auto _ : state) {
    // 25 ticks = one SYNC cycle; the world's stepping is included here (see the name).
    for (int i = 0; i < c3::hal::kBusExchangeTicks; ++i) {
      w.t += c3::cfg::kRtPeriodNs;
      w.world.advance_to(w.t);
      w.sp.q_rad[0] = 1e-4 * std::sin(static_cast<double>(k++) * 1e-3);
      benchmark::DoNotOptimize(w.bus->read_feedback(w.t, w.fb));
      benchmark::DoNotOptimize(w.bus->write_setpoints(w.t, w.sp));
    }
  }
  state.SetItemsProcessed(state.iterations() * c3::hal::kBusExchangeTicks);
}
BENCHMARK(BM_CanOpenSyncCycle);

}  // namespace

BENCHMARK_MAIN();
