// POSIX shared-memory mailbox: two processes under a fast writer with checked frames (no
// torn read), the header/permission checks, stale and live writers, a writer that closes
// or dies, and frames with bad fields from the other process.
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "c3/comms/shm_mailbox.hpp"
#include "c3/test/alloc_guard.hpp"

#include "checked_frame.hpp"
#include "process.hpp"

namespace c3::comms {
namespace {

using test::Child;
using test::is_consistent;
using test::make_checked_frame;

std::string unique_name(const char* what) {
  static std::atomic<int> n{0};
  return "c3-test-" + std::to_string(getpid()) + "-" + what + "-" + std::to_string(n++);
}

// Creates a raw shared-memory object (not through the writer) of the given size and mode.
int make_raw(const std::string& name, off_t size, mode_t mode) {
  const std::string obj = "/" + name;
  shm_unlink(obj.c_str());
  const int fd = shm_open(obj.c_str(), O_RDWR | O_CREAT | O_EXCL, 0600);
  if (fd < 0) {
    return -1;
  }
  if (ftruncate(fd, size) != 0 || fchmod(fd, mode) != 0) {
    close(fd);
    return -1;
  }
  return fd;
}

TEST(ShmMailbox, TwoProcessesFastWriterNoTornRead) {
  const std::string name = unique_name("stream");
  Child w;
  ASSERT_TRUE(w.start({C3_SHM_WRITER, name, "stream", "1500"}));
  ASSERT_EQ(w.read_line(), "ready");
  ShmMailboxReader r;
  ASSERT_EQ(r.open(name.c_str()), ShmStatus::kOk);
  EXPECT_EQ(r.writer_pid(), w.pid());
  std::uint64_t last = 0;
  std::uint64_t reads = 0;
  std::uint64_t torn = 0;
  std::uint64_t backwards = 0;
  WaitStatus s = WaitStatus::kOk;
  std::uint64_t polls = 0;
  for (;;) {
    HandFrame f;
    // Alternately sleep on the shared futex and spin (timeout 0), so that some copies
    // overlap the writer's stores.
    const bool poll = (polls++ % 2) == 1;
    {
      c3::test::NoAllocGuard g;
      s = r.wait_next(last, poll ? 0 : 30'000'000'000, f);  // hang guard
    }
    if (s == WaitStatus::kTimeout && poll) {
      continue;
    }
    if (s != WaitStatus::kOk) {
      break;
    }
    ++reads;
    torn += is_consistent(f) ? 0 : 1;
    backwards += f.sequence <= last ? 1 : 0;
    last = f.sequence;
  }
  const std::string summary = w.read_line();
  EXPECT_EQ(w.wait(), 0);
  EXPECT_EQ(s, WaitStatus::kClosed);  // the writer closed the mailbox in order
  EXPECT_EQ(torn, 0U);
  EXPECT_EQ(backwards, 0U);
  EXPECT_EQ(r.rejected_frames(), 0U);
  EXPECT_GT(reads, 100U);
  // The writer's own count, e.g. "wrote 812345 frames in 1.500 s (541563 Hz)".
  unsigned long long written = 0;
  double secs = 0.0;
  double hz = 0.0;
  ASSERT_EQ(
      std::sscanf(summary.c_str(), "wrote %llu frames in %lf s (%lf Hz)", &written, &secs, &hz), 3)
      << summary;
  EXPECT_EQ(last, written);  // the reader ends on the very last frame
  std::printf("shm: writer %s; reader %llu reads (%.1f %% of writes), 0 torn\n", summary.c_str(),
              static_cast<unsigned long long>(reads),
              100.0 * static_cast<double>(reads) / static_cast<double>(written));
}

TEST(ShmMailbox, InProcessRoundTripAndModes) {
  const std::string name = unique_name("rt");
  ShmMailboxWriter w;
  ASSERT_EQ(w.create(name.c_str()), ShmStatus::kOk);
  struct stat st {};
  const int fd = shm_open(("/" + name).c_str(), O_RDONLY, 0);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(fstat(fd, &st), 0);
  close(fd);
  EXPECT_EQ(st.st_mode & 0777, 0600U);
  EXPECT_EQ(static_cast<std::size_t>(st.st_size), sizeof(ShmRegion));

  ShmMailboxReader r;
  ASSERT_EQ(r.open(("/" + name).c_str()), ShmStatus::kOk);  // a leading '/' is fine
  HandFrame f;
  EXPECT_EQ(r.wait_next(0, 0, f), WaitStatus::kTimeout);
  w.publish(make_checked_frame(7));
  {
    c3::test::NoAllocGuard g;
    ASSERT_EQ(r.wait_next(0, 0, f), WaitStatus::kOk);
  }
  EXPECT_EQ(f.sequence, 7U);
  EXPECT_TRUE(is_consistent(f));
  w.close();
  EXPECT_EQ(r.wait_next(7, 1'000'000, f), WaitStatus::kClosed);
  ShmMailboxReader r2;
  EXPECT_EQ(r2.open(name.c_str()), ShmStatus::kNotFound);  // unlinked on close
}

TEST(ShmMailbox, RefusesBadNames) {
  ShmMailboxWriter w;
  ShmMailboxReader r;
  for (const char* bad : {"", "/", "a/b", "..", "x y", "semi;colon"}) {
    EXPECT_EQ(w.create(bad), ShmStatus::kBadName) << bad;
    EXPECT_EQ(r.open(bad), ShmStatus::kBadName) << bad;
  }
  EXPECT_EQ(w.create(std::string(201, 'a').c_str()), ShmStatus::kBadName);
}

TEST(ShmMailbox, ReaderRefusesGroupOrWorldAccess) {
  const std::string name = unique_name("mode");
  ShmMailboxWriter w;
  ASSERT_EQ(w.create(name.c_str()), ShmStatus::kOk);
  const int fd = shm_open(("/" + name).c_str(), O_RDWR, 0);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(fchmod(fd, 0644), 0);
  close(fd);
  ShmMailboxReader r;
  EXPECT_EQ(r.open(name.c_str()), ShmStatus::kBadMode);
}

TEST(ShmMailbox, ReaderRefusesWrongSizeMagicVersionLayout) {
  ShmMailboxReader r;
  {
    const std::string name = unique_name("size");
    const int fd = make_raw(name, 100, 0600);
    ASSERT_GE(fd, 0);
    close(fd);
    EXPECT_EQ(r.open(name.c_str()), ShmStatus::kBadSize);
    shm_unlink(("/" + name).c_str());
  }
  {
    const std::string name = unique_name("magic");
    const int fd = make_raw(name, sizeof(ShmRegion), 0600);  // right size, all zeros
    ASSERT_GE(fd, 0);
    close(fd);
    EXPECT_EQ(r.open(name.c_str()), ShmStatus::kBadMagic);
    shm_unlink(("/" + name).c_str());
  }
  // A real mailbox whose header is then altered.
  auto altered = [&](void (*poke)(ShmHeader&)) {
    const std::string name = unique_name("hdr");
    ShmMailboxWriter w;
    EXPECT_EQ(w.create(name.c_str()), ShmStatus::kOk);
    const int fd = shm_open(("/" + name).c_str(), O_RDWR, 0);
    void* m = mmap(nullptr, sizeof(ShmRegion), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    close(fd);
    poke(static_cast<ShmRegion*>(m)->header);
    munmap(m, sizeof(ShmRegion));
    return r.open(name.c_str());
  };
  EXPECT_EQ(altered([](ShmHeader& h) { h.version = kShmVersion + 1; }), ShmStatus::kBadVersion);
  EXPECT_EQ(altered([](ShmHeader& h) { h.frame_bytes += 8; }), ShmStatus::kBadLayout);
  EXPECT_EQ(altered([](ShmHeader& h) { h.magic.store(1); }), ShmStatus::kBadMagic);
  // Closed by its writer but not unlinked yet (close() unlinks right after): old frames.
  EXPECT_EQ(altered([](ShmHeader& h) { h.writer_state.store(2); }), ShmStatus::kWriterGone);
  EXPECT_EQ(altered([](ShmHeader& h) { h.writer_pid.store(0); }), ShmStatus::kWriterGone);
}

TEST(ShmMailbox, MagicChangedUnderAReaderIsCorrupt) {
  const std::string name = unique_name("corrupt");
  ShmMailboxWriter w;
  ASSERT_EQ(w.create(name.c_str()), ShmStatus::kOk);
  ShmMailboxReader r;
  ASSERT_EQ(r.open(name.c_str()), ShmStatus::kOk);
  const int fd = shm_open(("/" + name).c_str(), O_RDWR, 0);
  void* m = mmap(nullptr, sizeof(ShmRegion), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  static_cast<ShmRegion*>(m)->header.magic.store(0);
  munmap(m, sizeof(ShmRegion));
  HandFrame f;
  EXPECT_EQ(r.wait_next(0, 0, f), WaitStatus::kCorrupt);
}

TEST(ShmMailbox, SecondWriterIsRefusedWhileTheFirstLives) {
  const std::string name = unique_name("inuse");
  ShmMailboxWriter a;
  ASSERT_EQ(a.create(name.c_str()), ShmStatus::kOk);
  ShmMailboxWriter b;
  EXPECT_EQ(b.create(name.c_str()), ShmStatus::kInUse);
}

TEST(ShmMailbox, DeadWriterIsNoticedAndItsRegionReplaced) {
  const std::string name = unique_name("crash");
  Child w;
  ASSERT_TRUE(w.start({C3_SHM_WRITER, name, "crash"}));
  ASSERT_EQ(w.read_line(), "ready");
  ShmMailboxReader r;
  ASSERT_EQ(r.open(name.c_str()), ShmStatus::kOk);
  HandFrame f;
  ASSERT_EQ(r.wait_next(0, 0, f), WaitStatus::kOk);
  EXPECT_EQ(w.wait(), 0);  // exited (and reaped) without closing the mailbox
  EXPECT_EQ(r.wait_next(f.sequence, 5'000'000, f), WaitStatus::kClosed);
  // The name is still there, but a reader takes no frames from a dead writer...
  ShmMailboxReader late;
  EXPECT_EQ(late.open(name.c_str()), ShmStatus::kWriterGone);
  // ...and a new writer takes it over.
  ShmMailboxWriter w2;
  EXPECT_EQ(w2.create(name.c_str()), ShmStatus::kOk);
}

TEST(ShmMailbox, FramesWithBadFieldsFromTheOtherProcessAreSkipped) {
  const std::string name = unique_name("nan");
  Child w;
  ASSERT_TRUE(w.start({C3_SHM_WRITER, name, "nan"}));
  ASSERT_EQ(w.read_line(), "ready");
  ShmMailboxReader r;
  ASSERT_EQ(r.open(name.c_str()), ShmStatus::kOk);
  HandFrame f;
  EXPECT_EQ(r.wait_next(0, 0, f), WaitStatus::kTimeout);  // seq 3 has a NaN: skipped
  EXPECT_EQ(r.rejected_frames(), 1U);
  EXPECT_EQ(r.last_rejection(), RejectReason::kNonFinite);
  // Waited for again (the caller still has no newer frame than 0), it is not counted again
  // (ADR 0110: a refused frame was counted at every 20 ms timeout until the next frame).
  EXPECT_EQ(r.wait_next(0, 0, f), WaitStatus::kTimeout);
  EXPECT_EQ(r.wait_next(0, 1'000'000, f), WaitStatus::kTimeout);
  EXPECT_EQ(r.rejected_frames(), 1U);
  ASSERT_TRUE(w.write_line("go"));
  ASSERT_EQ(r.wait_next(0, 5'000'000'000, f), WaitStatus::kOk);
  EXPECT_EQ(f.sequence, 4U);
  EXPECT_TRUE(is_consistent(f));
  w.close_stdin();
  EXPECT_EQ(w.wait(), 0);
}

}  // namespace
}  // namespace c3::comms
