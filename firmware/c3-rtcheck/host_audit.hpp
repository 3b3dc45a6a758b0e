// The host audit of c3-rtcheck (ADR 0113, docs/realtime.md "Host audit: c3-rtcheck"): what
// on this PC spoils the latency of the 100 us RT task, one check at a time, each with what
// it found, a verdict and the fix.
//
// The judging is pure: every file it reads comes through HostFiles (RealHostFiles reads
// /sys and /proc; tests give a map of paths to contents), and what only a system call can
// tell (SCHED_FIFO, mlockall, /dev/cpu_dma_latency, uname) comes in as HostProbes.
//
// Host code (not RT): allocates, may throw std::bad_alloc. Run by c3-rtcheck only.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "c3/core/config.hpp"

namespace c3::rtcheck {

// Reads what the audit looks at. Paths are absolute (/sys/..., /proc/...).
class HostFiles {
 public:
  HostFiles() = default;
  HostFiles(const HostFiles&) = default;
  HostFiles& operator=(const HostFiles&) = default;
  HostFiles(HostFiles&&) = default;
  HostFiles& operator=(HostFiles&&) = default;
  virtual ~HostFiles() = default;
  // The whole file; nothing when it is not there or not readable.
  [[nodiscard]] virtual std::optional<std::string> read(const std::string& path) const = 0;
  // The names in directory `dir` (no "." or ".."), sorted; empty when it is not there.
  [[nodiscard]] virtual std::vector<std::string> list(const std::string& dir) const = 0;
};

// The real /sys and /proc (no-follow is not needed: these are the kernel's own files).
class RealHostFiles final : public HostFiles {
 public:
  [[nodiscard]] std::optional<std::string> read(const std::string& path) const override;
  [[nodiscard]] std::vector<std::string> list(const std::string& dir) const override;
};

// What only a system call can tell.
struct HostProbes {
  std::string uname_version;     // uname -v
  bool fifo_permitted = false;   // a thread could switch itself to SCHED_FIFO (priority 1)
  bool mlock_permitted = false;  // mlockall(MCL_CURRENT | MCL_FUTURE) succeeded (undone)
  bool pm_qos_held = false;      // /dev/cpu_dma_latency opened and written (then closed)
  std::string pm_qos_note;       // hold_cpu_dma_latency()'s note
};

// What the controller will ask of the host: the RT task's CPU, priority and period, and the
// PM QoS value it holds (teleop config rt.cpu, rt.priority, rt.period_ms,
// rt.cpu_dma_latency_us; defaults: c3/core/config.hpp and ExecutiveConfig).
struct AuditTarget {
  int rt_cpu = cfg::kRtTask.cpu;  // -1: no pinning
  int rt_priority = cfg::kRtTask.priority;
  std::int64_t period_ns = cfg::kRtPeriodNs;
  int cpu_dma_latency_us = 0;  // -1: the controller leaves PM QoS alone
};

// kOk: nothing to do. kWarn: latency suffers or a safeguard is missing; the period may
// still hold. kBad: the 100 us period is unsafe (unbounded latency, or the controller
// falls back to normal scheduling). kUnknown: the file is not there or not readable.
enum class Verdict : std::uint8_t { kOk, kWarn, kBad, kUnknown };

std::string_view verdict_name(Verdict v);

struct Check {
  std::string id;     // stable, for --json: "preempt_rt", "cstates", ...
  std::string title;  // one line for people
  std::string found;  // what was read, with the values
  Verdict verdict = Verdict::kUnknown;
  std::string fix;  // kernel command line, sysfs write, tuned realtime; "" when ok
};

// Every check, in report order. Never throws on odd file contents: what it cannot parse
// it reports as unknown.
std::vector<Check> audit_host(const HostFiles& files, const HostProbes& probes,
                              const AuditTarget& target);

// The ids audit_host() returns, in order.
const std::vector<std::string_view>& check_ids();

// 0: every check ok. 2: a check is bad (the period is unsafe). 3: otherwise (a warning or
// an unknown). 1 is c3-rtcheck's bad-arguments code.
int exit_code(const std::vector<Check>& checks);

// --- Parsing helpers (exposed for the tests) ---------------------------------------------
// "0-3,5,7" -> {0,1,2,3,5,7}; skips tokens that are not numbers or ranges (isolcpus flags
// such as "managed_irq,domain"). At most 4096 CPUs.
std::vector<int> parse_cpu_list(std::string_view s);
// A hex mask as in /proc/irq/default_smp_affinity ("ff,ffffffff") -> the CPUs it sets.
std::vector<int> parse_cpu_mask(std::string_view s);
// The value of `key=` on a kernel command line ("" when absent; "" too for a bare key).
std::optional<std::string> cmdline_value(std::string_view cmdline, std::string_view key);

}  // namespace c3::rtcheck
