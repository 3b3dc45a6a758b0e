// A candump -L log of CAN traffic ("(1436509052.249713) can0 123#11223344", one frame per
// line), written without ever blocking the producer: log() copies the frame into a
// single-producer single-consumer ring; a writer thread drains the ring into the file.
// When the ring is full the frame is dropped and counted (dropped()), never waited for.
// can-utils' canplayer replays the file (canplayer -I file), candump's tools read it.
//
// Threading: one producer at a time calls log() (the boot sequence before the RT task
// starts, then the RT task); the writer thread is internal. open()/close() are non-RT
// and must not run concurrently with log().
// RT safety: log() is RT-safe (no allocation, no lock, no system call).
// Units: timestamps in the transport clock (ns); the line shows them + realtime_offset_ns.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "c3/hal/can/can_frame.hpp"

namespace c3::hal {

class CandumpLog {
 public:
  CandumpLog() = default;
  CandumpLog(const CandumpLog&) = delete;
  CandumpLog& operator=(const CandumpLog&) = delete;
  ~CandumpLog();

  // Non-RT. Creates/truncates path, sizes the ring (rounded up to a power of two) and
  // starts the writer. iface_names[i] is printed for bus i. Returns false with
  // error_text() on failure (e.g. the file cannot be created).
  bool open(const std::string& path, std::size_t capacity, std::int64_t realtime_offset_ns,
            std::vector<std::string> iface_names);
  // Non-RT. Writes what is buffered, stops the writer, closes the file. Idempotent.
  void close();

  [[nodiscard]] bool is_open() const noexcept { return running_.load(std::memory_order_acquire); }

  // RT-safe. False (frame counted as dropped) when the ring is full or the log is closed.
  bool log(std::uint8_t bus, std::int64_t t_ns, const CanFrame& f) noexcept;

  [[nodiscard]] std::uint64_t dropped() const noexcept {
    return dropped_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint64_t written() const noexcept {
    return written_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }
  [[nodiscard]] const std::string& error_text() const noexcept { return error_; }

 private:
  struct Entry {
    CanFrame frame;
    std::int64_t t_ns;
    std::uint8_t bus;
  };

  void run();
  std::size_t drain();

  std::string path_;
  std::string error_;
  std::FILE* file_ = nullptr;
  std::vector<std::string> names_;
  std::int64_t offset_ns_ = 0;
  std::unique_ptr<Entry[]> ring_;
  std::size_t mask_ = 0;
  alignas(64) std::atomic<std::uint64_t> head_{0};  // written by the producer
  alignas(64) std::atomic<std::uint64_t> tail_{0};  // written by the writer thread
  alignas(64) std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> written_{0};
  std::atomic<bool> running_{false};
  std::atomic<bool> stop_{false};
  std::thread writer_;
};

}  // namespace c3::hal
