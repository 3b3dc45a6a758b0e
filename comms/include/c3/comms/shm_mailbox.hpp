// The newest-frame mailbox in POSIX shared memory, from a bridge process (the writer,
// e.g. c3-leap-bridge) to the controller process (the reader), as in the seed's 3.2.
//
// Layout (docs/inputs.md): one 64-byte ShmHeader, then the SeqlockSlot of mailbox.hpp.
// The writer creates /dev/shm/<name> with mode 0600, fills the header and publishes the
// magic last (release); a reader refuses a region that is not a regular file owned by its
// own user with mode 0600, whose size is not exactly sizeof(ShmRegion), or whose magic,
// version or recorded sizes differ from its own build's, or whose writer has closed it or
// died. Readers map it read-only and wait on the sequence word with a shared futex.
//
// Errors: ShmStatus values, never exceptions. open()/create() do syscalls and belong to
// start-up; wait_next() and read_latest() are RT-safe (no allocation, no lock, blocking
// only inside wait_next() up to its timeout).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "c3/comms/frame_source.hpp"
#include "c3/comms/mailbox.hpp"
#include "c3/comms/validator.hpp"

namespace c3::comms {

inline constexpr std::uint64_t kShmMagic = 0x314B4C424D48'3343ULL;  // "C3HMBLK1" little-endian
inline constexpr std::uint32_t kShmVersion = 1;

struct ShmHeader {
  std::atomic<std::uint64_t> magic{0};  // kShmMagic once initialised (stored last)
  std::uint32_t version = 0;            // kShmVersion
  std::uint32_t header_bytes = 0;       // sizeof(ShmHeader)
  std::uint32_t frame_bytes = 0;        // sizeof(HandFrame)
  std::uint32_t slot_bytes = 0;         // sizeof(SeqlockSlot)
  std::uint32_t total_bytes = 0;        // sizeof(ShmRegion)
  std::atomic<std::int32_t> writer_pid{0};
  std::atomic<std::uint32_t> writer_state{0};  // 1 open, 2 closed (orderly)
  std::uint32_t reserved0 = 0;
  std::uint64_t reserved1 = 0;
  std::uint64_t reserved2 = 0;
};
static_assert(sizeof(ShmHeader) <= 64);

struct ShmRegion {
  alignas(64) ShmHeader header;
  SeqlockSlot slot;
};

enum class [[nodiscard]] ShmStatus : std::uint8_t{
    kOk = 0,
    kBadName,     // not 1..200 chars of [A-Za-z0-9._-] (a leading '/' is allowed)
    kNotFound,    // no such region (reader)
    kInUse,       // a live writer holds the name (writer)
    kOpenFailed,  // shm_open failed for another reason (errno in last_errno())
    kNotRegular,  // not a regular file
    kBadOwner,    // owned by another user
    kBadMode,     // group/other access bits set (must be 0600)
    kBadSize,     // size differs from sizeof(ShmRegion)
    kMapFailed,   // ftruncate or mmap failed
    kBadMagic,    // not initialised (yet) or not a C3 mailbox
    kBadVersion,  // another layout version
    kBadLayout,   // header sizes differ from this build's
    kNotOpen,     // operation on a closed object
    kWriterGone,  // the region's writer closed it or died (reader: try again later)
};

const char* to_string(ShmStatus s) noexcept;

// Writer (the bridge). One per name; publish() from one thread.
class ShmMailboxWriter {
 public:
  ShmMailboxWriter() = default;
  ~ShmMailboxWriter();
  ShmMailboxWriter(const ShmMailboxWriter&) = delete;
  ShmMailboxWriter& operator=(const ShmMailboxWriter&) = delete;

  // Creates the region (mode 0600). A stale region of a writer that died is replaced;
  // one whose writer is alive is refused (kInUse).
  ShmStatus create(const char* name) noexcept;
  void publish(const HandFrame& f) noexcept;
  // Marks the mailbox closed (readers get kClosed), unmaps and unlinks it.
  void close() noexcept;
  [[nodiscard]] bool is_open() const noexcept { return region_ != nullptr; }
  [[nodiscard]] int last_errno() const noexcept { return errno_; }

 private:
  ShmRegion* region_ = nullptr;
  char name_[208]{};
  int errno_ = 0;
};

// Reader (the controller). A FrameSource for the IK task.
class ShmMailboxReader final : public FrameSource {
 public:
  // check: the stateless per-field check applied to every frame read (defence in depth:
  // the writer is another process); frames failing it are skipped and counted.
  explicit ShmMailboxReader(const ValidatorConfig& check = {}) noexcept : check_(check) {}
  // The virtual members are inline on purpose: no key function in this RT (no-RTTI)
  // library, so code built with RTTI (tests, UBSan's vptr check) emits the type info.
  ~ShmMailboxReader() override { close(); }

  ShmStatus open(const char* name) noexcept;
  void close() noexcept;
  [[nodiscard]] bool is_open() const noexcept { return region_ != nullptr; }
  [[nodiscard]] int last_errno() const noexcept { return errno_; }

  // kCorrupt if the magic changed under us; kClosed once the writer closed or died (a
  // writer that vanished without closing is noticed on a timeout, via its pid).
  WaitStatus wait_next(std::uint64_t after_seq, std::int64_t timeout_ns,
                       HandFrame& out) noexcept override {
    return wait_impl(after_seq, timeout_ns, out);
  }
  [[nodiscard]] std::uint64_t rejected_frames() const noexcept {
    return rejected_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] RejectReason last_rejection() const noexcept {
    return static_cast<RejectReason>(last_reason_.load(std::memory_order_relaxed));
  }
  [[nodiscard]] std::int32_t writer_pid() const noexcept;

 private:
  WaitStatus wait_impl(std::uint64_t after_seq, std::int64_t timeout_ns, HandFrame& out) noexcept;
  bool writer_gone() const noexcept;

  const ShmRegion* region_ = nullptr;
  ValidatorConfig check_;
  int errno_ = 0;
  std::atomic<std::uint64_t> rejected_{0};
  std::atomic<std::uint8_t> last_reason_{0};
  // The sequence of the last frame refused by the field check (0: none): later waits skip
  // it, so it is counted once, not again at every timeout until the writer's next frame.
  std::uint64_t refused_seq_ = 0;
};

// "NAME" or "/NAME" -> "/NAME" into out (capacity >= 202); false if the name is bad.
bool shm_object_name(const char* name, char* out, std::size_t capacity) noexcept;

}  // namespace c3::comms
