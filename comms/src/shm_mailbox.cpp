#include "c3/comms/shm_mailbox.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <new>

namespace c3::comms {

namespace {

constexpr std::uint32_t kWriterOpen = 1;
constexpr std::uint32_t kWriterClosed = 2;

bool pid_alive(std::int32_t pid) noexcept {
  if (pid <= 0) {
    return false;
  }
  return kill(pid, 0) == 0 || errno != ESRCH;
}

// Checks an open region descriptor: regular file, our uid, mode 0600, exact size.
ShmStatus check_fd(int fd, int& err) noexcept {
  struct stat st {};
  if (fstat(fd, &st) != 0) {
    err = errno;
    return ShmStatus::kOpenFailed;
  }
  if (!S_ISREG(st.st_mode)) {
    return ShmStatus::kNotRegular;
  }
  if (st.st_uid != geteuid()) {
    return ShmStatus::kBadOwner;
  }
  if ((st.st_mode & 0077) != 0) {
    return ShmStatus::kBadMode;
  }
  if (st.st_size != static_cast<off_t>(sizeof(ShmRegion))) {
    return ShmStatus::kBadSize;
  }
  return ShmStatus::kOk;
}

ShmStatus check_header(const ShmHeader& h) noexcept {
  if (h.magic.load(std::memory_order_acquire) != kShmMagic) {
    return ShmStatus::kBadMagic;
  }
  if (h.version != kShmVersion) {
    return ShmStatus::kBadVersion;
  }
  if (h.header_bytes != sizeof(ShmHeader) || h.frame_bytes != sizeof(HandFrame) ||
      h.slot_bytes != sizeof(SeqlockSlot) || h.total_bytes != sizeof(ShmRegion)) {
    return ShmStatus::kBadLayout;
  }
  return ShmStatus::kOk;
}

}  // namespace

const char* to_string(ShmStatus s) noexcept {
  switch (s) {
    case ShmStatus::kOk: return "ok";
    case ShmStatus::kBadName: return "bad name (1..200 chars of A-Z a-z 0-9 . _ -)";
    case ShmStatus::kNotFound: return "no such shared-memory mailbox";
    case ShmStatus::kInUse: return "a live writer holds this mailbox";
    case ShmStatus::kOpenFailed: return "shm_open failed";
    case ShmStatus::kNotRegular: return "not a regular shared-memory object";
    case ShmStatus::kBadOwner: return "owned by another user";
    case ShmStatus::kBadMode: return "group/other permission bits set (must be 0600)";
    case ShmStatus::kBadSize: return "size differs from this build's mailbox";
    case ShmStatus::kMapFailed: return "ftruncate/mmap failed";
    case ShmStatus::kBadMagic: return "bad magic (not a C3 hand mailbox, or not initialised)";
    case ShmStatus::kBadVersion: return "layout version differs from this build's";
    case ShmStatus::kBadLayout: return "header sizes differ from this build's";
    case ShmStatus::kNotOpen: return "not open";
    case ShmStatus::kWriterGone: return "its writer closed it or exited";
  }
  return "unknown";
}

bool shm_object_name(const char* name, char* out, std::size_t capacity) noexcept {
  if (name == nullptr || capacity < 202) {
    return false;
  }
  const char* p = name[0] == '/' ? name + 1 : name;
  const std::size_t n = std::strlen(p);
  if (n == 0 || n > 200) {
    return false;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const char ch = p[i];
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '.' || ch == '_' || ch == '-';
    if (!ok) {
      return false;
    }
  }
  if (std::strcmp(p, ".") == 0 || std::strcmp(p, "..") == 0) {
    return false;
  }
  out[0] = '/';
  std::memcpy(out + 1, p, n + 1);
  return true;
}

// --- writer ---------------------------------------------------------------------------

ShmMailboxWriter::~ShmMailboxWriter() {
  close();
}

ShmStatus ShmMailboxWriter::create(const char* name) noexcept {
  if (region_ != nullptr) {
    close();
  }
  if (!shm_object_name(name, name_, sizeof(name_))) {
    return ShmStatus::kBadName;
  }
  int fd = -1;
  for (int attempt = 0; attempt < 2 && fd < 0; ++attempt) {
    fd = shm_open(name_, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd >= 0 || errno != EEXIST) {
      break;
    }
    // The name exists: refuse if its writer is alive, else it is stale and replaced.
    const int old = shm_open(name_, O_RDONLY | O_CLOEXEC, 0);
    if (old >= 0) {
      int err = 0;
      bool live = false;
      if (check_fd(old, err) == ShmStatus::kOk) {
        void* m = mmap(nullptr, sizeof(ShmRegion), PROT_READ, MAP_SHARED, old, 0);
        if (m != MAP_FAILED) {
          const auto* r = static_cast<const ShmRegion*>(m);
          live = check_header(r->header) == ShmStatus::kOk &&
                 r->header.writer_state.load(std::memory_order_acquire) == kWriterOpen &&
                 pid_alive(r->header.writer_pid.load(std::memory_order_acquire));
          munmap(m, sizeof(ShmRegion));
        }
      }
      ::close(old);
      if (live) {
        return ShmStatus::kInUse;
      }
    }
    shm_unlink(name_);
  }
  if (fd < 0) {
    errno_ = errno;
    return ShmStatus::kOpenFailed;
  }
  if (fchmod(fd, 0600) != 0 || ftruncate(fd, static_cast<off_t>(sizeof(ShmRegion))) != 0) {
    errno_ = errno;
    ::close(fd);
    shm_unlink(name_);
    return ShmStatus::kMapFailed;
  }
  void* m = mmap(nullptr, sizeof(ShmRegion), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  errno_ = errno;
  ::close(fd);
  if (m == MAP_FAILED) {
    shm_unlink(name_);
    return ShmStatus::kMapFailed;
  }
  auto* r = new (m) ShmRegion{};
  r->header.version = kShmVersion;
  r->header.header_bytes = sizeof(ShmHeader);
  r->header.frame_bytes = sizeof(HandFrame);
  r->header.slot_bytes = sizeof(SeqlockSlot);
  r->header.total_bytes = sizeof(ShmRegion);
  r->header.writer_pid.store(static_cast<std::int32_t>(getpid()), std::memory_order_relaxed);
  r->header.writer_state.store(kWriterOpen, std::memory_order_relaxed);
  r->header.magic.store(kShmMagic, std::memory_order_release);
  region_ = r;
  errno_ = 0;
  return ShmStatus::kOk;
}

void ShmMailboxWriter::publish(const HandFrame& f) noexcept {
  if (region_ != nullptr) {
    seqlock::store(region_->slot, f, true);
  }
}

void ShmMailboxWriter::close() noexcept {
  if (region_ == nullptr) {
    return;
  }
  region_->header.writer_state.store(kWriterClosed, std::memory_order_release);
  seqlock::close(region_->slot, true);
  munmap(region_, sizeof(ShmRegion));
  region_ = nullptr;
  shm_unlink(name_);
}

// --- reader ---------------------------------------------------------------------------

ShmStatus ShmMailboxReader::open(const char* name) noexcept {
  close();
  char obj[208];
  if (!shm_object_name(name, obj, sizeof(obj))) {
    return ShmStatus::kBadName;
  }
  const int fd = shm_open(obj, O_RDONLY | O_CLOEXEC, 0);
  if (fd < 0) {
    errno_ = errno;
    return errno_ == ENOENT ? ShmStatus::kNotFound : ShmStatus::kOpenFailed;
  }
  const ShmStatus st = check_fd(fd, errno_);
  if (st != ShmStatus::kOk) {
    ::close(fd);
    return st;
  }
  void* m = mmap(nullptr, sizeof(ShmRegion), PROT_READ, MAP_SHARED, fd, 0);
  errno_ = errno;
  ::close(fd);
  if (m == MAP_FAILED) {
    return ShmStatus::kMapFailed;
  }
  const auto* r = static_cast<const ShmRegion*>(m);
  const ShmStatus hs = check_header(r->header);
  if (hs != ShmStatus::kOk) {
    munmap(m, sizeof(ShmRegion));
    return hs;
  }
  region_ = r;
  errno_ = 0;
  if (writer_gone()) {  // a closed or stale region: its frames are old
    close();
    return ShmStatus::kWriterGone;
  }
  return ShmStatus::kOk;
}

void ShmMailboxReader::close() noexcept {
  if (region_ != nullptr) {
    // munmap takes a non-const pointer; the mapping itself is read-only.
    munmap(const_cast<ShmRegion*>(region_), sizeof(ShmRegion));
    region_ = nullptr;
  }
  refused_seq_ = 0;  // the next region's writer numbers its frames afresh
}

std::int32_t ShmMailboxReader::writer_pid() const noexcept {
  return region_ == nullptr ? 0 : region_->header.writer_pid.load(std::memory_order_acquire);
}

bool ShmMailboxReader::writer_gone() const noexcept {
  const ShmHeader& h = region_->header;
  return h.writer_state.load(std::memory_order_acquire) != kWriterOpen ||
         !pid_alive(h.writer_pid.load(std::memory_order_acquire));
}

WaitStatus ShmMailboxReader::wait_impl(std::uint64_t after_seq, std::int64_t timeout_ns,
                                       HandFrame& out) noexcept {
  if (region_ == nullptr) {
    return WaitStatus::kClosed;
  }
  if (region_->header.magic.load(std::memory_order_acquire) != kShmMagic) {
    return WaitStatus::kCorrupt;
  }
  const std::int64_t deadline = timeout_ns > 0 ? monotonic_now_ns() + timeout_ns : 0;
  // A refused frame is never the caller's: its sequence is not passed back as after_seq.
  std::uint64_t after = after_seq > refused_seq_ ? after_seq : refused_seq_;
  for (;;) {
    const std::int64_t left = timeout_ns > 0 ? deadline - monotonic_now_ns() : 0;
    HandFrame f;
    const WaitStatus ws = seqlock::wait_next(region_->slot, after, left > 0 ? left : 0, f, true);
    if (ws == WaitStatus::kOk) {
      const RejectReason r = FrameValidator::check_frame(f, check_);
      if (r == RejectReason::kNone) {
        out = f;
        return WaitStatus::kOk;
      }
      rejected_.fetch_add(1, std::memory_order_relaxed);
      last_reason_.store(static_cast<std::uint8_t>(r), std::memory_order_relaxed);
      after = f.sequence;  // skip it; wait for the next one within the same deadline
      refused_seq_ = f.sequence;
      if (timeout_ns > 0 && monotonic_now_ns() < deadline) {
        continue;
      }
      return WaitStatus::kTimeout;
    }
    if (ws == WaitStatus::kTimeout && writer_gone()) {
      return WaitStatus::kClosed;
    }
    return ws;
  }
}

}  // namespace c3::comms
