// Writer process for test_comms_shm: creates a shared-memory mailbox and publishes frames
// whose fields are checkable (checked_frame.hpp).
//   comms_shm_writer NAME stream MS   publish as fast as possible for MS ms, then close;
//                                     prints "ready" first and "wrote N frames in S s (R Hz)"
//   comms_shm_writer NAME crash       publish one frame, print "ready", exit without close
//   comms_shm_writer NAME nan         publish a frame with a NaN position, then a good one,
//                                     print "ready", wait for stdin to close, close
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "c3/comms/shm_mailbox.hpp"

#include "checked_frame.hpp"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: comms_shm_writer NAME stream MS | crash | nan\n");
    return 2;
  }
  c3::comms::ShmMailboxWriter w;
  const c3::comms::ShmStatus st = w.create(argv[1]);
  if (st != c3::comms::ShmStatus::kOk) {
    std::fprintf(stderr, "create: %s\n", c3::comms::to_string(st));
    return 1;
  }
  const char* mode = argv[2];
  if (std::strcmp(mode, "stream") == 0 && argc >= 4) {
    const long ms = std::strtol(argv[3], nullptr, 10);
    w.publish(c3::comms::test::make_checked_frame(1));
    std::printf("ready\n");
    std::fflush(stdout);
    const auto t0 = std::chrono::steady_clock::now();
    const auto until = t0 + std::chrono::milliseconds(ms);
    std::uint64_t s = 1;
    while (std::chrono::steady_clock::now() < until) {
      w.publish(c3::comms::test::make_checked_frame(++s));
    }
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("wrote %llu frames in %.3f s (%.0f Hz)\n", static_cast<unsigned long long>(s), secs,
                static_cast<double>(s) / secs);
    std::fflush(stdout);
    w.close();
    return 0;
  }
  if (std::strcmp(mode, "crash") == 0) {
    w.publish(c3::comms::test::make_checked_frame(1));
    std::printf("ready\n");
    std::fflush(stdout);
    _exit(0);  // no close(): the reader must notice the dead writer by itself
  }
  if (std::strcmp(mode, "nan") == 0) {
    c3::comms::HandFrame bad = c3::comms::test::make_checked_frame(3);
    bad.hands[0].present = true;
    bad.hands[0].palm_position_mm[0] = std::numeric_limits<double>::quiet_NaN();
    w.publish(bad);
    std::printf("ready\n");
    std::fflush(stdout);
    char buf[16];
    (void)!std::fgets(buf, sizeof(buf), stdin);  // the test says "go"
    w.publish(c3::comms::test::make_checked_frame(4));
    while (std::fgets(buf, sizeof(buf), stdin) != nullptr) {
    }
    w.close();
    return 0;
  }
  std::fprintf(stderr, "unknown mode %s\n", mode);
  return 2;
}
