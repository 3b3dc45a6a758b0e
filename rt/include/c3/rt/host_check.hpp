// What this host offers a real-time process: PREEMPT_RT kernel, SCHED_FIFO permission,
// mlockall, CPU count and isolation. Used at start-up to decide between the RT set-up and
// the documented normal-scheduling fallback, and by `c3-rtcheck` for deployment.
// RT safety: NOT RT-safe (reads /proc and /sys, spawns a probe thread). Call at start-up.
#pragma once

#include <array>
#include <cstdint>

namespace c3::rt {

struct HostCapabilities {
  bool preempt_rt_kernel = false;  // uname version contains PREEMPT_RT
  bool fifo_permitted = false;     // a thread could switch itself to SCHED_FIFO
  int fifo_max_priority = 0;       // sched_get_priority_max(SCHED_FIFO)
  bool mlock_permitted = false;    // mlockall(MCL_CURRENT | MCL_FUTURE) succeeded (then undone)
  int online_cpus = 0;
  std::array<char, 64> isolated_cpus{};  // /sys/devices/system/cpu/isolated, "" if none
  std::array<char, 128> kernel_release{};
  std::array<char, 256> kernel_version{};
};

HostCapabilities probe_host() noexcept;

}  // namespace c3::rt
