#include "c3/rt/telemetry.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "c3/kin/robot.hpp"
#include "c3/rt/ik_step.hpp"

namespace c3::rt {
namespace {

constexpr std::array<const char*, kin::kArms> kArmName{"left", "right"};

// create_new: a new file only (O_EXCL | O_NOFOLLOW, LoggerOptions). A tiny POSIX call in
// place: rt does not link the host helpers (c3/app/safe_file.hpp).
template <std::size_t N>
std::FILE* open_path(const char* path, bool create_new, std::array<char, N>& err) noexcept {
  std::FILE* f = nullptr;
  if (create_new) {
    const int fd = ::open(path, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    f = fd >= 0 ? ::fdopen(fd, "w") : nullptr;
    if (fd >= 0 && f == nullptr) {
      const int e = errno;
      ::close(fd);
      errno = e;
    }
  } else {
    f = std::fopen(path, "w");
  }
  if (f == nullptr) {
    std::snprintf(err.data(), err.size(), "cannot open %s: %s", path,
                  errno == EEXIST ? "already exists (not overwritten)" : std::strerror(errno));
  }
  return f;
}

void header_joints(std::FILE* f, const char* arm, const char* what) noexcept {
  for (int j = 1; j <= 6; ++j) {
    std::fprintf(f, ",%s_%s%d", arm, what, j);
  }
}

void write_joints(std::FILE* f, const JointVec& v) noexcept {
  for (double x : v) {
    std::fprintf(f, ",%.9g", x);
  }
}

}  // namespace

TelemetryLogger::~TelemetryLogger() {
  close();
}

bool TelemetryLogger::open(const char* dir, const LoggerOptions& opt) noexcept {
  std::array<char, 1024> p_rt{};
  std::array<char, 1024> p_ik{};
  std::array<char, 1024> p_ev{};
  std::snprintf(p_rt.data(), p_rt.size(), "%s/telemetry.csv", dir);
  std::snprintf(p_ik.data(), p_ik.size(), "%s/ik.csv", dir);
  std::snprintf(p_ev.data(), p_ev.size(), "%s/events.csv", dir);
  return open_files(p_rt.data(), p_ik.data(), p_ev.data(), opt);
}

void TelemetryLogger::open_tap_only(const LoggerOptions& opt) noexcept {
  close();
  opt_ = opt;
  if (opt_.rt_decimation == 0) {
    opt_.rt_decimation = 1;
  }
  n_ = LoggerCounters{};
  active_ = true;
}

bool TelemetryLogger::open_files(const char* telemetry_csv, const char* ik_csv,
                                 const char* events_csv, const LoggerOptions& opt) noexcept {
  open_tap_only(opt);
  active_ = false;
  write_err_[0] = '\0';
  write_failed_.store(false, std::memory_order_relaxed);  // before any thread asks
  std::snprintf(path_[0].data(), path_[0].size(), "%s", telemetry_csv);
  std::snprintf(path_[1].data(), path_[1].size(), "%s", ik_csv);
  std::snprintf(path_[2].data(), path_[2].size(), "%s", events_csv);
  rt_ = open_path(telemetry_csv, opt.create_new, err_);
  ik_ = rt_ != nullptr ? open_path(ik_csv, opt.create_new, err_) : nullptr;
  ev_ = ik_ != nullptr ? open_path(events_csv, opt.create_new, err_) : nullptr;
  if (ev_ == nullptr) {
    close();
    return false;
  }
  active_ = true;
  return write_headers();
}

bool TelemetryLogger::write_headers() noexcept {
  std::fprintf(rt_, "t_s,tick,state,sup_flags,min_dist_m,target_seq,exec_ns,wake_ns");
  for (const char* a : kArmName) {
    header_joints(rt_, a, "q_want");
    header_joints(rt_, a, "q_cmd");
    header_joints(rt_, a, "qd_cmd");
    header_joints(rt_, a, "q_act");
  }
  // Appended, so that the columns before keep their places.
  std::fprintf(rt_, ",left_grip_closed,left_grip_measured,right_grip_closed,right_grip_measured");
  std::fprintf(rt_, ",left_phase,right_phase\n");
  std::fprintf(ik_, "t_s,frame_seq,target_seq,exec_ns");
  for (const char* a : kArmName) {
    std::fprintf(
        ik_, ",%s_valid,%s_status,%s_x_des,%s_y_des,%s_z_des,%s_roll_des,%s_pitch_des,%s_yaw_des",
        a, a, a, a, a, a, a, a);
    header_joints(ik_, a, "q_tgt");
    header_joints(ik_, a, "qd_tgt");
  }
  // Appended, so that the columns before keep their places.
  std::fprintf(ik_, ",left_warn,right_warn,segment_s\n");
  std::fprintf(ev_, "t_s,tick,source,kind,arm,joint,value,limit\n");
  for (std::FILE* f : {rt_, ik_, ev_}) {
    check_written(f);
  }
  return true;
}

void TelemetryLogger::check_written(std::FILE* f) noexcept {
  // errno is the failed write's: this runs right after the fprintf calls of one record.
  if (write_err_[0] != '\0' || f == nullptr || std::ferror(f) == 0) {
    return;
  }
  const int e = errno;
  const std::size_t i = f == rt_ ? 0 : f == ik_ ? 1 : 2;
  std::snprintf(write_err_.data(), write_err_.size(), "cannot write %s: %s", path_[i].data(),
                std::strerror(e));
  write_failed_.store(true, std::memory_order_release);
  std::fprintf(stderr, "telemetry: %s (the telemetry is incomplete from here on)\n",
               write_err_.data());
}

void TelemetryLogger::close() noexcept {
  active_ = false;
  for (std::FILE** file : {&rt_, &ik_, &ev_}) {
    std::FILE*& f = *file;
    if (f == nullptr) {
      continue;
    }
    // The last buffered rows are written here: a failure is said like any other.
    if (std::fflush(f) != 0 || std::ferror(f) != 0) {
      check_written(f);
    }
    std::fclose(f);
    f = nullptr;
  }
}

void TelemetryLogger::write_event(const Event& e, const char* source) noexcept {
  if (ev_ == nullptr) {
    ++n_.events;
    return;
  }
  const char* arm = e.arm == 0 ? "left" : e.arm == 1 ? "right" : "both";
  std::fprintf(ev_, "%.7f,%lld,%s,%s,%s,", static_cast<double>(e.t_ns - opt_.t0_ns) * 1e-9,
               static_cast<long long>(e.tick), source, to_string(e.kind), arm);
  if (e.joint != kNoJoint) {
    std::fprintf(ev_, "%d", e.joint + 1);
  }
  if (e.kind == EventKind::kStateChange) {
    std::fprintf(ev_, ",%s,%s\n", to_string(static_cast<State>(static_cast<int>(e.value))),
                 to_string(static_cast<State>(static_cast<int>(e.limit))));
  } else if (e.kind == EventKind::kFault) {
    std::fprintf(ev_, ",%s,%.9g\n", to_string(static_cast<FaultReason>(static_cast<int>(e.value))),
                 e.limit);
  } else if (e.kind == EventKind::kCommand || e.kind == EventKind::kCommandRefused) {
    std::fprintf(ev_, ",%s,%.9g\n", to_string(static_cast<CommandKind>(static_cast<int>(e.value))),
                 e.limit);
  } else if (e.kind == EventKind::kSafetyInput) {
    // The change by name; a reset press carries the verdict on it.
    const auto change = static_cast<SafetyInputChange>(static_cast<int>(e.value));
    std::fprintf(ev_, ",%s,%s\n", to_string(change),
                 change == SafetyInputChange::kResetPressed
                     ? to_string(static_cast<CommandReason>(static_cast<int>(e.limit)))
                     : "");
  } else if (e.kind == EventKind::kGrip) {
    std::fprintf(ev_, ",%s,%s\n", e.value != 0.0 ? "closed" : "open",
                 to_string(static_cast<GripSource>(static_cast<int>(e.limit))));
  } else {
    std::fprintf(ev_, ",%.9g,%.9g\n", e.value, e.limit);
  }
  check_written(ev_);
  ++n_.events;
}

std::uint64_t TelemetryLogger::drain(Controller& c) noexcept {
  if (!active_) {
    return 0;
  }
  std::uint64_t taken = 0;
  RtTelemetry t;
  while (c.rt_telemetry().try_pop(t)) {
    ++taken;
    if (tap_.rt != nullptr) {
      tap_.rt(tap_.ctx, t);
    }
    if (n_.rt_rows_seen++ % opt_.rt_decimation != 0 || rt_ == nullptr) {
      continue;
    }
    std::fprintf(rt_, "%.7f,%lld,%s,%u,%.6f,%llu,%d,%d",
                 static_cast<double>(t.t_ns - opt_.t0_ns) * 1e-9, static_cast<long long>(t.tick),
                 to_string(t.state), t.sup_flags, t.min_distance,
                 static_cast<unsigned long long>(t.target_seq), t.exec_ns, t.wake_latency_ns);
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      write_joints(rt_, t.q_want[a]);
      write_joints(rt_, t.q_cmd[a]);
      write_joints(rt_, t.qd_cmd[a]);
      write_joints(rt_, t.q_act[a]);
    }
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      std::fprintf(rt_, ",%d,%.3f", t.grip_closed[a] ? 1 : 0,
                   static_cast<double>(t.grip_measured[a]));
    }
    std::fprintf(rt_, ",%s,%s\n", to_string(static_cast<SegmentPhase>(t.interp_phase[0])),
                 to_string(static_cast<SegmentPhase>(t.interp_phase[1])));
    check_written(rt_);
    ++n_.rt_rows_written;
  }
  IkTelemetry k;
  while (c.ik_telemetry().try_pop(k)) {
    ++taken;
    if (tap_.ik != nullptr) {
      tap_.ik(tap_.ctx, k);
    }
    ++n_.ik_rows;
    if (ik_ == nullptr) {
      continue;
    }
    std::fprintf(ik_, "%.7f,%llu,%llu,%lld",
                 static_cast<double>(k.frame_time_ns - opt_.t0_ns) * 1e-9,
                 static_cast<unsigned long long>(k.frame_seq),
                 static_cast<unsigned long long>(k.target_seq), static_cast<long long>(k.exec_ns));
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      std::fprintf(ik_, ",%d,%s,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f", k.valid[a] ? 1 : 0,
                   to_string(static_cast<IkArmStatus>(k.status[a])), k.pos_des[a][0],
                   k.pos_des[a][1], k.pos_des[a][2], k.rpy_des[a][0], k.rpy_des[a][1],
                   k.rpy_des[a][2]);
      write_joints(ik_, k.q_target[a]);
      write_joints(ik_, k.qd_target[a]);
    }
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      std::array<char, 64> w{};
      (void)kin::format_warnings(kin::ArmWarnings::unpack(k.warnings[a]), w.data(), w.size());
      std::fprintf(ik_, ",%s", w.data());
    }
    std::fprintf(ik_, ",%.9g\n", k.segment_s);
    check_written(ik_);
  }
  Event e;
  while (c.rt_events().try_pop(e)) {
    ++taken;
    if (tap_.event != nullptr) {
      tap_.event(tap_.ctx, e, false);
    }
    write_event(e, "rt");
  }
  while (c.ik_events().try_pop(e)) {
    ++taken;
    if (tap_.event != nullptr) {
      tap_.event(tap_.ctx, e, true);
    }
    write_event(e, "ik");
  }
  return taken;
}

void TelemetryLogger::sim_hook(void* ctx, Controller& c, std::int64_t) noexcept {
  static_cast<TelemetryLogger*>(ctx)->drain(c);
}

}  // namespace c3::rt
