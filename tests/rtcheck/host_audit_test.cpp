// c3-rtcheck's host audit on fake /sys and /proc trees: a host tuned with tuned's realtime
// profile (every check ok), a stock desktop with the RT kernel run as root (warnings), and
// each check's verdicts one file at a time (missing files: unknown).
#include "host_audit.hpp"

#include <algorithm>
#include <map>
#include <set>
#include <string>

#include <gtest/gtest.h>

namespace c3::rtcheck {
namespace {

class FakeFiles final : public HostFiles {
 public:
  std::map<std::string, std::string> files;

  [[nodiscard]] std::optional<std::string> read(const std::string& path) const override {
    const auto it = files.find(path);
    if (it == files.end()) {
      return std::nullopt;
    }
    return it->second;
  }
  [[nodiscard]] std::vector<std::string> list(const std::string& dir) const override {
    std::set<std::string> names;
    const std::string prefix = dir + "/";
    for (const auto& [path, text] : files) {
      if (path.compare(0, prefix.size(), prefix) == 0) {
        const std::string rest = path.substr(prefix.size());
        names.insert(rest.substr(0, rest.find('/')));
      }
    }
    return {names.begin(), names.end()};
  }
  void set(const std::string& path, const std::string& text) { files[path] = text; }
  void erase(const std::string& path) { files.erase(path); }
};

const std::string kCpu = "/sys/devices/system/cpu";
const std::string kLimitsHeader =
    "Limit                     Soft Limit           Hard Limit           Units     \n"
    "Max cpu time              unlimited            unlimited            seconds   \n";

std::string limits(const std::string& rtprio, const std::string& memlock) {
  return kLimitsHeader + "Max locked memory         " + memlock + "             " + memlock +
         "             bytes     \n" + "Max realtime priority     " + rtprio +
         "                    " + rtprio + "                    \n";
}

void idle_state(FakeFiles& f, int cpu, int k, const std::string& name, int latency_us,
                bool disabled = false) {
  const std::string d = kCpu + "/cpu" + std::to_string(cpu) + "/cpuidle/state" + std::to_string(k);
  f.set(d + "/name", name + "\n");
  f.set(d + "/latency", std::to_string(latency_us) + "\n");
  f.set(d + "/disable", disabled ? "1\n" : "0\n");
}

// intel_idle on a desktop part: POLL, C1, C1E, C3, C6, C8, C10.
void desktop_idle(FakeFiles& f, int cpu) {
  idle_state(f, cpu, 0, "POLL", 0);
  idle_state(f, cpu, 1, "C1", 1);
  idle_state(f, cpu, 2, "C1E", 2);
  idle_state(f, cpu, 3, "C3", 33);
  idle_state(f, cpu, 4, "C6", 133);
  idle_state(f, cpu, 5, "C8", 400);
  idle_state(f, cpu, 6, "C10", 890);
}

// 4 cores, no SMT, booted with tuned realtime (isolated_cores=1) and the toolchain/README.md
// command line; RT CPU 1; one PCIe CAN card.
FakeFiles tuned_realtime_host() {
  FakeFiles f;
  f.set("/sys/kernel/realtime", "1\n");
  f.set("/proc/self/limits", limits("99", "unlimited"));
  f.set("/proc/self/status", "Name:\tc3-rtcheck\nCapEff:\t0000000000000000\n");
  f.set(kCpu + "/online", "0-3\n");
  f.set("/proc/cmdline",
        "BOOT_IMAGE=/vmlinuz-6.1.0-21-rt-amd64 root=/dev/sda1 ro isolcpus=managed_irq,domain,1 "
        "nohz_full=1 rcu_nocbs=1 irqaffinity=0,2-3 intel_pstate=disable nosoftlockup "
        "skew_tick=1 tsc=reliable\n");
  f.set(kCpu + "/isolated", "1\n");
  f.set(kCpu + "/nohz_full", "1\n");
  f.set(kCpu + "/smt/control", "notsupported\n");
  for (int c = 0; c < 4; ++c) {
    f.set(kCpu + "/cpu" + std::to_string(c) + "/topology/thread_siblings_list",
          std::to_string(c) + "\n");
    f.set(kCpu + "/cpu" + std::to_string(c) + "/cpufreq/scaling_governor", "performance\n");
    desktop_idle(f, c);  // enabled, but held off by the controller's PM QoS request
  }
  f.set("/sys/class/net/can0/type", "280\n");
  f.set("/sys/class/net/eth0/type", "1\n");
  f.set("/sys/class/net/lo/type", "772\n");
  f.set("/proc/interrupts",
        "           CPU0       CPU1       CPU2       CPU3       \n"
        "  0:         35          0          0          0   IO-APIC   2-edge      timer\n"
        " 40:      91234          0          0          0   PCI-MSI 1048576-edge      can0\n"
        " 41:       5123          0          0          0   PCI-MSI 524288-edge      eth0\n"
        "NMI:          0          0          0          0   Non-maskable interrupts\n");
  f.set("/proc/irq/40/smp_affinity_list", "0\n");
  f.set("/proc/irq/41/smp_affinity_list", "0-3\n");
  f.set("/proc/irq/default_smp_affinity", "d\n");
  f.set("/proc/sys/kernel/sched_rt_runtime_us", "-1\n");
  f.set("/proc/sys/kernel/sched_rt_period_us", "1000000\n");
  f.set("/sys/kernel/mm/transparent_hugepage/enabled", "always madvise [never]\n");
  f.set("/proc/swaps", "Filename\t\t\t\tType\t\tSize\t\tUsed\t\tPriority\n");
  f.set("/sys/devices/system/clocksource/clocksource0/current_clocksource", "tsc\n");
  return f;
}

HostProbes rt_probes() {
  HostProbes p;
  p.uname_version = "#1 SMP PREEMPT_RT Debian 6.1.90-1 (2024-05-03)";
  p.fifo_permitted = true;
  p.mlock_permitted = true;
  p.pm_qos_held = true;
  p.pm_qos_note = "PM QoS: /dev/cpu_dma_latency held at 0 us";
  return p;
}

// A stock Debian 12 desktop (8 threads on 4 cores, intel_pstate powersave, THP always,
// swap, irqbalance spreading everything) with linux-image-rt-amd64 installed, the audit
// run as root: everything the controller needs works, and every tuning item warns.
FakeFiles debian_desktop() {
  FakeFiles f;
  f.set("/sys/kernel/realtime", "1\n");
  f.set("/proc/self/limits", limits("0", "8388608"));
  f.set("/proc/self/status", "Name:\tc3-rtcheck\nCapEff:\t000001ffffffffff\n");
  f.set(kCpu + "/online", "0-7\n");
  f.set("/proc/cmdline", "BOOT_IMAGE=/boot/vmlinuz-6.1.0-21-rt-amd64 root=UUID=ab ro quiet\n");
  f.set(kCpu + "/isolated", "\n");
  f.set(kCpu + "/nohz_full", "(null)\n");
  f.set(kCpu + "/smt/control", "on\n");
  f.set(kCpu + "/intel_pstate/status", "active\n");
  for (int c = 0; c < 8; ++c) {
    f.set(kCpu + "/cpu" + std::to_string(c) + "/topology/thread_siblings_list",
          std::to_string(c % 4) + "," + std::to_string(c % 4 + 4) + "\n");
    f.set(kCpu + "/cpu" + std::to_string(c) + "/cpufreq/scaling_governor", "powersave\n");
    desktop_idle(f, c);
  }
  f.set("/sys/class/net/can0/type", "280\n");
  f.set("/sys/class/net/enp3s0/type", "1\n");
  f.set("/proc/interrupts",
        "           CPU0       CPU1       CPU2       CPU3\n"
        " 42:        100        200        300        400   PCI-MSI 1048576-edge      can0\n");
  f.set("/proc/irq/42/smp_affinity_list", "0-7\n");
  f.set("/proc/irq/default_smp_affinity", "ff\n");
  f.set("/proc/sys/kernel/sched_rt_runtime_us", "950000\n");
  f.set("/proc/sys/kernel/sched_rt_period_us", "1000000\n");
  f.set("/sys/kernel/mm/transparent_hugepage/enabled", "[always] madvise never\n");
  f.set("/proc/swaps",
        "Filename\t\t\t\tType\t\tSize\t\tUsed\t\tPriority\n"
        "/dev/nvme0n1p3                          partition\t999420\t\t0\t\t-2\n");
  f.set("/sys/devices/system/clocksource/clocksource0/current_clocksource", "tsc\n");
  return f;
}

const Check& by_id(const std::vector<Check>& checks, std::string_view id) {
  const auto it =
      std::find_if(checks.begin(), checks.end(), [id](const Check& c) { return c.id == id; });
  EXPECT_NE(it, checks.end()) << id;
  return *it;
}

Verdict verdict_of(const FakeFiles& f, std::string_view id, const HostProbes& p = rt_probes(),
                   const AuditTarget& t = AuditTarget{}) {
  return by_id(audit_host(f, p, t), id).verdict;
}

std::string found_of(const FakeFiles& f, std::string_view id, const HostProbes& p = rt_probes(),
                     const AuditTarget& t = AuditTarget{}) {
  return by_id(audit_host(f, p, t), id).found;
}

// --- Whole hosts ---------------------------------------------------------------------------

TEST(HostAudit, TunedRealtimeHostIsAllOk) {
  const auto checks = audit_host(tuned_realtime_host(), rt_probes(), AuditTarget{});
  for (const auto& c : checks) {
    EXPECT_EQ(c.verdict, Verdict::kOk) << c.id << ": " << c.found;
    EXPECT_TRUE(c.fix.empty()) << c.id;
  }
  EXPECT_EQ(exit_code(checks), 0);
}

TEST(HostAudit, ChecksComeInTheDocumentedOrderWithTheirIds) {
  const auto checks = audit_host(tuned_realtime_host(), rt_probes(), AuditTarget{});
  ASSERT_EQ(checks.size(), check_ids().size());
  for (std::size_t i = 0; i < checks.size(); ++i) {
    EXPECT_EQ(checks[i].id, check_ids()[i]);
    EXPECT_FALSE(checks[i].title.empty());
    EXPECT_FALSE(checks[i].found.empty()) << checks[i].id;
  }
}

TEST(HostAudit, DebianDesktopWarns) {
  const auto checks = audit_host(debian_desktop(), rt_probes(), AuditTarget{});
  const std::map<std::string, Verdict> expected{{"preempt_rt", Verdict::kOk},
                                                {"sched_fifo", Verdict::kOk},
                                                {"rlimit_rtprio", Verdict::kOk},
                                                {"mlockall", Verdict::kOk},
                                                {"rlimit_memlock", Verdict::kOk},
                                                {"rt_cpu", Verdict::kOk},
                                                {"isolation", Verdict::kWarn},
                                                {"smt", Verdict::kWarn},
                                                {"can_irq_affinity", Verdict::kWarn},
                                                {"irq_default_affinity", Verdict::kWarn},
                                                {"rt_throttling", Verdict::kWarn},
                                                {"cstates", Verdict::kOk},
                                                {"cpu_dma_latency", Verdict::kOk},
                                                {"cpufreq", Verdict::kWarn},
                                                {"thp", Verdict::kWarn},
                                                {"swap", Verdict::kOk},
                                                {"clocksource", Verdict::kOk}};
  ASSERT_EQ(expected.size(), checks.size());
  for (const auto& c : checks) {
    EXPECT_EQ(c.verdict, expected.at(c.id)) << c.id << ": " << c.found;
    if (c.verdict == Verdict::kWarn || c.verdict == Verdict::kBad) {
      EXPECT_FALSE(c.fix.empty()) << c.id;
    }
  }
  EXPECT_EQ(exit_code(checks), 3);
}

TEST(HostAudit, DesktopUserWithoutPrivilegesIsBad) {
  FakeFiles f = debian_desktop();
  f.set("/proc/self/status", "CapEff:\t0000000000000000\n");
  HostProbes p = rt_probes();
  p.fifo_permitted = false;
  p.mlock_permitted = false;
  p.pm_qos_held = false;
  p.pm_qos_note = "PM QoS NOT held: /dev/cpu_dma_latency: Permission denied";
  const auto checks = audit_host(f, p, AuditTarget{});
  EXPECT_EQ(by_id(checks, "sched_fifo").verdict, Verdict::kBad);
  EXPECT_EQ(by_id(checks, "rlimit_rtprio").verdict, Verdict::kBad);
  EXPECT_EQ(by_id(checks, "mlockall").verdict, Verdict::kBad);
  EXPECT_EQ(by_id(checks, "rlimit_memlock").verdict, Verdict::kWarn);
  EXPECT_EQ(by_id(checks, "cstates").verdict, Verdict::kBad);  // C10 890 us, no PM QoS
  EXPECT_EQ(by_id(checks, "cpu_dma_latency").verdict, Verdict::kWarn);
  EXPECT_EQ(by_id(checks, "swap").verdict, Verdict::kWarn);
  EXPECT_EQ(exit_code(checks), 2);
}

TEST(HostAudit, NothingReadableIsUnknownNotACrash) {
  const FakeFiles empty;
  HostProbes p = rt_probes();
  p.uname_version.clear();
  const auto checks = audit_host(empty, p, AuditTarget{});
  ASSERT_EQ(checks.size(), check_ids().size());
  for (const auto& c : checks) {
    if (c.id == "preempt_rt" || c.id == "sched_fifo" || c.id == "mlockall" ||
        c.id == "cpu_dma_latency" || c.id == "smt" || c.id == "isolation" ||
        c.id == "irq_default_affinity" || c.id == "can_irq_affinity") {
      continue;  // probes, or judged from what the others say
    }
    EXPECT_EQ(c.verdict, Verdict::kUnknown) << c.id << ": " << c.found;
    EXPECT_NE(c.found.find("not there or not readable"), std::string::npos) << c.id;
  }
  EXPECT_EQ(by_id(checks, "preempt_rt").verdict, Verdict::kBad);
}

// --- One check at a time -------------------------------------------------------------------

TEST(HostAudit, PreemptRt) {
  FakeFiles f = tuned_realtime_host();
  HostProbes p = rt_probes();
  p.uname_version = "#1 SMP PREEMPT_DYNAMIC Debian 6.1.90-1";
  EXPECT_EQ(verdict_of(f, "preempt_rt", p), Verdict::kOk);  // /sys/kernel/realtime says 1
  f.erase("/sys/kernel/realtime");
  EXPECT_EQ(verdict_of(f, "preempt_rt", p), Verdict::kBad);
  EXPECT_EQ(verdict_of(f, "preempt_rt"), Verdict::kOk);  // uname -v says PREEMPT_RT
  f.set("/sys/kernel/realtime", "0\n");
  EXPECT_EQ(verdict_of(f, "preempt_rt", p), Verdict::kBad);
}

TEST(HostAudit, SchedFifoAndMlockall) {
  const FakeFiles f = tuned_realtime_host();
  HostProbes p = rt_probes();
  p.fifo_permitted = false;
  EXPECT_EQ(verdict_of(f, "sched_fifo", p), Verdict::kBad);
  p.mlock_permitted = false;
  EXPECT_EQ(verdict_of(f, "mlockall", p), Verdict::kBad);
  EXPECT_EQ(verdict_of(f, "mlockall"), Verdict::kOk);
}

TEST(HostAudit, RlimitRtprio) {
  FakeFiles f = tuned_realtime_host();
  f.set("/proc/self/limits", limits("50", "unlimited"));
  EXPECT_EQ(verdict_of(f, "rlimit_rtprio"), Verdict::kBad);  // 50 < 90
  AuditTarget t;
  t.rt_priority = 50;
  EXPECT_EQ(verdict_of(f, "rlimit_rtprio", rt_probes(), t), Verdict::kOk);
  f.set("/proc/self/status", "CapEff:\t0000000000800000\n");  // CAP_SYS_NICE alone
  EXPECT_EQ(verdict_of(f, "rlimit_rtprio"), Verdict::kOk);
  f.set("/proc/self/limits", limits("unlimited", "unlimited"));
  f.erase("/proc/self/status");
  EXPECT_EQ(verdict_of(f, "rlimit_rtprio"), Verdict::kOk);
  f.erase("/proc/self/limits");
  EXPECT_EQ(verdict_of(f, "rlimit_rtprio"), Verdict::kUnknown);
}

TEST(HostAudit, RlimitMemlock) {
  FakeFiles f = tuned_realtime_host();
  f.set("/proc/self/limits", limits("99", "8388608"));
  EXPECT_EQ(verdict_of(f, "rlimit_memlock"), Verdict::kWarn);
  f.set("/proc/self/status", "CapEff:\t0000000000004000\n");  // CAP_IPC_LOCK alone
  EXPECT_EQ(verdict_of(f, "rlimit_memlock"), Verdict::kOk);
  f.erase("/proc/self/limits");
  EXPECT_EQ(verdict_of(f, "rlimit_memlock"), Verdict::kUnknown);
}

TEST(HostAudit, RtCpu) {
  FakeFiles f = tuned_realtime_host();
  AuditTarget t;
  t.rt_cpu = 7;
  EXPECT_EQ(verdict_of(f, "rt_cpu", rt_probes(), t), Verdict::kBad);
  t.rt_cpu = -1;
  EXPECT_EQ(verdict_of(f, "rt_cpu", rt_probes(), t), Verdict::kWarn);
  t.rt_cpu = 3;
  EXPECT_EQ(verdict_of(f, "rt_cpu", rt_probes(), t), Verdict::kOk);
  // Without the online file, the cpuN directories count.
  f.erase(kCpu + "/online");
  t.rt_cpu = 2;
  EXPECT_EQ(verdict_of(f, "rt_cpu", rt_probes(), t), Verdict::kOk);
}

TEST(HostAudit, Isolation) {
  FakeFiles f = tuned_realtime_host();
  f.set("/proc/cmdline", "BOOT_IMAGE=/vmlinuz ro isolcpus=1\n");
  f.set(kCpu + "/nohz_full", "(null)\n");
  EXPECT_EQ(verdict_of(f, "isolation"), Verdict::kWarn);  // no rcu_nocbs or nohz_full
  f.set("/proc/cmdline", "BOOT_IMAGE=/vmlinuz ro isolcpus=1 rcu_nocbs=1\n");
  EXPECT_EQ(verdict_of(f, "isolation"), Verdict::kOk);
  f.set("/proc/cmdline", "BOOT_IMAGE=/vmlinuz ro nohz_full=2-3\n");
  f.set(kCpu + "/isolated", "2-3\n");
  EXPECT_EQ(verdict_of(f, "isolation"), Verdict::kWarn);  // cpu 1 is not among them
  AuditTarget t;
  t.rt_cpu = 2;
  EXPECT_EQ(verdict_of(f, "isolation", rt_probes(), t), Verdict::kOk);
  const std::string fix = by_id(audit_host(f, rt_probes(), AuditTarget{}), "isolation").fix;
  EXPECT_NE(fix.find("isolcpus=managed_irq,domain,1"), std::string::npos) << fix;
  EXPECT_NE(fix.find("isolated_cores=1"), std::string::npos) << fix;
  f.erase("/proc/cmdline");
  f.erase(kCpu + "/isolated");
  EXPECT_EQ(verdict_of(f, "isolation"), Verdict::kUnknown);
}

TEST(HostAudit, Smt) {
  FakeFiles f = tuned_realtime_host();
  f.set(kCpu + "/cpu1/topology/thread_siblings_list", "1,5\n");
  f.set(kCpu + "/smt/control", "on\n");
  EXPECT_EQ(verdict_of(f, "smt"), Verdict::kWarn);
  EXPECT_NE(by_id(audit_host(f, rt_probes(), AuditTarget{}), "smt").fix.find("cpu5/online"),
            std::string::npos);
  f.set(kCpu + "/cpu1/topology/thread_siblings_list", "1\n");
  EXPECT_EQ(verdict_of(f, "smt"), Verdict::kOk);
  f.erase(kCpu + "/cpu1/topology/thread_siblings_list");
  EXPECT_EQ(verdict_of(f, "smt"), Verdict::kUnknown);
}

TEST(HostAudit, CanIrqAffinity) {
  FakeFiles f = tuned_realtime_host();
  f.set("/proc/irq/40/smp_affinity_list", "0-3\n");
  EXPECT_EQ(verdict_of(f, "can_irq_affinity"), Verdict::kWarn);
  const auto c = by_id(audit_host(f, rt_probes(), AuditTarget{}), "can_irq_affinity");
  EXPECT_NE(c.fix.find("echo 0,2-3 > /proc/irq/40/smp_affinity_list"), std::string::npos) << c.fix;
  // An interface that is CAN only by its type (280), on a shared line.
  f.set("/sys/class/net/pcan_a/type", "280\n");
  f.set("/proc/interrupts", " 17:  1 0 0 0  IO-APIC 17-fasteoi   ehci_hcd:usb1, pcan_a\n");
  f.set("/proc/irq/17/smp_affinity_list", "2\n");
  EXPECT_EQ(verdict_of(f, "can_irq_affinity"), Verdict::kOk);
  EXPECT_NE(found_of(f, "can_irq_affinity").find("IRQ 17 -> 2"), std::string::npos);
  // A virtual or USB CAN interface has no IRQ of its own.
  f.set("/proc/interrupts", " 41:  1 0 0 0  PCI-MSI 524288-edge  eth0\n");
  EXPECT_EQ(verdict_of(f, "can_irq_affinity"), Verdict::kUnknown);
  f.erase("/proc/interrupts");
  EXPECT_EQ(verdict_of(f, "can_irq_affinity"), Verdict::kUnknown);
}

TEST(HostAudit, IrqDefaultAffinity) {
  FakeFiles f = tuned_realtime_host();
  f.set("/proc/irq/default_smp_affinity", "f\n");
  EXPECT_EQ(verdict_of(f, "irq_default_affinity"), Verdict::kWarn);
  f.set("/proc/irq/default_smp_affinity", "00000000,0000000d\n");
  EXPECT_EQ(verdict_of(f, "irq_default_affinity"), Verdict::kOk);
  f.erase("/proc/irq/default_smp_affinity");
  EXPECT_EQ(verdict_of(f, "irq_default_affinity"), Verdict::kUnknown);
}

TEST(HostAudit, RtThrottling) {
  FakeFiles f = tuned_realtime_host();
  f.set("/proc/sys/kernel/sched_rt_runtime_us", "950000\n");
  EXPECT_EQ(verdict_of(f, "rt_throttling"), Verdict::kWarn);
  EXPECT_NE(found_of(f, "rt_throttling").find("stopped for 50000 us"), std::string::npos);
  f.set("/proc/sys/kernel/sched_rt_runtime_us", "1000000\n");
  EXPECT_EQ(verdict_of(f, "rt_throttling"), Verdict::kOk);
  f.erase("/proc/sys/kernel/sched_rt_period_us");
  EXPECT_EQ(verdict_of(f, "rt_throttling"), Verdict::kUnknown);
}

TEST(HostAudit, CStates) {
  FakeFiles f = tuned_realtime_host();
  HostProbes no_qos = rt_probes();
  no_qos.pm_qos_held = false;
  EXPECT_EQ(verdict_of(f, "cstates"), Verdict::kOk);           // held off by PM QoS
  EXPECT_EQ(verdict_of(f, "cstates", no_qos), Verdict::kBad);  // C10: 890 us
  AuditTarget off;
  off.cpu_dma_latency_us = -1;
  EXPECT_EQ(verdict_of(f, "cstates", rt_probes(), off), Verdict::kBad);
  for (int k = 4; k <= 6; ++k) {  // C6, C8, C10 disabled: C3 (33 us) is the deepest
    f.set(kCpu + "/cpu1/cpuidle/state" + std::to_string(k) + "/disable", "1\n");
  }
  EXPECT_EQ(verdict_of(f, "cstates", no_qos), Verdict::kWarn);
  f.set(kCpu + "/cpu1/cpuidle/state3/disable", "1\n");
  EXPECT_EQ(verdict_of(f, "cstates", no_qos), Verdict::kOk);  // C1E, 2 us
  // Other CPUs' states do not matter for a pinned RT task.
  EXPECT_NE(found_of(f, "cstates", no_qos).find("C1E on cpu1, 2 us"), std::string::npos);
  FakeFiles none = tuned_realtime_host();
  for (int c = 0; c < 4; ++c) {
    for (int k = 0; k <= 6; ++k) {
      const std::string d =
          kCpu + "/cpu" + std::to_string(c) + "/cpuidle/state" + std::to_string(k);
      none.erase(d + "/name");
      none.erase(d + "/latency");
      none.erase(d + "/disable");
    }
  }
  EXPECT_EQ(verdict_of(none, "cstates", no_qos), Verdict::kUnknown);
  none.set("/proc/cmdline", "ro idle=poll\n");
  EXPECT_EQ(verdict_of(none, "cstates", no_qos), Verdict::kOk);
}

TEST(HostAudit, CpuDmaLatency) {
  FakeFiles f = tuned_realtime_host();
  HostProbes no_qos = rt_probes();
  no_qos.pm_qos_held = false;
  no_qos.pm_qos_note = "PM QoS NOT held: /dev/cpu_dma_latency: Permission denied";
  EXPECT_EQ(verdict_of(f, "cpu_dma_latency"), Verdict::kOk);
  EXPECT_EQ(verdict_of(f, "cpu_dma_latency", no_qos), Verdict::kWarn);
  EXPECT_NE(found_of(f, "cpu_dma_latency", no_qos).find("Permission denied"), std::string::npos);
  AuditTarget off;
  off.cpu_dma_latency_us = -1;
  EXPECT_EQ(verdict_of(f, "cpu_dma_latency", rt_probes(), off), Verdict::kWarn);
  for (int k = 3; k <= 6; ++k) {  // only POLL, C1, C1E left on the RT CPU: not needed
    f.set(kCpu + "/cpu1/cpuidle/state" + std::to_string(k) + "/disable", "1\n");
  }
  EXPECT_EQ(verdict_of(f, "cpu_dma_latency", no_qos), Verdict::kOk);
}

TEST(HostAudit, Cpufreq) {
  FakeFiles f = tuned_realtime_host();
  f.set(kCpu + "/cpu2/cpufreq/scaling_governor", "schedutil\n");
  f.set(kCpu + "/amd_pstate/status", "passive\n");
  EXPECT_EQ(verdict_of(f, "cpufreq"), Verdict::kWarn);
  const std::string found = found_of(f, "cpufreq");
  EXPECT_NE(found.find("amd_pstate status: passive"), std::string::npos) << found;
  EXPECT_NE(found.find("cpus 2 scale down"), std::string::npos) << found;
  for (int c = 0; c < 4; ++c) {
    f.erase(kCpu + "/cpu" + std::to_string(c) + "/cpufreq/scaling_governor");
  }
  EXPECT_EQ(verdict_of(f, "cpufreq"), Verdict::kUnknown);
}

TEST(HostAudit, TransparentHugepages) {
  FakeFiles f = tuned_realtime_host();
  const std::string p = "/sys/kernel/mm/transparent_hugepage/enabled";
  f.set(p, "[always] madvise never\n");
  EXPECT_EQ(verdict_of(f, "thp"), Verdict::kWarn);
  f.set(p, "always [madvise] never\n");
  EXPECT_EQ(verdict_of(f, "thp"), Verdict::kOk);
  f.erase(p);
  EXPECT_EQ(verdict_of(f, "thp"), Verdict::kUnknown);
}

TEST(HostAudit, Swap) {
  FakeFiles f = tuned_realtime_host();
  f.set("/proc/swaps", "Filename\tType\tSize\tUsed\tPriority\n/swapfile  file  2097148  0  -2\n");
  EXPECT_EQ(verdict_of(f, "swap"), Verdict::kOk);
  EXPECT_NE(found_of(f, "swap").find("mlockall"), std::string::npos);
  HostProbes p = rt_probes();
  p.mlock_permitted = false;
  EXPECT_EQ(verdict_of(f, "swap", p), Verdict::kWarn);
  f.erase("/proc/swaps");
  EXPECT_EQ(verdict_of(f, "swap"), Verdict::kUnknown);
}

TEST(HostAudit, Clocksource) {
  FakeFiles f = tuned_realtime_host();
  const std::string p = "/sys/devices/system/clocksource/clocksource0/current_clocksource";
  f.set(p, "hpet\n");
  EXPECT_EQ(verdict_of(f, "clocksource"), Verdict::kWarn);
  f.set(p, "acpi_pm\n");
  EXPECT_EQ(verdict_of(f, "clocksource"), Verdict::kWarn);
  f.erase(p);
  EXPECT_EQ(verdict_of(f, "clocksource"), Verdict::kUnknown);
}

TEST(HostAudit, ExitCodes) {
  std::vector<Check> checks(3);
  for (auto& c : checks) {
    c.verdict = Verdict::kOk;
  }
  EXPECT_EQ(exit_code(checks), 0);
  checks[1].verdict = Verdict::kUnknown;
  EXPECT_EQ(exit_code(checks), 3);
  checks[0].verdict = Verdict::kWarn;
  EXPECT_EQ(exit_code(checks), 3);
  checks[2].verdict = Verdict::kBad;
  EXPECT_EQ(exit_code(checks), 2);
  EXPECT_EQ(verdict_name(Verdict::kUnknown), "unknown");
}

// --- Parsers -------------------------------------------------------------------------------

TEST(HostAuditParse, CpuList) {
  EXPECT_EQ(parse_cpu_list("0-3,5,7\n"), (std::vector<int>{0, 1, 2, 3, 5, 7}));
  EXPECT_EQ(parse_cpu_list("managed_irq,domain,2-3"), (std::vector<int>{2, 3}));
  EXPECT_TRUE(parse_cpu_list("(null)").empty());
  EXPECT_TRUE(parse_cpu_list("").empty());
  EXPECT_TRUE(parse_cpu_list("5-2,99999").empty());
}

TEST(HostAuditParse, CpuMask) {
  EXPECT_EQ(parse_cpu_mask("3\n"), (std::vector<int>{0, 1}));
  EXPECT_EQ(parse_cpu_mask("d"), (std::vector<int>{0, 2, 3}));
  EXPECT_EQ(parse_cpu_mask("00000001,00000000"), (std::vector<int>{32}));
  EXPECT_TRUE(parse_cpu_mask("0").empty());
}

TEST(HostAuditParse, CmdlineValue) {
  const std::string cl = "ro isolcpus=1 quiet idle=poll nohz_full=1 isolcpus=2 -- isolcpus=3";
  EXPECT_EQ(cmdline_value(cl, "isolcpus"), std::optional<std::string>("2"));  // last wins
  EXPECT_EQ(cmdline_value(cl, "quiet"), std::optional<std::string>(""));
  EXPECT_EQ(cmdline_value(cl, "idle"), std::optional<std::string>("poll"));
  EXPECT_FALSE(cmdline_value(cl, "rcu_nocbs").has_value());
  EXPECT_FALSE(cmdline_value(cl, "nohz").has_value());
}

}  // namespace
}  // namespace c3::rtcheck
