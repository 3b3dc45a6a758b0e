// bench_kin: the kinematics' speed, and the ratios against Orocos KDL, from one run.
//
// Every benchmark walks the same teleoperation-like trajectory: a seeded random walk in
// joint space (at most 0.02 rad per joint and step, inside the ranges), whose FK poses are
// the targets; "warm" means seeded with the previous step's joints, as the IK task is.
//
//   cmake --preset release && cmake --build --preset release --target bench_kin -j2
//   ./build/release/bin/bench_kin --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
//
// Instruction counts (machine-load independent) for IK + selection:
//   valgrind --tool=callgrind --toggle-collect='ik_select_loop*'
//            ./build/release/bin/bench_kin --ik_select_loop=10000
// then divide the collected Ir by 10000.
//
// Not built with -march=native: Debian's KDL is built without AVX (C3.md).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "c3/kin/kin.hpp"
#include "c3/kin/robot.hpp"

#if C3_HAVE_KDL
#include <kdl/chain.hpp>
#include <kdl/chainiksolverpos_lma.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#endif

namespace {

using namespace c3::kin;

constexpr std::size_t kSteps = 1024;

struct Trajectory {
  ArmModel model = c3_default_model();
  std::vector<JointArray> q;  // q[k]: the joints that produced pose[k]
  std::vector<Pose> pose;     // TCP targets

  Trajectory() {
    std::mt19937_64 rng(20261212);
    std::uniform_real_distribution<double> step(-0.02, 0.02);
    JointArray cur = default_teleop_home();
    for (std::size_t k = 0; k < kSteps; ++k) {
      for (std::size_t i = 0; i < kDof; ++i) {
        double v = cur[i] + step(rng);
        const double lo = model.limits.q_min[i] + 0.05;
        const double hi = model.limits.q_max[i] - 0.05;
        v = v < lo ? 2 * lo - v : (v > hi ? 2 * hi - v : v);
        cur[i] = v;
      }
      q.push_back(cur);
      pose.push_back(fk_tcp(model, cur));
    }
  }
  // The joints the arm was at before pose[k] (the previous target).
  const JointArray& prev(std::size_t k) const { return q[(k + kSteps - 1) % kSteps]; }
};

const Trajectory& traj() {
  static const Trajectory t;
  return t;
}

void BM_Fk(benchmark::State& st) {
  const Trajectory& t = traj();
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(fk_tcp(t.model, t.q[k]));
    k = (k + 1) % kSteps;
  }
}
BENCHMARK(BM_Fk);

void BM_FkAllFramesAndKeyPoints(benchmark::State& st) {
  const Trajectory& t = traj();
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(fk_all(t.model, t.q[k]));
    k = (k + 1) % kSteps;
  }
}
BENCHMARK(BM_FkAllFramesAndKeyPoints);

void BM_Jacobian(benchmark::State& st) {
  const Trajectory& t = traj();
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(jacobian(t.model, t.q[k]));
    k = (k + 1) % kSteps;
  }
}
BENCHMARK(BM_Jacobian);

void BM_SingularityMeasures(benchmark::State& st) {
  const Trajectory& t = traj();
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(singularity_measures(t.model, t.q[k]));
    k = (k + 1) % kSteps;
  }
}
BENCHMARK(BM_SingularityMeasures);

void BM_IkAllBranches(benchmark::State& st) {
  const Trajectory& t = traj();
  IkResult r;
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(solve_ik(t.model, t.pose[k], t.prev(k), r));
    k = (k + 1) % kSteps;
  }
}
BENCHMARK(BM_IkAllBranches);

void BM_Selection(benchmark::State& st) {
  const Trajectory& t = traj();
  std::vector<IkResult> results(kSteps);
  for (std::size_t k = 0; k < kSteps; ++k) {
    (void)solve_ik(t.model, t.pose[k], t.prev(k), results[k]);
  }
  BranchSelector sel(t.model, SelectorConfig{});
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(sel.select(results[k], t.prev(k), 0.010));
    k = (k + 1) % kSteps;
  }
}
BENCHMARK(BM_Selection);

void BM_IkPlusSelection(benchmark::State& st) {
  const Trajectory& t = traj();
  IkResult r;
  BranchSelector sel(t.model, SelectorConfig{});
  std::size_t k = 0;
  std::int64_t ok = 0;
  for (auto _ : st) {
    (void)solve_ik(t.model, t.pose[k], t.prev(k), r);
    const auto s = sel.select(r, t.prev(k), 0.010);
    ok += s.ok() ? 1 : 0;
    benchmark::DoNotOptimize(s);
    k = (k + 1) % kSteps;
  }
  st.counters["selected_ok"] =
      benchmark::Counter(static_cast<double>(ok) / static_cast<double>(st.iterations()));
}
BENCHMARK(BM_IkPlusSelection);

void BM_DlsJointVelocity(benchmark::State& st) {
  const Trajectory& t = traj();
  const DlsSolver dls(t.model, DlsConfig{});
  Vec6 tw;
  tw << 0.2, -0.1, 0.15, 0.5, -0.3, 0.4;
  std::size_t k = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(dls.solve(t.q[k], tw));
    k = (k + 1) % kSteps;
  }
}
BENCHMARK(BM_DlsJointVelocity);

void BM_HandMap(benchmark::State& st) {
  const CellModel cell = make_default_cell();
  HandMapper hm(MapperConfig{}, cell, c3::kin::Arm::kLeft);
  HandInput h;
  h.palm_position_mm = {0, 200, 0};
  (void)hm.capture(h, fk_tcp(cell.model(c3::kin::Arm::kLeft), default_teleop_home()));
  std::int64_t t_ns = 0;
  double a = 0.0;
  for (auto _ : st) {
    t_ns += 9'000'000;
    a += 0.001;
    h.timestamp_ns = t_ns;
    h.palm_position_mm = {20 * std::sin(a), 200 + 10 * std::cos(a), 5 * std::sin(2 * a)};
    h.palm_normal = {0.1 * std::sin(a), -1.0, 0.0};
    benchmark::DoNotOptimize(hm.map(h));
  }
}
BENCHMARK(BM_HandMap);

#if C3_HAVE_KDL
KDL::Chain kdl_chain(const ArmModel& m) {
  KDL::Chain chain;
  for (const DhRow& r : dh_table(m.dim)) {
    chain.addSegment(
        KDL::Segment(KDL::Joint(KDL::Joint::RotZ), KDL::Frame::DH(r.a, r.alpha, r.d, 0.0)));
  }
  return chain;  // the default model has no tool
}

KDL::Frame kdl_frame(const Pose& p) {
  const Mat3& R = p.R;
  return KDL::Frame(KDL::Rotation(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0),
                                  R(2, 1), R(2, 2)),
                    KDL::Vector(p.t.x(), p.t.y(), p.t.z()));
}

void BM_KdlLmaWarmSeeded(benchmark::State& st) {
  const Trajectory& t = traj();
  const KDL::Chain chain = kdl_chain(t.model);
  KDL::ChainIkSolverPos_LMA lma(chain);
  std::vector<KDL::Frame> frames;
  std::vector<KDL::JntArray> seeds;
  for (std::size_t k = 0; k < kSteps; ++k) {
    frames.push_back(kdl_frame(t.pose[k]));
    const JointArray th = dh_from_epson(t.model.mapping, t.prev(k));
    KDL::JntArray s(kDof);
    for (std::size_t i = 0; i < kDof; ++i) {
      s(static_cast<unsigned>(i)) = th[i];
    }
    seeds.push_back(s);
  }
  KDL::JntArray out(kDof);
  std::size_t k = 0;
  std::int64_t converged = 0;
  for (auto _ : st) {
    const int rc = lma.CartToJnt(seeds[k], frames[k], out);
    converged += rc >= 0 ? 1 : 0;
    benchmark::DoNotOptimize(out.data.data());
    k = (k + 1) % kSteps;
  }
  st.counters["converged"] =
      benchmark::Counter(static_cast<double>(converged) / static_cast<double>(st.iterations()));
}
BENCHMARK(BM_KdlLmaWarmSeeded);
#endif

}  // namespace

// For callgrind: IK + selection over the trajectory, n times, nothing else collected.
// extern "C" and outside the anonymous namespace so callgrind finds it by this name.
extern "C" __attribute__((noinline)) std::int64_t ik_select_loop(long n) {
  const Trajectory& t = traj();
  IkResult r;
  BranchSelector sel(t.model, SelectorConfig{});
  std::int64_t ok = 0;
  for (long i = 0; i < n; ++i) {
    const std::size_t k = static_cast<std::size_t>(i) % kSteps;
    (void)solve_ik(t.model, t.pose[k], t.prev(k), r);
    ok += sel.select(r, t.prev(k), 0.010).ok() ? 1 : 0;
  }
  return ok;
}

int main(int argc, char** argv) {
  constexpr const char* kLoopFlag = "--ik_select_loop=";
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], kLoopFlag, std::strlen(kLoopFlag)) == 0) {
      const long n = std::atol(argv[i] + std::strlen(kLoopFlag));
      (void)traj();  // build the trajectory outside the collected function
      const std::int64_t ok = ik_select_loop(n);
      std::printf("ik_select_loop: %ld iterations, %lld selected\n", n, static_cast<long long>(ok));
      return 0;
    }
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) {
    return 1;
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
