// TelemetryLogger: the non-RT consumer of the Controller's rings. It drains the RT
// telemetry ring, the IK telemetry ring and both event rings into CSV files; producers
// never wait for it (a full ring drops and counts, see ControllerStatus::*_dropped).
//
// Files (in the directory given to open()), one header line each, '.' decimal, ',' separator:
//   telemetry.csv  one row per RT tick taken (every rt_decimation-th row of the ring):
//     t_s, tick, state, sup_flags, min_dist_m, target_seq, exec_ns, wake_ns,
//     then for arm in (left, right):
//       <arm>_q_want1..6 (rad, interpolator output), <arm>_q_cmd1..6 (rad, supervised
//       setpoint), <arm>_qd_cmd1..6 (rad/s), <arm>_q_act1..6 (rad, feedback),
//     then left_grip_closed, left_grip_measured, right_grip_closed, right_grip_measured
//       (1/0; jaws 0 open .. 1 closed, -1 unsensed), then left_phase, right_phase (the
//       interpolator's SegmentPhase after the tick: hold, cubic, ramp, catch_up, on_line)
//   ik.csv         one row per hand frame processed:
//     t_s (frame time), frame_seq, target_seq, exec_ns, then for arm in (left, right):
//       <arm>_valid, <arm>_status (IkArmStatus name), <arm>_x_des, _y_des, _z_des (m, TCP
//       in the arm base frame), <arm>_roll_des, _pitch_des, _yaw_des (rad, Euler XYZ),
//       <arm>_q_tgt1..6 (rad, selected IK target), <arm>_qd_tgt1..6 (rad/s, end velocity),
//     then left_warn, right_warn: the target's operator warnings (kin/warnings.hpp) as
//       names joined by '+' (wrist, elbow, shoulder, cone, j1..j6 near a range end), or empty
//     then segment_s (s, the targets' segment duration)
//   events.csv     t_s, tick, source (rt|ik), kind, arm (left|right|both), joint (1..6 or
//                  empty), value, limit
// t_s = (t_ns - t0_ns) / 1e9 with t0_ns given to open() (e.g. the first frame's time).
// Columns are only ever appended; firmware/c3-teleop/telemetry_reader.hpp reads the files back by
// name. state is the State name (ServoOff, Standby, Teleop, Stopping, Fault).
//
// RT safety: NOT RT-safe (file I/O). Run it on the logger thread or, in simulation, from
// the SimDriver hook. Errors: open() returns false and errno-style text in error().
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <cstdio>

#include "c3/rt/controller.hpp"

namespace c3::rt {

struct LoggerOptions {
  std::uint32_t rt_decimation = 1;  // write every N-th RT row (1 = all)
  std::int64_t t0_ns = 0;
  // The files must be new (O_CREAT | O_EXCL | O_NOFOLLOW): a file, symlink or FIFO already
  // at a path is refused, never written through (--record, into a folder that may hold
  // what someone else put there; ADR 0108). Else an existing file is truncated.
  bool create_new = false;
};

// Optional consumer of every record the logger drains (e.g. the simulation report), called
// on the logger's thread after the record was written (or instead, with no files open).
struct LoggerTap {
  void* ctx = nullptr;
  void (*rt)(void* ctx, const RtTelemetry& row) = nullptr;
  void (*ik)(void* ctx, const IkTelemetry& row) = nullptr;
  void (*event)(void* ctx, const Event& e, bool from_ik) = nullptr;
};

struct LoggerCounters {
  std::uint64_t rt_rows_seen = 0;
  std::uint64_t rt_rows_written = 0;
  std::uint64_t ik_rows = 0;
  std::uint64_t events = 0;
};

class TelemetryLogger {
 public:
  TelemetryLogger() = default;
  TelemetryLogger(const TelemetryLogger&) = delete;
  TelemetryLogger& operator=(const TelemetryLogger&) = delete;
  ~TelemetryLogger();

  bool open(const char* dir, const LoggerOptions& opt) noexcept;
  // The same three files at explicit paths (c3-teleop --telemetry FILE).
  bool open_files(const char* telemetry_csv, const char* ik_csv, const char* events_csv,
                  const LoggerOptions& opt) noexcept;
  // Without files: drain() only feeds the tap (and counts).
  void open_tap_only(const LoggerOptions& opt) noexcept;
  void set_tap(const LoggerTap& tap) noexcept { tap_ = tap; }
  [[nodiscard]] const LoggerTap& tap() const noexcept { return tap_; }
  // Drains everything currently in the controller's rings. Returns rows+events taken.
  std::uint64_t drain(Controller& c) noexcept;
  void close() noexcept;
  [[nodiscard]] const LoggerCounters& counters() const noexcept { return n_; }
  [[nodiscard]] const char* error() const noexcept { return err_.data(); }
  // The first write that failed ("cannot write PATH: No space left on device"), "" while
  // none has. It is also said at once, once, on stderr: the files are incomplete from
  // there on, and a run must not learn that only at its end (issue 30 item 8).
  // Any thread may ask (the status reply): the text is written once, before the flag.
  [[nodiscard]] const char* write_error() const noexcept {
    return write_failed_.load(std::memory_order_acquire) ? write_err_.data() : "";
  }

  // SimDriver hook: ctx = TelemetryLogger*.
  static void sim_hook(void* ctx, Controller& c, std::int64_t now_ns) noexcept;

 private:
  void write_event(const Event& e, const char* source) noexcept;

  bool write_headers() noexcept;
  // After writing to `f` (one of the three files): the first failure noted and said.
  void check_written(std::FILE* f) noexcept;

  LoggerTap tap_{};
  bool active_ = false;
  std::FILE* rt_ = nullptr;
  std::FILE* ik_ = nullptr;
  std::FILE* ev_ = nullptr;
  LoggerOptions opt_{};
  LoggerCounters n_{};
  std::array<char, 1200> err_{};
  std::array<std::array<char, 1024>, 3> path_{};  // rt, ik, events
  std::array<char, 1200> write_err_{};
  std::atomic<bool> write_failed_{false};  // write_err_ is set (release: the text first)
};

}  // namespace c3::rt
