#include "c3/hal/can/candump_log.hpp"

#include <pthread.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <utility>

namespace c3::hal {

CandumpLog::~CandumpLog() {
  close();
}

bool CandumpLog::open(const std::string& path, std::size_t capacity,
                      std::int64_t realtime_offset_ns, std::vector<std::string> iface_names) {
  close();
  path_ = path;
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr) {
    error_ = "candump log " + path + ": " + std::strerror(errno);
    return false;
  }
  std::size_t cap = 64;
  while (cap < capacity) {
    cap <<= 1U;
  }
  ring_ = std::make_unique<Entry[]>(cap);
  mask_ = cap - 1;
  head_.store(0, std::memory_order_relaxed);
  tail_.store(0, std::memory_order_relaxed);
  dropped_.store(0, std::memory_order_relaxed);
  written_.store(0, std::memory_order_relaxed);
  offset_ns_ = realtime_offset_ns;
  names_ = std::move(iface_names);
  stop_.store(false, std::memory_order_relaxed);
  running_.store(true, std::memory_order_release);
  writer_ = std::thread([this] { run(); });
  pthread_setname_np(writer_.native_handle(), "c3-candump");
  return true;
}

void CandumpLog::close() {
  if (!running_.load(std::memory_order_acquire)) {
    return;
  }
  stop_.store(true, std::memory_order_release);
  if (writer_.joinable()) {
    writer_.join();
  }
  running_.store(false, std::memory_order_release);
  if (file_ != nullptr) {
    std::fclose(file_);
    file_ = nullptr;
  }
}

bool CandumpLog::log(std::uint8_t bus, std::int64_t t_ns, const CanFrame& f) noexcept {
  if (!running_.load(std::memory_order_relaxed)) {
    return false;
  }
  const std::uint64_t head = head_.load(std::memory_order_relaxed);
  const std::uint64_t tail = tail_.load(std::memory_order_acquire);
  if (head - tail > mask_) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  Entry& e = ring_[head & mask_];
  e.frame = f;
  e.t_ns = t_ns;
  e.bus = bus;
  head_.store(head + 1, std::memory_order_release);
  return true;
}

std::size_t CandumpLog::drain() {
  std::size_t n = 0;
  std::uint64_t tail = tail_.load(std::memory_order_relaxed);
  const std::uint64_t head = head_.load(std::memory_order_acquire);
  char line[kCandumpLineMax + 8];
  while (tail != head) {
    const Entry& e = ring_[tail & mask_];
    const char* name = e.bus < names_.size() ? names_[e.bus].c_str() : "can?";
    const std::size_t len =
        format_candump(line, sizeof line - 1, e.t_ns + offset_ns_, name, e.frame);
    if (len > 0) {
      line[len] = '\n';
      std::fwrite(line, 1, len + 1, file_);
    }
    ++tail;
    ++n;
    tail_.store(tail, std::memory_order_release);
  }
  if (n > 0) {
    written_.fetch_add(n, std::memory_order_relaxed);
  }
  return n;
}

void CandumpLog::run() {
  for (;;) {
    const bool stopping = stop_.load(std::memory_order_acquire);
    const std::size_t n = drain();
    if (stopping) {
      drain();  // whatever arrived between the check and the drain
      break;
    }
    if (n == 0) {
      std::fflush(file_);
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  std::fflush(file_);
}

}  // namespace c3::hal
