// Writer process for test_comms_shm: creates a shared-memory mailbox and publishes frames
// whose fields are checkable (checked_frame.hpp).
//   comms_shm_writer NAME stream MS   publish as fast as possible for MS ms, then close;
//                                     prints "ready" first and "wrote N frames in S s (R Hz)"
//   comms_shm_writer NAME crash       publish one frame, print "ready", exit without close
//   comms_shm_writer NAME nan         publish a frame with a NaN position, then a good one,
//                                     print "ready", wait for stdin to close, close
//   comms_shm_writer NAME script      print "ready", then publish one frame per stdin line
//                                     "TS ID X" (source stamp us, frame id, right palm x mm;
//                                     "nan" allowed), host time now; close at EOF
#include <time.h>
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
  if (std::strcmp(mode, "script") == 0) {
    std::printf("ready\n");
    std::fflush(stdout);
    char line[256];
    std::uint64_t seq = 0;
    while (std::fgets(line, sizeof(line), stdin) != nullptr) {
      long long ts = 0;
      long long id = 0;
      double x = 0.0;
      if (std::sscanf(line, "%lld %lld %lf", &ts, &id, &x) != 3) {
        continue;
      }
      timespec now{};
      clock_gettime(CLOCK_MONOTONIC, &now);
      c3::comms::HandFrame f;
      f.sequence = ++seq;
      f.timestamp_ns = static_cast<std::int64_t>(now.tv_sec) * 1'000'000'000 + now.tv_nsec;
      f.source_timestamp_us = ts;
      f.source_frame_id = id;
      c3::comms::HandSample& h = f.hands[1];
      h.present = true;
      h.tracking_id = 7;
      h.palm_position_mm = {x, 200.0, 0.0};
      h.palm_normal = {0.0, -1.0, 0.0};
      h.direction = {0.0, 0.0, -1.0};
      h.confidence = 1.0F;
      h.extended_fingers = 5;
      w.publish(f);
    }
    w.close();
    return 0;
  }
  std::fprintf(stderr, "unknown mode %s\n", mode);
  return 2;
}
