// c3-rtcheck: audits this host for the C3 controller's RT task (ADR 0113): PREEMPT_RT,
// SCHED_FIFO, mlockall and their limits, the RT CPU's isolation, SMT and interrupts, RT
// throttling, idle states and PM QoS, cpufreq, THP, swap and the clocksource. Each check
// prints what it found, a verdict and the fix; then the task table it will use.
//
//   c3-rtcheck [--json] [--config FILE] [--cpu N]
//
// --config reads rt.cpu, rt.priority, rt.period_ms and rt.cpu_dma_latency_us from a
// c3-teleop config (only those keys; c3-teleop validates the rest); --cpu overrides rt.cpu.
// Exit code: 0 every check ok; 3 a warning or an unknown; 2 a check that makes the period
// unsafe failed (including: the controller would fall back to normal scheduling);
// 1 bad arguments or an unreadable config.
#include <toml++/toml.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>

#include "c3/core/config.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/executive.hpp"
#include "c3/rt/host_check.hpp"

#include "host_audit.hpp"

namespace {

namespace cfg = c3::cfg;
namespace rtc = c3::rtcheck;

struct Options {
  bool json = false;
  std::string config;
  std::optional<int> cpu;
};

constexpr const char* kUsage = "usage: c3-rtcheck [--json] [--config FILE] [--cpu N]\n";

std::optional<int> parse_int(std::string_view s) {
  int v = 0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc{} || r.ptr != s.data() + s.size()) {
    return std::nullopt;
  }
  return v;
}

std::optional<Options> parse_args(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--json") {
      o.json = true;
    } else if (a == "--config" && has_value) {
      o.config = argv[++i];
    } else if (a == "--cpu" && has_value) {
      o.cpu = parse_int(argv[++i]);
      if (!o.cpu || *o.cpu < -1 || *o.cpu >= CPU_SETSIZE) {
        std::fprintf(stderr, "c3-rtcheck: --cpu wants -1..%d\n", CPU_SETSIZE - 1);
        return std::nullopt;
      }
    } else {
      std::fprintf(stderr, "%s", kUsage);
      return std::nullopt;
    }
  }
  return o;
}

// An integer key of the config within [lo, hi]; `out` unchanged when the key is absent.
bool read_int_key(const toml::table& root, std::string_view key, long long lo, long long hi,
                  int& out) {
  const auto node = root.at_path(key);
  if (!node) {
    return true;
  }
  const auto v = node.value<long long>();
  if (!v || *v < lo || *v > hi) {
    std::fprintf(stderr, "c3-rtcheck: config: %.*s must be an integer in [%lld, %lld]\n",
                 static_cast<int>(key.size()), key.data(), lo, hi);
    return false;
  }
  out = static_cast<int>(*v);
  return true;
}

bool load_config(const std::string& path, rtc::AuditTarget& t) {
  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "c3-rtcheck: cannot read config %s\n", path.c_str());
    return false;
  }
  std::ostringstream text;
  text << in.rdbuf();
  toml::table root;
  try {
    root = toml::parse(text.str(), path);
  } catch (const toml::parse_error& e) {
    std::fprintf(stderr, "c3-rtcheck: config %s: %s\n", path.c_str(), e.what());
    return false;
  }
  if (const auto ms = root.at_path("rt.period_ms").value<double>()) {
    if (*ms < 0.02 || *ms > 10.0) {
      std::fprintf(stderr, "c3-rtcheck: config: rt.period_ms must be in [0.02, 10]\n");
      return false;
    }
    t.period_ns = std::llround(*ms * 1e6);
  }
  return read_int_key(root, "rt.cpu", -1, CPU_SETSIZE - 1, t.rt_cpu) &&
         read_int_key(root, "rt.priority", 1, 99, t.rt_priority) &&
         read_int_key(root, "rt.cpu_dma_latency_us", -1, 100000, t.cpu_dma_latency_us);
}

rtc::HostProbes probe(const c3::rt::HostCapabilities& caps, const rtc::AuditTarget& t) {
  rtc::HostProbes p;
  p.uname_version = caps.kernel_version.data();
  p.fifo_permitted = caps.fifo_permitted;
  p.mlock_permitted = caps.mlock_permitted;
  std::array<char, 128> note{};
  // The controller's own PM QoS request, held for an instant: it ends when the fd closes.
  const int fd = c3::rt::hold_cpu_dma_latency(
      "/dev/cpu_dma_latency", t.cpu_dma_latency_us < 0 ? 0 : t.cpu_dma_latency_us, note);
  p.pm_qos_held = fd >= 0;
  if (fd >= 0) {
    ::close(fd);
  }
  p.pm_qos_note = note.data();
  return p;
}

nlohmann::json tasks_json() {
  nlohmann::json tasks = nlohmann::json::array();
  for (const auto& t : cfg::kTaskTable) {
    tasks.push_back({{"name", std::string(t.name)},
                     {"sched", t.sched == cfg::Sched::kFifo ? "fifo" : "other"},
                     {"priority", t.priority},
                     {"cpu", t.cpu},
                     {"stack_bytes", t.stack_bytes}});
  }
  return tasks;
}

void print_json(const std::vector<rtc::Check>& checks, const rtc::AuditTarget& t,
                const c3::rt::HostCapabilities& caps) {
  nlohmann::json out;
  out["kernel_release"] = caps.kernel_release.data();
  out["online_cpus"] = caps.online_cpus;
  out["rt_setup_possible"] = caps.fifo_permitted && caps.mlock_permitted;
  out["target"] = {{"rt_cpu", t.rt_cpu},
                   {"rt_priority", t.rt_priority},
                   {"period_ns", t.period_ns},
                   {"cpu_dma_latency_us", t.cpu_dma_latency_us}};
  nlohmann::json arr = nlohmann::json::array();
  for (const auto& c : checks) {
    arr.push_back({{"id", c.id},
                   {"title", c.title},
                   {"found", c.found},
                   {"verdict", std::string(rtc::verdict_name(c.verdict))},
                   {"fix", c.fix}});
  }
  out["checks"] = std::move(arr);
  out["exit_code"] = rtc::exit_code(checks);
  out["bus_exchange_ticks"] = c3::hal::kBusExchangeTicks;
  out["tasks"] = tasks_json();
  std::printf("%s\n", out.dump(2).c_str());
}

void print_text(const std::vector<rtc::Check>& checks, const rtc::AuditTarget& t,
                const c3::rt::HostCapabilities& caps) {
  std::printf("c3-rtcheck: host audit for the RT task (cpu %d, SCHED_FIFO %d, period %lld us)\n",
              t.rt_cpu, t.rt_priority, static_cast<long long>(t.period_ns / 1000));
  std::printf("kernel %s, %d online CPUs\n\n", caps.kernel_release.data(), caps.online_cpus);
  int counts[4] = {0, 0, 0, 0};
  for (const auto& c : checks) {
    ++counts[static_cast<int>(c.verdict)];
    const std::string_view v = rtc::verdict_name(c.verdict);
    std::printf("[%-7.*s] %-20s %s\n", static_cast<int>(v.size()), v.data(), c.id.c_str(),
                c.title.c_str());
    std::printf("          found: %s\n", c.found.c_str());
    if (!c.fix.empty()) {
      std::printf("          fix:   %s\n", c.fix.c_str());
    }
  }
  const int code = rtc::exit_code(checks);
  std::printf("\nsummary: %d ok, %d warn, %d bad, %d unknown -> exit %d (%s)\n", counts[0],
              counts[1], counts[2], counts[3], code,
              code == 0   ? "all ok"
              : code == 2 ? "the period is unsafe on this host"
                          : "warnings or unknowns: latency may suffer");
  std::printf("\nconfiguration (rt/core/include/c3/core/config.hpp)\n");
  std::printf("  arms x joints     %zu x %zu\n", c3::kin::kArms, c3::kin::kJointsPerArm);
  std::printf("  bus exchange every %d ticks\n", c3::hal::kBusExchangeTicks);
  std::printf("  %-10s %-6s %4s %4s %10s\n", "task", "sched", "prio", "cpu", "stack");
  for (const auto& task : cfg::kTaskTable) {
    std::printf("  %-10.*s %-6s %4d %4d %10zu\n", static_cast<int>(task.name.size()),
                task.name.data(), task.sched == cfg::Sched::kFifo ? "fifo" : "other", task.priority,
                task.cpu, task.stack_bytes);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const auto opt = parse_args(argc, argv);
  if (!opt) {
    return 1;
  }
  rtc::AuditTarget target;
  if (!opt->config.empty() && !load_config(opt->config, target)) {
    return 1;
  }
  if (opt->cpu) {
    target.rt_cpu = *opt->cpu;
  }
  const c3::rt::HostCapabilities caps = c3::rt::probe_host();
  const rtc::RealHostFiles files;
  const auto checks = rtc::audit_host(files, probe(caps, target), target);
  if (opt->json) {
    print_json(checks, target, caps);
  } else {
    print_text(checks, target, caps);
  }
  return rtc::exit_code(checks);
}
