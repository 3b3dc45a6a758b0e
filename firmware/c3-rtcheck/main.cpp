// c3-rtcheck: what this host offers the controller, and the task table it will use.
// Prints a report; exit code 0 when the host can run the RT set-up (SCHED_FIFO and
// mlockall permitted), 2 when the controller would fall back to normal scheduling.
#include <cstdio>
#include <cstring>

#include "c3/core/config.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/host_check.hpp"

namespace {

const char* yes_no(bool b) {
  return b ? "yes" : "no";
}

}  // namespace

int main(int argc, char** argv) {
  bool json = argc > 1 && std::strcmp(argv[1], "--json") == 0;
  if (argc > 1 && !json) {
    std::fprintf(stderr, "usage: c3-rtcheck [--json]\n");
    return 1;
  }
  const c3::rt::HostCapabilities caps = c3::rt::probe_host();
  const bool rt_ok = caps.fifo_permitted && caps.mlock_permitted;
  namespace cfg = c3::cfg;
  namespace kin = c3::kin;
  namespace hal = c3::hal;

  if (json) {
    std::printf(
        "{\"kernel_release\":\"%s\",\"preempt_rt\":%s,\"fifo_permitted\":%s,"
        "\"fifo_max_priority\":%d,\"mlock_permitted\":%s,\"online_cpus\":%d,"
        "\"isolated_cpus\":\"%s\",\"rt_setup_possible\":%s,\"rt_period_ns\":%lld,"
        "\"bus_exchange_ticks\":%d,\"tasks\":[",
        caps.kernel_release.data(), caps.preempt_rt_kernel ? "true" : "false",
        caps.fifo_permitted ? "true" : "false", caps.fifo_max_priority,
        caps.mlock_permitted ? "true" : "false", caps.online_cpus, caps.isolated_cpus.data(),
        rt_ok ? "true" : "false", static_cast<long long>(cfg::kRtPeriodNs), hal::kBusExchangeTicks);
    for (std::size_t i = 0; i < cfg::kTaskTable.size(); ++i) {
      const auto& t = cfg::kTaskTable[i];
      std::printf(
          "%s{\"name\":\"%.*s\",\"sched\":\"%s\",\"priority\":%d,\"cpu\":%d,"
          "\"stack_bytes\":%zu}",
          i == 0 ? "" : ",", static_cast<int>(t.name.size()), t.name.data(),
          t.sched == cfg::Sched::kFifo ? "fifo" : "other", t.priority, t.cpu, t.stack_bytes);
    }
    std::printf("]}\n");
    return rt_ok ? 0 : 2;
  }

  std::printf("c3-rtcheck: host capabilities for the C3 controller\n");
  std::printf("  kernel            %s\n", caps.kernel_release.data());
  std::printf("  PREEMPT_RT        %s\n", yes_no(caps.preempt_rt_kernel));
  std::printf("  SCHED_FIFO        %s (max priority %d)\n", yes_no(caps.fifo_permitted),
              caps.fifo_max_priority);
  std::printf("  mlockall          %s\n", yes_no(caps.mlock_permitted));
  std::printf("  online CPUs       %d, isolated: '%s'\n", caps.online_cpus,
              caps.isolated_cpus.data());
  std::printf("configuration (rt/core/include/c3/core/config.hpp)\n");
  std::printf("  arms x joints     %zu x %zu\n", kin::kArms, kin::kJointsPerArm);
  std::printf("  RT period         %lld ns; bus exchange every %d ticks\n",
              static_cast<long long>(cfg::kRtPeriodNs), hal::kBusExchangeTicks);
  std::printf("  %-10s %-6s %4s %4s %10s\n", "task", "sched", "prio", "cpu", "stack");
  for (const auto& t : cfg::kTaskTable) {
    std::printf("  %-10.*s %-6s %4d %4d %10zu\n", static_cast<int>(t.name.size()), t.name.data(),
                t.sched == cfg::Sched::kFifo ? "fifo" : "other", t.priority, t.cpu, t.stack_bytes);
  }
  if (!rt_ok) {
    std::printf(
        "verdict: RT set-up NOT possible here; the controller would run with normal "
        "scheduling and say so.\n");
  } else if (!caps.preempt_rt_kernel) {
    std::printf(
        "verdict: RT set-up possible, but the kernel is not PREEMPT_RT: latency is not "
        "bounded.\n");
  } else {
    std::printf("verdict: RT set-up possible on a PREEMPT_RT kernel.\n");
  }
  return rt_ok ? 0 : 2;
}
