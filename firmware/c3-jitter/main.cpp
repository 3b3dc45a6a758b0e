// c3-jitter: runs the controller's real periodic executive (rt::PeriodicExecutive:
// absolute-time clock_nanosleep, SCHED_FIFO, affinity, mlockall, stack prefault) and
// reports its wake-up latency and execution time, so that it can be compared with
// cyclictest (rt-tests) on the same host, period and priority.
//
// Work per cycle (--work):
//   full   (default) the controller's RT step: both arms interpolating toward synthetic
//          moving targets, the full safety supervisor (joint caps, TCP speed, zones, cell
//          box, capsule distance), state machine, telemetry, on a MockBus
//   empty  nothing: the bare executive, as cyclictest measures it
//
// Flags shared with cyclictest keep their meaning:
//   -i/--interval US  -p/--priority N  -a/--affinity CPU  -D/--duration TIME  -l/--loops N
//   -h/--histogram US (dump a histogram of wake-up latency, 1 us buckets, up to US)
//   --histfile PATH (the histogram goes there instead of stdout)  --json PATH  -q/--quiet
//   --latency US (PM QoS: /dev/cpu_dma_latency held at US for the run, default 0)
//   --laptop (leave /dev/cpu_dma_latency alone)
// Own flags: --work full|empty, --png PATH (plot via /usr/bin/python3 + matplotlib),
//   --exec-histfile PATH (the execution-time histogram, same format), --require-rt.
// Exit: 0 ok; 1 bad arguments; 2 the executive could not start; 3 cycles slipped.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "c3/hal/mock_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/clock.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/executive.hpp"
#include "c3/rt/sizes.hpp"

namespace {

using c3::rt::CycleSample;
using c3::rt::ExecutiveStats;

struct Work {
  c3::hal::MockBus bus;
  std::unique_ptr<c3::rt::Controller> ctl;
  std::int64_t next_target_ns = 0;
  std::uint64_t seq = 0;
  bool full = true;
};

// Synthetic IK output: both arms on smooth joint-space sines around the home pose.
c3::rt::JointTarget synthetic_target(const c3::rt::Controller& c, std::int64_t now_ns,
                                     std::uint64_t seq) {
  c3::rt::JointTarget t;
  t.seq = seq;
  t.epoch = c.published().epoch;
  t.segment_s = 0.009;
  const double s = static_cast<double>(now_ns) * 1e-9;
  const c3::rt::JointVec h = c3::rt::default_home_q();
  for (std::size_t a = 0; a < c3::kin::kArms; ++a) {
    t.arm[a].valid = true;
    for (std::size_t j = 0; j < c3::kin::kJointsPerArm; ++j) {
      const double w = 2.0 + 0.3 * static_cast<double>(j);
      t.arm[a].q[j] = h[j] + 0.15 * std::sin(w * s + static_cast<double>(a));
      t.arm[a].qd[j] = 0.15 * w * std::cos(w * s + static_cast<double>(a));
    }
  }
  return t;
}

void cycle(void* ctx, std::int64_t now_ns, const c3::rt::TickTiming& timing) noexcept {
  auto* w = static_cast<Work*>(ctx);
  if (!w->full) {
    return;
  }
  if (now_ns >= w->next_target_ns) {
    // Unchecked: a full queue is counted by the controller and only drops this synthetic
    // target; the next one comes one tracker interval later.
    (void)w->ctl->submit_target(synthetic_target(*w->ctl, now_ns, ++w->seq));
    w->next_target_ns = now_ns + 9'000'000;
  }
  w->ctl->rt_step(now_ns, timing);
}

bool parse_duration(const std::string& s, std::int64_t& ns) {
  if (s.empty()) {
    return false;
  }
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || v < 0) {
    return false;
  }
  double mult = 1.0;
  const std::string suf(end);
  if (suf.empty() || suf == "s") {
    mult = 1.0;
  } else if (suf == "m") {
    mult = 60.0;
  } else if (suf == "h") {
    mult = 3600.0;
  } else if (suf == "d") {
    mult = 86400.0;
  } else {
    return false;
  }
  ns = static_cast<std::int64_t>(v * mult * 1e9);
  return true;
}

struct Pct {
  double min = 0, avg = 0, p50 = 0, p99 = 0, p999 = 0, p9999 = 0, max = 0;
};

Pct percentiles(std::vector<std::int32_t>& v, double min_all, double max_all, double avg_all) {
  Pct p;
  p.min = min_all;
  p.max = max_all;
  p.avg = avg_all;
  if (v.empty()) {
    return p;
  }
  std::sort(v.begin(), v.end());
  auto at = [&](double q) {
    const auto i =
        std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())));
    return static_cast<double>(v[i]);
  };
  p.p50 = at(0.5);
  p.p99 = at(0.99);
  p.p999 = at(0.999);
  p.p9999 = at(0.9999);
  return p;
}

void write_hist(std::FILE* f, const std::array<std::uint64_t, c3::rt::kJitterHistogramBuckets>& h,
                std::uint64_t overflow, std::size_t max_us, std::uint64_t total,
                std::int64_t min_ns, double avg_ns, std::int64_t max_ns) {
  // cyclictest --histogram layout (one thread column).
  std::fprintf(f, "# Histogram\n");
  const std::size_t n = std::min<std::size_t>(max_us, h.size());
  std::uint64_t over = overflow;
  for (std::size_t i = n; i < h.size(); ++i) {
    over += h[i];
  }
  for (std::size_t i = 0; i < n; ++i) {
    std::fprintf(f, "%06zu %06llu\n", i, static_cast<unsigned long long>(h[i]));
  }
  std::fprintf(f, "# Total: %09llu\n", static_cast<unsigned long long>(total));
  std::fprintf(f, "# Min Latencies: %05lld\n", static_cast<long long>(min_ns / 1000));
  std::fprintf(f, "# Avg Latencies: %05lld\n",
               static_cast<long long>(std::llround(avg_ns / 1000.0)));
  std::fprintf(f, "# Max Latencies: %05lld\n", static_cast<long long>(max_ns / 1000));
  std::fprintf(f, "# Histogram Overflows: %05llu\n", static_cast<unsigned long long>(over));
}

nlohmann::json to_json(const Pct& p) {
  return {{"min", p.min},    {"avg", p.avg},      {"p50", p.p50}, {"p99", p.p99},
          {"p99.9", p.p999}, {"p99.99", p.p9999}, {"max", p.max}};
}

struct Options {
  int interval_us = 100;
  int priority = c3::cfg::kRtTask.priority;
  int cpu = -1;
  std::string duration;
  std::int64_t loops = 0;
  int hist_us = 0;
  std::string histfile;
  std::string exec_histfile;
  std::string json_path;
  std::string png;
  std::string work = "full";
  bool quiet = false;
  bool require_rt = false;
  int latency_us = 0;   // PM QoS: /dev/cpu_dma_latency held at this for the run
  bool laptop = false;  // leave /dev/cpu_dma_latency alone
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("-i,--interval", o.interval_us, "period in us (default 100)")
      ->check(CLI::Range(20, 10000));
  app.add_option("-p,--priority", o.priority, "SCHED_FIFO priority (default 90)")
      ->check(CLI::Range(1, 99));
  app.add_option("-a,--affinity", o.cpu, "pin to this CPU (default: no pinning)")
      ->check(CLI::Range(0, 1023));
  app.add_option("-D,--duration", o.duration, "run time: N[s|m|h|d]");
  app.add_option("-l,--loops", o.loops, "number of cycles (0: until the duration)")
      ->check(CLI::Range(0L, 1L << 40));
  app.add_option("-h,--histogram", o.hist_us,
                 "dump a wake-up latency histogram up to US (1 us buckets)")
      ->check(CLI::Range(1, static_cast<int>(c3::rt::kJitterHistogramBuckets)));
  app.add_option("--histfile", o.histfile, "write the histogram to this file instead of stdout");
  app.add_option("--exec-histfile", o.exec_histfile, "execution-time histogram, same format");
  app.add_option("--json", o.json_path, "write the results as JSON to this file");
  app.add_option("--png", o.png,
                 "plot the histogram(s) to this PNG (/usr/bin/python3 + matplotlib)");
  app.add_option("--work", o.work,
                 "per-cycle work: full (RT step, both arms, full supervisor) or empty")
      ->check(CLI::IsMember({"full", "empty"}));
  app.add_flag("-q,--quiet", o.quiet, "print only the summary at the end");
  app.add_flag("--require-rt", o.require_rt, "refuse to run without SCHED_FIFO and mlockall");
  app.add_option("--latency", o.latency_us,
                 "PM QoS: hold /dev/cpu_dma_latency at US for the run (default 0, as cyclictest)")
      ->check(CLI::Range(0, 100000));
  app.add_flag("--laptop", o.laptop, "leave /dev/cpu_dma_latency alone (cyclictest's --laptop)");
}

// The controller on a MockBus, for --work full brought to Teleop in simulated time with
// the same step the executive will run. Null (with the reason on stderr) if it fails.
std::unique_ptr<Work> make_work(const Options& o, std::int64_t period_ns) {
  auto w = std::make_unique<Work>();
  w->full = o.work == "full";
  c3::rt::ControllerConfig cc = c3::rt::default_controller_config();
  cc.period_ns = period_ns;
  std::array<double, c3::kin::kJoints> q{};
  const c3::rt::JointVec h = c3::rt::default_home_q();
  for (std::size_t k = 0; k < q.size(); ++k) {
    q[k] = h[k % 6];
  }
  w->bus.set_positions(q);
  if (const c3::hal::BusStatus st = w->bus.open(); st != c3::hal::BusStatus::kOk) {
    std::fprintf(stderr, "c3-jitter: the mock bus did not open: %s\n", c3::hal::to_string(st));
    return nullptr;
  }
  w->ctl = std::make_unique<c3::rt::Controller>(cc, w->bus);
  if (!w->full) {
    return w;
  }
  // Unchecked: a fresh controller's queue has room; a lost command fails the Teleop check.
  (void)w->ctl->servo_on();
  std::int64_t t = c3::rt::monotonic_ns() - 2'000'000'000;
  for (int i = 0; i < 20000 && w->ctl->state() != c3::rt::State::kTeleop; ++i) {
    if (t >= w->next_target_ns) {
      // Unchecked: a dropped target is counted, and the next one follows in 9 ms.
      (void)w->ctl->submit_target(synthetic_target(*w->ctl, t, ++w->seq));
      w->next_target_ns = t + 9'000'000;
    }
    w->ctl->rt_step(t);
    t += period_ns;
  }
  if (w->ctl->state() != c3::rt::State::kTeleop) {
    std::fprintf(stderr, "c3-jitter: the controller did not reach Teleop (state %s)\n",
                 c3::rt::to_string(w->ctl->state()));
    return nullptr;
  }
  w->next_target_ns = 0;
  return w;
}

c3::rt::ExecutiveConfig exec_config(const Options& o, std::int64_t period_ns,
                                    std::int64_t duration_ns) {
  c3::rt::ExecutiveConfig ec;
  ec.period_ns = period_ns;
  ec.priority = o.priority;
  ec.cpu = o.cpu;
  ec.loops = o.loops;
  ec.duration_ns = o.loops > 0 ? 0 : duration_ns;
  ec.require_rt = o.require_rt;
  ec.cpu_dma_latency_us = o.laptop ? -1 : o.latency_us;
  ec.name = "c3-jitter";
  return ec;
}

// Non-RT logger stand-in: drains the controller's rings like c3-teleop's logger would,
// from construction until stop().
class Drainer {
 public:
  explicit Drainer(c3::rt::Controller& ctl)
      : thread_([this, &ctl] {
          while (!stop_.load()) {
            c3::rt::RtTelemetry t;
            while (ctl.rt_telemetry().try_pop(t)) {
            }
            c3::rt::Event e;
            while (ctl.rt_events().try_pop(e)) {
            }
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
          }
        }) {}
  ~Drainer() { stop(); }
  Drainer(const Drainer&) = delete;
  Drainer& operator=(const Drainer&) = delete;
  void stop() {
    stop_ = true;
    if (thread_.joinable()) {
      thread_.join();
    }
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// What a run measured, ready to print.
struct Results {
  const ExecutiveStats& s;
  const c3::rt::SchedulingReport& report;
  Pct wake;
  Pct exec;
  double cycles;  // at least 1: the divisor of the averages
  c3::rt::State state;
};

Results summarize(const c3::rt::PeriodicExecutive& exec, const std::vector<CycleSample>& samples,
                  const c3::rt::Controller& ctl) {
  const ExecutiveStats& s = exec.stats();
  const std::size_t n = exec.samples_written();
  std::vector<std::int32_t> wake(n), ex(n);
  for (std::size_t i = 0; i < n; ++i) {
    wake[i] = samples[i].wake_ns;
    ex[i] = samples[i].exec_ns;
  }
  const double cyc = static_cast<double>(std::max<std::uint64_t>(s.cycles, 1));
  return {s,
          exec.report(),
          percentiles(wake, static_cast<double>(s.wake_min_ns), static_cast<double>(s.wake_max_ns),
                      s.wake_sum_ns / cyc),
          percentiles(ex, static_cast<double>(s.exec_min_ns), static_cast<double>(s.exec_max_ns),
                      s.exec_sum_ns / cyc),
          cyc,
          ctl.status().state};
}

void print_summary(const Options& o, const Results& r, bool full) {
  const ExecutiveStats& s = r.s;
  std::printf("c3-jitter: %llu cycles at %d us, priority %d, cpu %d, work %s, sched %s%s\n",
              static_cast<unsigned long long>(s.cycles), o.interval_us, o.priority, o.cpu,
              o.work.c_str(), r.report.fifo ? "SCHED_FIFO" : "SCHED_OTHER (not permitted!)",
              r.report.mlocked ? ", mlockall" : ", memory NOT locked");
  std::printf("c3-jitter: %s\n", r.report.pm_qos_note.data());
  std::printf("%-14s %9s %9s %9s %9s %9s %9s %9s\n", "(us)", "min", "avg", "p50", "p99", "p99.9",
              "p99.99", "max");
  auto row = [](const char* name, const Pct& p) {
    std::printf("%-14s %9.2f %9.2f %9.2f %9.2f %9.2f %9.2f %9.2f\n", name, p.min / 1e3, p.avg / 1e3,
                p.p50 / 1e3, p.p99 / 1e3, p.p999 / 1e3, p.p9999 / 1e3, p.max / 1e3);
  };
  row("wake-up", r.wake);
  row("execution", r.exec);
  std::printf(
      "slips %llu (missed releases %llu)%s\n", static_cast<unsigned long long>(s.slips),
      static_cast<unsigned long long>(s.missed_releases),
      full ? (std::string(", controller state ") + c3::rt::to_string(r.state)).c_str() : "");
}

// -h: the wake-up histogram to --histfile (or stdout), the execution-time one to
// --exec-histfile. False when the wake-up histogram's file cannot be opened.
bool write_histograms(const Options& o, const Results& r) {
  const ExecutiveStats& s = r.s;
  const auto max_us = static_cast<std::size_t>(o.hist_us);
  std::FILE* f = o.histfile.empty() ? stdout : std::fopen(o.histfile.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "c3-jitter: cannot write %s\n", o.histfile.c_str());
    return false;
  }
  write_hist(f, s.wake_hist, s.wake_overflow, max_us, s.cycles, s.wake_min_ns,
             s.wake_sum_ns / r.cycles, s.wake_max_ns);
  if (f != stdout) {
    std::fclose(f);
  }
  if (!o.exec_histfile.empty()) {
    std::FILE* g = std::fopen(o.exec_histfile.c_str(), "w");
    if (g != nullptr) {
      write_hist(g, s.exec_hist, s.exec_overflow, max_us, s.cycles, s.exec_min_ns,
                 s.exec_sum_ns / r.cycles, s.exec_max_ns);
      std::fclose(g);
    }
  }
  return true;
}

void write_json(const Options& o, const Results& r) {
  nlohmann::json j = {
      {"tool", "c3-jitter"},
      {"interval_us", o.interval_us},
      {"priority", o.priority},
      {"cpu", o.cpu},
      {"work", o.work},
      {"cycles", r.s.cycles},
      {"slips", r.s.slips},
      {"missed_releases", r.s.missed_releases},
      {"sched",
       {{"fifo", r.report.fifo},
        {"mlocked", r.report.mlocked},
        {"affinity", r.report.affinity},
        {"pm_qos_us", r.report.pm_qos_us},  // -1: not held
        {"pm_qos", r.report.pm_qos_note.data()},
        {"note", r.report.note.data()}}},
      {"wakeup_ns", to_json(r.wake)},
      {"exec_ns", to_json(r.exec)},
      {"controller_state", c3::rt::to_string(r.state)},
  };
  std::ofstream out(o.json_path);
  out << j.dump(2) << "\n";
}

// --png: c3-jitter-plot.py next to this executable. False when -h/--histfile are missing.
bool plot_png(const Options& o, const char* argv0) {
  if (o.hist_us == 0 || o.histfile.empty()) {
    std::fprintf(stderr, "c3-jitter: --png needs -h US and --histfile PATH\n");
    return false;
  }
  std::string script = std::string(argv0);
  script = script.substr(0, script.find_last_of('/') + 1) + "c3-jitter-plot.py";
  std::string cmd =
      "/usr/bin/python3 '" + script + "' '" + o.png + "' 'wake-up=" + o.histfile + "'";
  if (!o.exec_histfile.empty()) {
    cmd += " 'execution=" + o.exec_histfile + "'";
  }
  cmd += " --title 'c3-jitter " + std::to_string(o.interval_us) + " us, prio " +
         std::to_string(o.priority) + ", work " + o.work + "'";
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "c3-jitter: plotting failed: %s\n", cmd.c_str());
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"c3-jitter: wake-up latency and execution time of the controller's RT executive"};
  app.set_help_flag("--help", "Print this help and exit");
  Options o;
  add_options(app, o);
  CLI11_PARSE(app, argc, argv);

  std::int64_t duration_ns = 0;
  if (!o.duration.empty() && !parse_duration(o.duration, duration_ns)) {
    std::fprintf(stderr, "c3-jitter: bad --duration '%s' (N[s|m|h|d])\n", o.duration.c_str());
    return 1;
  }
  if (duration_ns == 0 && o.loops == 0) {
    duration_ns = 10'000'000'000;  // 10 s by default
  }
  const std::int64_t period_ns = static_cast<std::int64_t>(o.interval_us) * 1000;

  // Everything is set up before the first cycle: controller, rings, sample buffer.
  const std::unique_ptr<Work> w = make_work(o, period_ns);
  if (!w) {
    return 2;
  }
  const std::size_t cap =
      std::min<std::size_t>(o.loops > 0 ? static_cast<std::size_t>(o.loops)
                                        : static_cast<std::size_t>(duration_ns / period_ns + 16),
                            50'000'000);
  std::vector<CycleSample> samples(cap);
  c3::rt::PeriodicExecutive exec;
  Drainer drainer(*w->ctl);
  const c3::rt::ExecStatus st = exec.start(exec_config(o, period_ns, duration_ns), &cycle, w.get(),
                                           samples.data(), samples.size());
  std::fprintf(stderr, "%s\n", exec.report().note.data());
  if (st != c3::rt::ExecStatus::kOk) {
    drainer.stop();
    std::fprintf(stderr, "c3-jitter: executive not started: %s\n", c3::rt::to_string(st));
    return 2;
  }
  if (!o.quiet) {
    std::fprintf(
        stderr, "c3-jitter: period %d us, priority %d, cpu %d, work %s, %s\n", o.interval_us,
        o.priority, o.cpu, o.work.c_str(),
        o.loops > 0 ? (std::to_string(o.loops) + " loops").c_str() : (o.duration + " run").c_str());
  }
  exec.join();
  drainer.stop();

  const Results r = summarize(exec, samples, *w->ctl);
  print_summary(o, r, w->full);
  if (o.hist_us > 0 && !write_histograms(o, r)) {
    return 1;
  }
  if (!o.json_path.empty()) {
    write_json(o, r);
  }
  if (!o.png.empty() && !plot_png(o, argv[0])) {
    return 1;
  }
  return r.s.slips > 0 ? 3 : 0;
}
