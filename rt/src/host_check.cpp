#include "c3/rt/host_check.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

namespace c3::rt {
namespace {

template <std::size_t N>
void copy_into(std::array<char, N>& dst, const char* src) noexcept {
  std::snprintf(dst.data(), N, "%s", src);
}

template <std::size_t N>
void read_first_line(const char* path, std::array<char, N>& dst) noexcept {
  dst[0] = '\0';
  std::FILE* f = std::fopen(path, "r");
  if (f == nullptr) {
    return;
  }
  if (std::fgets(dst.data(), static_cast<int>(N), f) != nullptr) {
    dst[std::strcspn(dst.data(), "\n")] = '\0';
  }
  std::fclose(f);
}

// Tries SCHED_FIFO on a throw-away thread so the caller's own policy is never changed.
void* fifo_probe(void* arg) {
  auto* ok = static_cast<bool*>(arg);
  sched_param sp{};
  sp.sched_priority = 1;
  *ok = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  return nullptr;
}

}  // namespace

HostCapabilities probe_host() noexcept {
  HostCapabilities caps{};
  utsname u{};
  if (uname(&u) == 0) {
    copy_into(caps.kernel_release, u.release);
    copy_into(caps.kernel_version, u.version);
    caps.preempt_rt_kernel = std::strstr(u.version, "PREEMPT_RT") != nullptr;
  }
  caps.fifo_max_priority = sched_get_priority_max(SCHED_FIFO);
  pthread_t t{};
  bool fifo_ok = false;
  if (pthread_create(&t, nullptr, fifo_probe, &fifo_ok) == 0) {
    pthread_join(t, nullptr);
  }
  caps.fifo_permitted = fifo_ok;
  if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    caps.mlock_permitted = true;
    munlockall();
  }
  caps.online_cpus = static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN));
  read_first_line("/sys/devices/system/cpu/isolated", caps.isolated_cpus);
  return caps;
}

}  // namespace c3::rt
