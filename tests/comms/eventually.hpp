// Waits for a condition the tests of the sources expect to become true: polled every 2 ms
// up to `ms` (a guard against a hang, never a speed check: the machine may be slow and busy).
#pragma once

#include <chrono>
#include <thread>

namespace c3::comms::test {

template <class Pred>
bool eventually(Pred p, int ms = 60'000) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
  while (std::chrono::steady_clock::now() < until) {
    if (p()) {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return p();
}

}  // namespace c3::comms::test
