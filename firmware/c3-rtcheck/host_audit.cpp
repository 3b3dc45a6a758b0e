// The verdict rules are ADR 0113's; docs/realtime.md "Host audit: c3-rtcheck" lists them.
#include "host_audit.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

namespace c3::rtcheck {
namespace {

constexpr std::string_view kCpuDir = "/sys/devices/system/cpu";
constexpr int kMaxCpus = 4096;
constexpr unsigned kCapIpcLock = 14;  // linux/capability.h
constexpr unsigned kCapSysNice = 23;
constexpr long long kArphrdCan = 280;  // linux/if_arp.h ARPHRD_CAN

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string_view::npos) {
    return {};
  }
  const auto e = s.find_last_not_of(" \t\r\n");
  return std::string(s.substr(b, e - b + 1));
}

std::optional<std::string> read_trim(const HostFiles& f, const std::string& path) {
  auto s = f.read(path);
  if (!s) {
    return std::nullopt;
  }
  return trim(*s);
}

std::optional<long long> to_int(std::string_view s) {
  const std::string t = trim(s);
  long long v = 0;
  const char* end = t.data() + t.size();
  const auto r = std::from_chars(t.data(), end, v);
  if (r.ec != std::errc{} || r.ptr != end || t.empty()) {
    return std::nullopt;
  }
  return v;
}

std::string unreadable(const std::string& path) {
  return "cannot read " + path + " (not there or not readable)";
}

bool has(const std::vector<int>& v, int x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

// {0,1,2,5} -> "0-2,5"
std::string cpu_list_string(std::vector<int> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  std::string out;
  for (std::size_t i = 0; i < v.size();) {
    std::size_t j = i;
    while (j + 1 < v.size() && v[j + 1] == v[j] + 1) {
      ++j;
    }
    // Appended piece by piece: `"," + std::to_string` trips g++ 12's -Wrestrict at -O3 (a
    // false positive of its std::string inlining; the controller-PC build is -O3).
    if (!out.empty()) {
      out += ',';
    }
    out += std::to_string(v[i]);
    if (j > i) {
      out += '-';
      out += std::to_string(v[j]);
    }
    i = j + 1;
  }
  return out.empty() ? "(none)" : out;
}

std::string cpu_path(int cpu, std::string_view rest) {
  return std::string(kCpuDir) + "/cpu" + std::to_string(cpu) + std::string(rest);
}

// The online CPUs: /sys/devices/system/cpu/online, else the cpuN directories.
std::vector<int> online_cpus(const HostFiles& f) {
  if (auto s = f.read(std::string(kCpuDir) + "/online")) {
    return parse_cpu_list(*s);
  }
  std::vector<int> out;
  for (const auto& name : f.list(std::string(kCpuDir))) {
    if (name.size() > 3 && name.compare(0, 3, "cpu") == 0) {
      if (auto n = to_int(std::string_view(name).substr(3)); n && *n >= 0 && *n < kMaxCpus) {
        out.push_back(static_cast<int>(*n));
      }
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The CPUs that are not the RT CPU ("housekeeping"), as a list for the fixes.
std::string housekeeping(const std::vector<int>& online, int rt_cpu) {
  std::vector<int> hk;
  std::copy_if(online.begin(), online.end(), std::back_inserter(hk),
               [rt_cpu](int c) { return c != rt_cpu; });
  return hk.empty() ? "0" : cpu_list_string(hk);
}

std::string us(std::int64_t ns) {
  return std::to_string(ns / 1000) + " us";
}

Check make(std::string_view id, std::string title) {
  Check c;
  c.id = std::string(id);
  c.title = std::move(title);
  return c;
}

Check unknown(Check c, const std::string& path, std::string fix = {}) {
  c.found = unreadable(path);
  c.verdict = Verdict::kUnknown;
  c.fix = std::move(fix);
  return c;
}

std::string no_rt_cpu() {
  return "rt.cpu = -1: the RT task is not pinned, so no CPU is kept for it";
}

// --- Process: kernel, scheduling, memory ---------------------------------------------------

Check check_preempt_rt(const HostFiles& f, const HostProbes& p) {
  Check c = make("preempt_rt", "PREEMPT_RT kernel");
  const auto realtime = read_trim(f, "/sys/kernel/realtime");
  const bool in_uname = p.uname_version.find("PREEMPT_RT") != std::string::npos;
  c.found = "uname -v: '" + p.uname_version +
            "'; /sys/kernel/realtime: " + (realtime ? "'" + *realtime + "'" : "not there");
  const bool rt = in_uname || (realtime && *realtime == "1");
  c.verdict = rt ? Verdict::kOk : Verdict::kBad;
  if (!rt) {
    c.fix =
        "boot a PREEMPT_RT kernel (Debian: linux-image-rt-amd64); without it wake-up latency "
        "has no bound";
  }
  return c;
}

Check check_fifo(const HostProbes& p) {
  Check c = make("sched_fifo", "SCHED_FIFO permitted");
  c.found = p.fifo_permitted ? "a probe thread switched to SCHED_FIFO"
                             : "SCHED_FIFO refused: the controller would run with normal "
                               "scheduling (the documented fallback)";
  c.verdict = p.fifo_permitted ? Verdict::kOk : Verdict::kBad;
  if (!p.fifo_permitted) {
    c.fix =
        "run under the systemd unit (LimitRTPRIO=99), or give the user rtprio in "
        "/etc/security/limits.d (@c3 - rtprio 95), or CAP_SYS_NICE";
  }
  return c;
}

Check check_mlock(const HostProbes& p) {
  Check c = make("mlockall", "mlockall permitted");
  c.found = p.mlock_permitted ? "mlockall(MCL_CURRENT | MCL_FUTURE) succeeded (then undone)"
                              : "mlockall(MCL_CURRENT | MCL_FUTURE) failed: page faults "
                                "can stall the RT task";
  c.verdict = p.mlock_permitted ? Verdict::kOk : Verdict::kBad;
  if (!p.mlock_permitted) {
    c.fix =
        "LimitMEMLOCK=infinity in the unit, or memlock unlimited in "
        "/etc/security/limits.d, or CAP_IPC_LOCK";
  }
  return c;
}

// "Max realtime priority     0     0" -> the soft limit ("unlimited" -> -1).
std::optional<long long> soft_limit(const std::string& limits, std::string_view name) {
  std::istringstream in(limits);
  std::string line;
  while (std::getline(in, line)) {
    if (line.compare(0, name.size(), name) != 0) {
      continue;
    }
    std::istringstream rest(line.substr(name.size()));
    std::string soft;
    rest >> soft;
    if (soft == "unlimited") {
      return -1;
    }
    return to_int(soft);
  }
  return std::nullopt;
}

// CapEff of /proc/self/status has `bit`.
bool has_cap(const std::optional<std::string>& status, unsigned bit) {
  if (!status) {
    return false;
  }
  const auto pos = status->find("CapEff:");
  if (pos == std::string::npos) {
    return false;
  }
  const std::string hex = trim(status->substr(pos + 7, status->find('\n', pos) - pos - 7));
  std::uint64_t v = 0;
  const auto r = std::from_chars(hex.data(), hex.data() + hex.size(), v, 16);
  return r.ec == std::errc{} && ((v >> bit) & 1U) != 0;
}

Check check_rtprio(const HostFiles& f, const AuditTarget& t) {
  Check c = make("rlimit_rtprio", "RLIMIT_RTPRIO covers the RT priority");
  const auto limits = f.read("/proc/self/limits");
  const auto v = limits ? soft_limit(*limits, "Max realtime priority") : std::nullopt;
  if (!v) {
    return unknown(std::move(c), "/proc/self/limits");
  }
  const bool cap = has_cap(f.read("/proc/self/status"), kCapSysNice);
  c.found = "soft limit " + (*v < 0 ? std::string("unlimited") : std::to_string(*v)) +
            ", CAP_SYS_NICE " + (cap ? "yes" : "no") + "; the RT task asks for " +
            std::to_string(t.rt_priority);
  const bool ok = cap || *v < 0 || *v >= t.rt_priority;
  c.verdict = ok ? Verdict::kOk : Verdict::kBad;
  if (!ok) {
    c.found += ": SCHED_FIFO " + std::to_string(t.rt_priority) + " would be refused";
    c.fix = "LimitRTPRIO=99 in the unit, or rtprio >= " + std::to_string(t.rt_priority) +
            " in /etc/security/limits.d, or run as root";
  }
  return c;
}

Check check_memlock(const HostFiles& f) {
  Check c = make("rlimit_memlock", "RLIMIT_MEMLOCK unlimited");
  const auto limits = f.read("/proc/self/limits");
  const auto v = limits ? soft_limit(*limits, "Max locked memory") : std::nullopt;
  if (!v) {
    return unknown(std::move(c), "/proc/self/limits");
  }
  const bool cap = has_cap(f.read("/proc/self/status"), kCapIpcLock);
  c.found = "soft limit " + (*v < 0 ? std::string("unlimited") : std::to_string(*v) + " bytes") +
            ", CAP_IPC_LOCK " + (cap ? "yes" : "no");
  const bool ok = cap || *v < 0;
  c.verdict = ok ? Verdict::kOk : Verdict::kWarn;
  if (!ok) {
    c.found += ": after mlockall(MCL_FUTURE) any allocation past the limit fails";
    c.fix = "LimitMEMLOCK=infinity in the unit, or memlock unlimited in /etc/security/limits.d";
  }
  return c;
}

// --- CPUs: the RT CPU, isolation, SMT --------------------------------------------------------

Check check_rt_cpu(const std::vector<int>& online, const AuditTarget& t) {
  Check c = make("rt_cpu", "the RT CPU is online");
  c.found = "rt.cpu = " + std::to_string(t.rt_cpu) + ", online CPUs " + cpu_list_string(online);
  if (t.rt_cpu < 0) {
    c.found = no_rt_cpu();
    c.verdict = Verdict::kWarn;
    c.fix =
        "set rt.cpu to an isolated CPU (the default is " + std::to_string(cfg::kRtTask.cpu) + ")";
  } else if (online.empty()) {
    return unknown(std::move(c), std::string(kCpuDir) + "/online");
  } else if (!has(online, t.rt_cpu)) {
    c.found += ": the RT thread cannot be pinned there";
    c.verdict = Verdict::kBad;
    c.fix = "set rt.cpu to one of " + cpu_list_string(online) + " (or bring the CPU online)";
  } else {
    c.verdict = Verdict::kOk;
  }
  return c;
}

std::vector<int> cmdline_cpus(const std::optional<std::string>& cmdline, std::string_view key) {
  if (!cmdline) {
    return {};
  }
  const auto v = cmdline_value(*cmdline, key);
  return v ? parse_cpu_list(*v) : std::vector<int>{};
}

Check check_isolation(const HostFiles& f, const std::vector<int>& online, const AuditTarget& t) {
  Check c = make("isolation", "the RT CPU is isolated (isolcpus, nohz_full, rcu_nocbs)");
  const auto cmdline = f.read("/proc/cmdline");
  const auto iso = f.read(std::string(kCpuDir) + "/isolated");
  if (!cmdline && !iso) {
    return unknown(std::move(c), "/proc/cmdline");
  }
  const auto nohz = f.read(std::string(kCpuDir) + "/nohz_full");
  const std::vector<int> isolated = iso ? parse_cpu_list(*iso) : std::vector<int>{};
  const std::vector<int> nohz_sys = nohz ? parse_cpu_list(*nohz) : std::vector<int>{};
  const int n = t.rt_cpu;
  const bool in_isolcpus = has(cmdline_cpus(cmdline, "isolcpus"), n);
  const bool in_nohz = has(cmdline_cpus(cmdline, "nohz_full"), n) || has(nohz_sys, n);
  const bool in_nocbs = has(cmdline_cpus(cmdline, "rcu_nocbs"), n);
  c.found = "isolated " + cpu_list_string(isolated) + ", nohz_full " + cpu_list_string(nohz_sys) +
            "; for cpu " + std::to_string(n) + ": isolcpus " + (in_isolcpus ? "yes" : "no") +
            ", nohz_full " + (in_nohz ? "yes" : "no") + ", rcu_nocbs " + (in_nocbs ? "yes" : "no");
  if (n < 0) {
    c.found = no_rt_cpu();
  }
  const bool isolated_ok = n >= 0 && (in_isolcpus || has(isolated, n));
  // nohz_full implies rcu_nocbs for its CPUs.
  const bool offloaded = in_nocbs || in_nohz;
  c.verdict = isolated_ok && offloaded ? Verdict::kOk : Verdict::kWarn;
  if (c.verdict != Verdict::kOk) {
    const std::string cpu = n < 0 ? std::to_string(cfg::kRtTask.cpu) : std::to_string(n);
    c.fix = "kernel command line: isolcpus=managed_irq,domain," + cpu + " nohz_full=" + cpu +
            " rcu_nocbs=" + cpu + " irqaffinity=" + housekeeping(online, n < 0 ? 1 : n) +
            " (tuned realtime: isolated_cores=" + cpu + " in /etc/tuned/realtime-variables.conf)";
  }
  return c;
}

Check check_smt(const HostFiles& f, const AuditTarget& t) {
  Check c = make("smt", "the RT CPU has no SMT sibling");
  const auto control = read_trim(f, std::string(kCpuDir) + "/smt/control");
  const std::string ctl = "; smt/control: " + (control ? *control : std::string("not there"));
  if (t.rt_cpu < 0) {
    c.found = no_rt_cpu() + ctl;
    c.verdict =
        control && (*control == "off" || *control == "forceoff" || *control == "notsupported")
            ? Verdict::kOk
            : Verdict::kWarn;
    c.fix = c.verdict == Verdict::kOk ? "" : "nosmt on the kernel command line";
    return c;
  }
  const std::string path = cpu_path(t.rt_cpu, "/topology/thread_siblings_list");
  const auto sib = f.read(path);
  if (!sib) {
    return unknown(std::move(c), path);
  }
  std::vector<int> others = parse_cpu_list(*sib);
  others.erase(std::remove(others.begin(), others.end(), t.rt_cpu), others.end());
  c.found = "cpu" + std::to_string(t.rt_cpu) + " siblings: " + trim(*sib) + ctl;
  c.verdict = others.empty() ? Verdict::kOk : Verdict::kWarn;
  if (!others.empty()) {
    c.found += ": cpu " + cpu_list_string(others) +
               " shares the core (execution units, L1/L2): its load stretches the RT step";
    c.fix = "nosmt on the kernel command line, or echo off > " + std::string(kCpuDir) +
            "/smt/control, or echo 0 > " + cpu_path(others.front(), "/online") +
            ", or SMT off in the BIOS";
  }
  return c;
}

// --- Interrupts ----------------------------------------------------------------------------

std::set<std::string> can_interfaces(const HostFiles& f) {
  std::set<std::string> out;
  for (const auto& name : f.list("/sys/class/net")) {
    const auto type = f.read("/sys/class/net/" + name + "/type");
    if (type && to_int(*type) == kArphrdCan) {
      out.insert(name);
    }
  }
  return out;
}

bool names_can(const std::string& line, const std::set<std::string>& ifaces) {
  std::string tokens = line;
  std::replace(tokens.begin(), tokens.end(), ',', ' ');
  std::istringstream in(tokens);
  std::string tok;
  in >> tok;  // "N:"
  while (in >> tok) {
    const bool can_n = tok.size() > 3 && tok.compare(0, 3, "can") == 0 &&
                       std::isdigit(static_cast<unsigned char>(tok[3])) != 0;
    if (can_n || ifaces.count(tok) != 0) {
      return true;
    }
  }
  return false;
}

// The IRQ numbers whose /proc/interrupts line names a CAN interface.
std::vector<int> can_irqs(const std::string& interrupts, const std::set<std::string>& ifaces) {
  std::vector<int> out;
  std::istringstream in(interrupts);
  std::string line;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    const auto irq = colon == std::string::npos ? std::nullopt : to_int(line.substr(0, colon));
    if (irq && *irq >= 0 && names_can(line, ifaces)) {
      out.push_back(static_cast<int>(*irq));
    }
  }
  return out;
}

std::string join(const std::set<std::string>& s) {
  std::string out;
  for (const auto& x : s) {
    out += (out.empty() ? "" : ",") + x;
  }
  return out.empty() ? "none" : out;
}

Check check_can_irqs(const HostFiles& f, const std::vector<int>& online, const AuditTarget& t) {
  Check c = make("can_irq_affinity", "CAN interrupts stay off the RT CPU");
  const auto interrupts = f.read("/proc/interrupts");
  if (!interrupts) {
    return unknown(std::move(c), "/proc/interrupts");
  }
  const auto ifaces = can_interfaces(f);
  const auto irqs = can_irqs(*interrupts, ifaces);
  c.found = "CAN interfaces (type 280): " + join(ifaces);
  if (irqs.empty()) {
    c.found +=
        "; no IRQ in /proc/interrupts names a CAN device (none, virtual or USB: a USB "
        "adapter's IRQ is its host controller's)";
    c.verdict = Verdict::kUnknown;
    return c;
  }
  std::vector<int> on_rt;
  for (int irq : irqs) {
    const std::string path = "/proc/irq/" + std::to_string(irq) + "/smp_affinity_list";
    const auto aff = read_trim(f, path);
    c.found += "; IRQ " + std::to_string(irq) + " -> " + (aff ? *aff : "unreadable");
    if (!aff || t.rt_cpu < 0 || has(parse_cpu_list(*aff), t.rt_cpu)) {
      on_rt.push_back(irq);
    }
  }
  c.verdict = on_rt.empty() ? Verdict::kOk : Verdict::kWarn;
  if (!on_rt.empty()) {
    const std::string hk = housekeeping(online, t.rt_cpu);
    c.found +=
        t.rt_cpu < 0 ? "; " + no_rt_cpu() : "; may run on RT cpu " + std::to_string(t.rt_cpu);
    c.fix = "echo " + hk + " > /proc/irq/" + std::to_string(on_rt.front()) +
            "/smp_affinity_list (each listed IRQ; at boot: irqaffinity=" + hk +
            "; tuned realtime bans the isolated cores from irqbalance)";
  }
  return c;
}

Check check_default_affinity(const HostFiles& f, const std::vector<int>& online,
                             const AuditTarget& t) {
  Check c = make("irq_default_affinity", "new interrupts default off the RT CPU");
  const auto mask = read_trim(f, "/proc/irq/default_smp_affinity");
  if (!mask) {
    return unknown(std::move(c), "/proc/irq/default_smp_affinity");
  }
  const auto cpus = parse_cpu_mask(*mask);
  c.found = "/proc/irq/default_smp_affinity " + *mask + " (cpus " + cpu_list_string(cpus) + ")";
  const bool ok = t.rt_cpu >= 0 && !has(cpus, t.rt_cpu);
  c.verdict = ok ? Verdict::kOk : Verdict::kWarn;
  if (!ok) {
    c.found += t.rt_cpu < 0 ? "; " + no_rt_cpu() : "; includes RT cpu " + std::to_string(t.rt_cpu);
    c.fix = "irqaffinity=" + housekeeping(online, t.rt_cpu) +
            " on the kernel command line (tuned realtime's isolated_cores does the same at "
            "run time)";
  }
  return c;
}

// --- Scheduler, idle, frequency ------------------------------------------------------------

Check check_throttling(const HostFiles& f) {
  Check c = make("rt_throttling", "RT throttling off (sched_rt_runtime_us)");
  const auto runtime = read_trim(f, "/proc/sys/kernel/sched_rt_runtime_us");
  const auto period = read_trim(f, "/proc/sys/kernel/sched_rt_period_us");
  const auto r_read = runtime ? to_int(*runtime) : std::nullopt;
  const auto p_read = period ? to_int(*period) : std::nullopt;
  if (!r_read || !p_read) {
    return unknown(std::move(c), !r_read ? "/proc/sys/kernel/sched_rt_runtime_us"
                                         : "/proc/sys/kernel/sched_rt_period_us");
  }
  // Plain values from here: g++ 12 at -O3 cannot see through the optionals (a false
  // -Wmaybe-uninitialized).
  const long long r = *r_read;
  const long long p = *p_read;
  c.found =
      "sched_rt_runtime_us " + std::to_string(r) + ", sched_rt_period_us " + std::to_string(p);
  const bool ok = r < 0 || r >= p;
  c.verdict = ok ? Verdict::kOk : Verdict::kWarn;
  if (!ok) {
    c.found += ": once the RT threads of a CPU use " + std::to_string(r) + " us of a " +
               std::to_string(p) + " us window, they are stopped for " + std::to_string(p - r) +
               " us (hundreds of missed releases: a slip-budget fault)";
    c.fix =
        "sysctl kernel.sched_rt_runtime_us=-1 (/etc/sysctl.d/), as tuned realtime does; only "
        "with the RT CPU isolated";
  }
  return c;
}

struct IdleState {
  std::string name;
  long long latency_us = 0;
  bool disabled = false;
};

std::vector<IdleState> idle_states(const HostFiles& f, int cpu) {
  std::vector<IdleState> out;
  const std::string dir = cpu_path(cpu, "/cpuidle");
  for (const auto& s : f.list(dir)) {
    if (s.compare(0, 5, "state") != 0) {
      continue;
    }
    const auto lat = read_trim(f, dir + "/" + s + "/latency");
    const auto l = lat ? to_int(*lat) : std::nullopt;
    if (!l) {
      continue;
    }
    const auto name = read_trim(f, dir + "/" + s + "/name");
    const auto dis = read_trim(f, dir + "/" + s + "/disable");
    out.push_back({name ? *name : s, *l, dis && *dis != "0"});
  }
  std::stable_sort(out.begin(), out.end(), [](const IdleState& a, const IdleState& b) {
    return a.latency_us < b.latency_us;
  });
  return out;
}

// The deepest enabled idle state of the RT CPU (of every online CPU when unpinned).
struct IdleSummary {
  bool any = false;  // some CPU lists states
  bool idle_poll = false;
  std::string text;
  long long deepest_us = 0;
  std::string deepest_name;
};

IdleSummary summarise_idle(const HostFiles& f, const std::vector<int>& online, int rt_cpu) {
  IdleSummary s;
  const auto cmdline = f.read("/proc/cmdline");
  s.idle_poll = cmdline && cmdline_value(*cmdline, "idle") == std::optional<std::string>("poll");
  const std::vector<int> cpus = rt_cpu >= 0 ? std::vector<int>{rt_cpu} : online;
  for (int cpu : cpus) {
    const auto states = idle_states(f, cpu);
    s.any = s.any || !states.empty();
    std::string line = "cpu" + std::to_string(cpu) + ":";
    for (const auto& st : states) {
      line += " " + st.name + " " + std::to_string(st.latency_us) + " us" +
              (st.disabled ? " (disabled)" : "");
      if (!st.disabled && st.latency_us >= s.deepest_us) {
        s.deepest_us = st.latency_us;
        s.deepest_name = st.name + " on cpu" + std::to_string(cpu);
      }
    }
    s.text += (s.text.empty() ? "" : "; ") + line;
  }
  return s;
}

std::string cstate_fix(int rt_cpu) {
  const std::string n = std::to_string(rt_cpu < 0 ? 0 : rt_cpu);
  return "intel_idle.max_cstate=1 processor.max_cstate=1 on the kernel command line (idle=poll: "
         "none at all, a hot core), or echo 1 > /sys/devices/system/cpu/cpu" +
         n +
         "/cpuidle/stateK/disable per deep state; keep rt.cpu_dma_latency_us = 0 and let "
         "the controller open /dev/cpu_dma_latency";
}

Check check_cstates(const IdleSummary& s, const HostProbes& p, const AuditTarget& t) {
  Check c = make("cstates", "idle states exit faster than the period allows");
  const long long warn_us = t.period_ns / 10'000;  // 10 % of the period
  const long long bad_us = t.period_ns / 2'000;    // half of it
  if (s.idle_poll) {
    c.found = "idle=poll on the kernel command line: no idle state is entered";
    c.verdict = Verdict::kOk;
    return c;
  }
  if (!s.any) {
    return unknown(std::move(c), cpu_path(t.rt_cpu < 0 ? 0 : t.rt_cpu, "/cpuidle/state*"),
                   cstate_fix(t.rt_cpu));
  }
  const bool qos = p.pm_qos_held && t.cpu_dma_latency_us >= 0 && t.cpu_dma_latency_us <= warn_us;
  c.found = s.text + "; deepest enabled: " +
            (s.deepest_name.empty() ? std::string("none") : s.deepest_name) + ", " +
            std::to_string(s.deepest_us) + " us (period " + us(t.period_ns) + ", ok up to " +
            std::to_string(warn_us) + " us)";
  if (s.deepest_us <= warn_us) {
    c.verdict = Verdict::kOk;
  } else if (qos) {
    c.found += "; the controller holds /dev/cpu_dma_latency at " +
               std::to_string(t.cpu_dma_latency_us) +
               " us while it runs, which keeps CPUs out "
               "of it";
    c.verdict = Verdict::kOk;
  } else {
    c.found += "; its exit latency adds to the RT task's wake-up latency";
    c.verdict = s.deepest_us >= bad_us ? Verdict::kBad : Verdict::kWarn;
    c.fix = cstate_fix(t.rt_cpu);
  }
  return c;
}

Check check_pm_qos(const IdleSummary& s, const HostProbes& p, const AuditTarget& t) {
  Check c = make("cpu_dma_latency", "the controller can hold /dev/cpu_dma_latency");
  const long long warn_us = t.period_ns / 10'000;
  const bool shallow = s.idle_poll || (s.any && s.deepest_us <= warn_us);
  if (t.cpu_dma_latency_us < 0) {
    c.found = "rt.cpu_dma_latency_us = -1: the controller leaves PM QoS alone";
  } else {
    c.found = p.pm_qos_note + " (the controller holds " + std::to_string(t.cpu_dma_latency_us) +
              " us while it runs)";
  }
  const bool held = t.cpu_dma_latency_us >= 0 && p.pm_qos_held;
  c.verdict = held || shallow ? Verdict::kOk : Verdict::kWarn;
  if (!held && shallow) {
    c.found +=
        "; not needed: no enabled idle state is deeper than " + std::to_string(warn_us) + " us";
  }
  if (c.verdict != Verdict::kOk) {
    c.fix = t.cpu_dma_latency_us < 0
                ? "rt.cpu_dma_latency_us = 0 in the config"
                : "run the controller as root (the unit does), or a udev rule giving its group "
                  "write access to /dev/cpu_dma_latency";
  }
  return c;
}

Check check_cpufreq(const HostFiles& f, const std::vector<int>& online) {
  Check c = make("cpufreq", "cpufreq governor performance");
  std::vector<int> perf;
  std::vector<int> other;
  std::set<std::string> governors;
  for (int cpu : online) {
    const auto g = read_trim(f, cpu_path(cpu, "/cpufreq/scaling_governor"));
    if (g) {
      (*g == "performance" ? perf : other).push_back(cpu);
      governors.insert(*g);
    }
  }
  std::string pstate;
  for (const char* drv : {"intel_pstate", "amd_pstate"}) {
    if (const auto st = read_trim(f, std::string(kCpuDir) + "/" + drv + "/status")) {
      pstate += std::string("; ") + drv + " status: " + *st;
    }
  }
  if (perf.empty() && other.empty()) {
    c = unknown(std::move(c),
                cpu_path(online.empty() ? 0 : online.front(), "/cpufreq/scaling_governor"));
    c.found += " (no cpufreq: the firmware sets the frequency)" + pstate;
    return c;
  }
  c.found =
      "governors " + join(governors) + "; performance on cpus " + cpu_list_string(perf) + pstate;
  c.verdict = other.empty() ? Verdict::kOk : Verdict::kWarn;
  if (!other.empty()) {
    c.found += "; cpus " + cpu_list_string(other) +
               " scale down: the RT step runs slower and "
               "frequency changes stall the core";
    c.fix =
        "cpupower frequency-set -g performance (or echo performance > "
        "/sys/devices/system/cpu/cpu*/cpufreq/scaling_governor); tuned realtime sets it and "
        "boots with intel_pstate=disable / amd_pstate=disable";
  }
  return c;
}

// --- Memory, time --------------------------------------------------------------------------

Check check_thp(const HostFiles& f) {
  Check c = make("thp", "transparent huge pages not always");
  const std::string path = "/sys/kernel/mm/transparent_hugepage/enabled";
  const auto s = read_trim(f, path);
  if (!s) {
    return unknown(std::move(c), path);
  }
  const auto b = s->find('[');
  const auto e = s->find(']');
  const std::string mode = b != std::string::npos && e > b ? s->substr(b + 1, e - b - 1) : *s;
  c.found = path + ": " + *s;
  c.verdict = mode == "never" || mode == "madvise" ? Verdict::kOk : Verdict::kWarn;
  if (c.verdict != Verdict::kOk) {
    c.found += ": khugepaged compacts memory behind every process (stalls of ms)";
    c.fix = "transparent_hugepage=never (or madvise) on the kernel command line, or echo never > " +
            path + "; tuned realtime sets never (via network-latency)";
  }
  return c;
}

Check check_swap(const HostFiles& f, const HostProbes& p) {
  Check c = make("swap", "no swap, or the controller's memory locked");
  const auto s = f.read("/proc/swaps");
  if (!s) {
    return unknown(std::move(c), "/proc/swaps");
  }
  std::istringstream in(*s);
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::string> devices;
  while (std::getline(in, line)) {
    std::istringstream l(line);
    std::string dev;
    if (l >> dev) {
      devices.push_back(dev);
    }
  }
  if (devices.empty()) {
    c.found = "/proc/swaps: no swap";
    c.verdict = Verdict::kOk;
    return c;
  }
  c.found = "swap on " + join(std::set<std::string>(devices.begin(), devices.end()));
  c.verdict = p.mlock_permitted ? Verdict::kOk : Verdict::kWarn;
  c.found += p.mlock_permitted
                 ? "; the controller mlockall()s, so its pages never swap out"
                 : "; mlockall is not permitted, so the controller's pages can swap out";
  if (!p.mlock_permitted) {
    c.fix = "permit mlockall (see mlockall), or swapoff -a and remove swap from /etc/fstab";
  }
  return c;
}

Check check_clocksource(const HostFiles& f) {
  Check c = make("clocksource", "clocksource tsc");
  const std::string path = "/sys/devices/system/clocksource/clocksource0/current_clocksource";
  const auto s = read_trim(f, path);
  if (!s) {
    return unknown(std::move(c), path);
  }
  c.found = "current_clocksource " + *s;
  c.verdict = *s == "tsc" ? Verdict::kOk : Verdict::kWarn;
  if (c.verdict != Verdict::kOk) {
    c.found += *s == "hpet" || *s == "acpi_pm"
                   ? ": every clock read is a slow I/O access (about 1 us), not a vDSO read"
                   : ": not the TSC";
    c.fix =
        "tsc=reliable (or clocksource=tsc) on the kernel command line if the TSC is invariant "
        "(tuned realtime sets tsc=reliable via network-latency); dmesg says why the TSC was "
        "dropped";
  }
  return c;
}

}  // namespace

std::string_view verdict_name(Verdict v) {
  switch (v) {
    case Verdict::kOk: return "ok";
    case Verdict::kWarn: return "warn";
    case Verdict::kBad: return "bad";
    case Verdict::kUnknown: return "unknown";
  }
  return "unknown";
}

std::vector<Check> audit_host(const HostFiles& files, const HostProbes& probes,
                              const AuditTarget& target) {
  const std::vector<int> online = online_cpus(files);
  const IdleSummary idle = summarise_idle(files, online, target.rt_cpu);
  std::vector<Check> out;
  out.push_back(check_preempt_rt(files, probes));
  out.push_back(check_fifo(probes));
  out.push_back(check_rtprio(files, target));
  out.push_back(check_mlock(probes));
  out.push_back(check_memlock(files));
  out.push_back(check_rt_cpu(online, target));
  out.push_back(check_isolation(files, online, target));
  out.push_back(check_smt(files, target));
  out.push_back(check_can_irqs(files, online, target));
  out.push_back(check_default_affinity(files, online, target));
  out.push_back(check_throttling(files));
  out.push_back(check_cstates(idle, probes, target));
  out.push_back(check_pm_qos(idle, probes, target));
  out.push_back(check_cpufreq(files, online));
  out.push_back(check_thp(files));
  out.push_back(check_swap(files, probes));
  out.push_back(check_clocksource(files));
  return out;
}

const std::vector<std::string_view>& check_ids() {
  static const std::vector<std::string_view> kIds{"preempt_rt",
                                                  "sched_fifo",
                                                  "rlimit_rtprio",
                                                  "mlockall",
                                                  "rlimit_memlock",
                                                  "rt_cpu",
                                                  "isolation",
                                                  "smt",
                                                  "can_irq_affinity",
                                                  "irq_default_affinity",
                                                  "rt_throttling",
                                                  "cstates",
                                                  "cpu_dma_latency",
                                                  "cpufreq",
                                                  "thp",
                                                  "swap",
                                                  "clocksource"};
  return kIds;
}

int exit_code(const std::vector<Check>& checks) {
  const auto any = [&checks](Verdict v) {
    return std::any_of(checks.begin(), checks.end(),
                       [v](const Check& c) { return c.verdict == v; });
  };
  if (any(Verdict::kBad)) {
    return 2;
  }
  return any(Verdict::kWarn) || any(Verdict::kUnknown) ? 3 : 0;
}

std::vector<int> parse_cpu_list(std::string_view s) {
  std::vector<int> out;
  std::string t(s);
  std::replace(t.begin(), t.end(), ',', ' ');
  std::istringstream in(t);
  std::string tok;
  while (in >> tok) {
    const auto dash = tok.find('-');
    const auto a = to_int(tok.substr(0, dash));
    const auto b = dash == std::string::npos ? a : to_int(tok.substr(dash + 1));
    if (!a || !b || *a < 0 || *b < *a || *b >= kMaxCpus) {
      continue;
    }
    for (long long i = *a; i <= *b; ++i) {
      out.push_back(static_cast<int>(i));
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

std::vector<int> parse_cpu_mask(std::string_view s) {
  std::string hex;
  for (char ch : s) {
    if (std::isxdigit(static_cast<unsigned char>(ch)) != 0) {
      hex += ch;
    }
  }
  std::vector<int> out;
  int bit = 0;
  for (auto it = hex.rbegin(); it != hex.rend() && bit < kMaxCpus; ++it, bit += 4) {
    unsigned v = 0;
    std::from_chars(&*it, &*it + 1, v, 16);
    for (int k = 0; k < 4; ++k) {
      if (((v >> static_cast<unsigned>(k)) & 1U) != 0) {
        out.push_back(bit + k);
      }
    }
  }
  return out;
}

std::optional<std::string> cmdline_value(std::string_view cmdline, std::string_view key) {
  std::istringstream in{std::string(cmdline)};
  std::string tok;
  std::optional<std::string> found;
  while (in >> tok) {
    if (tok == "--") {
      break;  // what follows goes to init
    }
    if (tok == key) {
      found = std::string();
    } else if (tok.size() > key.size() && tok.compare(0, key.size(), key) == 0 &&
               tok[key.size()] == '=') {
      found = tok.substr(key.size() + 1);  // the last one wins, as in the kernel
    }
  }
  return found;
}

std::optional<std::string> RealHostFiles::read(const std::string& path) const {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return std::nullopt;
  }
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) {
    return std::nullopt;
  }
  return s.str();
}

std::vector<std::string> RealHostFiles::list(const std::string& dir) const {
  std::vector<std::string> out;
  std::error_code ec;
  for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    out.push_back(it->path().filename().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace c3::rtcheck
