// Control probe: compiles cleanly under the RT flags, so a failing probe fails because of
// its own offending line and not because of the probe set-up.
#include <array>

int c3_probe_clean(int x) {
  std::array<int, 4> a{1, 2, 3, 4};
  return a[static_cast<unsigned>(x) % 4U];
}
