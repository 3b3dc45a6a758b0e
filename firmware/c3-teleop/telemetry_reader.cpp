#include "telemetry_reader.hpp"

#include <unistd.h>

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string_view>
#include <type_traits>
#include <unordered_map>

#include "c3/app/safe_file.hpp"
#include "c3/kin/warnings.hpp"
#include "c3/rt/gripper.hpp"
#include "c3/rt/ik_step.hpp"
#include "c3/rt/interpolator.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::teleop {
namespace {

constexpr std::array<const char*, 2> kArm{"left", "right"};

// The enum value whose to_string() is `name` (the writer's names; the first match).
template <typename E>
std::optional<E> from_name(std::string_view name) {
  for (int v = 0; v < 256; ++v) {
    const auto e = static_cast<E>(v);
    if (name == to_string(e)) {
      return e;
    }
  }
  return std::nullopt;
}

// One CSV file read line by line; fields are looked up by the header's column names. The
// first error sticks (and names the file, line and column); later reads return defaults.
class CsvReader {
 public:
  CsvReader() = default;
  CsvReader(const CsvReader&) = delete;
  CsvReader& operator=(const CsvReader&) = delete;
  ~CsvReader() {
    if (in_ != nullptr) {
      std::fclose(in_);
    }
    std::free(buf_);  // NOLINT(cppcoreguidelines-no-malloc): getline(3)'s buffer
  }

  // Only a regular file of at most kMaxTelemetryBytes (safe_file.hpp): a FIFO there would
  // block the read, /dev/zero fill the memory, a symlink read a file outside the folder.
  std::optional<std::string> open(const std::string& path) {
    path_ = path;
    std::string err;
    const std::optional<app::RegularFile> f =
        app::open_regular_file(path, kMaxTelemetryBytes, &err);
    if (!f) {
      return "cannot read " + err;
    }
    in_ = ::fdopen(f->fd, "r");
    if (in_ == nullptr) {
      ::close(f->fd);
      return "cannot read " + path;
    }
    if (!read_line()) {
      return "cannot read " + path + ": no header line";
    }
    line_no_ = 1;
    split();
    for (std::size_t i = 0; i < fields_.size(); ++i) {
      header_.emplace(std::string(fields_[i]), i);
    }
    return std::nullopt;
  }

  // The column named `name`; a missing one is an error (and index 0 is returned).
  std::size_t column(const std::string& name) {
    const auto it = header_.find(name);
    if (it == header_.end()) {
      fail(name, "missing from the header");
      return 0;
    }
    width_ = std::max(width_, it->second + 1);
    return it->second;
  }

  // The next non-empty line; false at the end or after an error.
  bool next() {
    while (!error_ && read_line()) {
      ++line_no_;
      if (line_.empty()) {
        continue;
      }
      split();
      if (fields_.size() < width_) {
        fail("", "short row: " + std::to_string(fields_.size()) + " fields, the header needs " +
                     std::to_string(width_));
        return false;
      }
      return true;
    }
    return false;
  }

  [[nodiscard]] std::string_view text(std::size_t col) const { return fields_[col]; }

  double number(std::size_t col) {
    const std::string_view s = fields_[col];
    double v = 0.0;
    const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size()) {
      fail_at(col, "not a number");
    }
    return v;
  }

  template <typename T>
  T integer(std::size_t col) {
    const std::string_view s = fields_[col];
    T v{};
    const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
    if (r.ec != std::errc() || r.ptr != s.data() + s.size()) {
      fail_at(col, "not an integer");
    }
    return v;
  }

  // ns from a t_s column: finite and within +-kMaxTelemetryTimeS (so that every difference
  // of two times fits in an int64 of ns).
  std::int64_t time_ns(std::size_t col) {
    const double t = number(col);
    if (!(std::abs(t) <= kMaxTelemetryTimeS)) {
      fail_at(col, "not a time within +-" + std::to_string(kMaxTelemetryTimeS) + " s");
      return 0;
    }
    return std::llround(t * 1e9);
  }

  template <typename E>
  E named(std::size_t col) {
    const std::optional<E> e = from_name<E>(fields_[col]);
    if (!e) {
      fail_at(col, "not a known name");
      return E{};
    }
    return *e;
  }

  void fail_at(std::size_t col, const std::string& why) {
    std::string column;
    for (const auto& [name, i] : header_) {
      column = i == col ? name : column;
    }
    fail(column, why + ": '" + std::string(fields_[col]) + "'");
  }

  [[nodiscard]] const std::optional<std::string>& error() const { return error_; }

  void fail(const std::string& column, const std::string& why) {
    if (!error_) {
      error_ = path_ + ":" + std::to_string(line_no_) + ": " +
               (column.empty() ? std::string() : "column " + column + ": ") + why;
    }
  }

 private:
  // The next line into line_, without its line end; false at the end of the file.
  bool read_line() {
    const ssize_t n = ::getline(&buf_, &cap_, in_);
    if (n < 0) {
      return false;
    }
    line_.assign(buf_, static_cast<std::size_t>(n));
    if (!line_.empty() && line_.back() == '\n') {
      line_.pop_back();
    }
    return true;
  }

  void split() {
    fields_.clear();
    std::string_view rest(line_);
    if (!rest.empty() && rest.back() == '\r') {
      rest.remove_suffix(1);
    }
    for (;;) {
      const std::size_t comma = rest.find(',');
      fields_.push_back(rest.substr(0, comma));
      if (comma == std::string_view::npos) {
        break;
      }
      rest.remove_prefix(comma + 1);
    }
  }

  std::string path_;
  std::FILE* in_ = nullptr;
  char* buf_ = nullptr;
  std::size_t cap_ = 0;
  std::string line_;
  std::size_t line_no_ = 0;
  std::vector<std::string_view> fields_;
  std::unordered_map<std::string, std::size_t> header_;
  std::size_t width_ = 0;
  std::optional<std::string> error_;
};

using Cols6 = std::array<std::size_t, 6>;

Cols6 joint_columns(CsvReader& f, const char* arm, const char* what) {
  Cols6 c{};
  for (std::size_t j = 0; j < 6; ++j) {
    c[j] = f.column(std::string(arm) + "_" + what + std::to_string(j + 1));
  }
  return c;
}

void read_joints(CsvReader& f, const Cols6& c, rt::JointVec& out) {
  for (std::size_t j = 0; j < 6; ++j) {
    out[j] = f.number(c[j]);
  }
}

// telemetry.csv's columns.
struct RtColumns {
  std::size_t t, tick, state, flags, dist, seq, exec, wake;
  std::array<Cols6, 2> q_want, q_cmd, qd_cmd, q_act;
  std::array<std::size_t, 2> grip_closed, grip_measured, phase;

  explicit RtColumns(CsvReader& f)
      : t(f.column("t_s")),
        tick(f.column("tick")),
        state(f.column("state")),
        flags(f.column("sup_flags")),
        dist(f.column("min_dist_m")),
        seq(f.column("target_seq")),
        exec(f.column("exec_ns")),
        wake(f.column("wake_ns")) {
    for (std::size_t a = 0; a < 2; ++a) {
      q_want[a] = joint_columns(f, kArm[a], "q_want");
      q_cmd[a] = joint_columns(f, kArm[a], "q_cmd");
      qd_cmd[a] = joint_columns(f, kArm[a], "qd_cmd");
      q_act[a] = joint_columns(f, kArm[a], "q_act");
      grip_closed[a] = f.column(std::string(kArm[a]) + "_grip_closed");
      grip_measured[a] = f.column(std::string(kArm[a]) + "_grip_measured");
      phase[a] = f.column(std::string(kArm[a]) + "_phase");
    }
  }

  rt::RtTelemetry row(CsvReader& f) const {
    rt::RtTelemetry r;
    r.t_ns = f.time_ns(t);
    r.tick = f.integer<std::int64_t>(tick);
    r.state = f.named<rt::State>(state);
    r.sup_flags = f.integer<std::uint32_t>(flags);
    r.min_distance = f.number(dist);
    r.target_seq = f.integer<std::uint64_t>(seq);
    r.exec_ns = f.integer<std::int32_t>(exec);
    r.wake_latency_ns = f.integer<std::int32_t>(wake);
    for (std::size_t a = 0; a < 2; ++a) {
      read_joints(f, q_want[a], r.q_want[a]);
      read_joints(f, q_cmd[a], r.q_cmd[a]);
      read_joints(f, qd_cmd[a], r.qd_cmd[a]);
      read_joints(f, q_act[a], r.q_act[a]);
      r.grip_closed[a] = f.integer<int>(grip_closed[a]) != 0;
      r.grip_measured[a] = static_cast<float>(f.number(grip_measured[a]));
      r.interp_phase[a] = static_cast<std::uint8_t>(f.named<rt::SegmentPhase>(phase[a]));
    }
    return r;
  }
};

// ik.csv's columns.
struct IkColumns {
  std::size_t t, frame_seq, target_seq, exec, segment;
  std::array<std::size_t, 2> valid, status, warn;
  std::array<std::array<std::size_t, 3>, 2> pos, rpy;
  std::array<Cols6, 2> q, qd;

  explicit IkColumns(CsvReader& f)
      : t(f.column("t_s")),
        frame_seq(f.column("frame_seq")),
        target_seq(f.column("target_seq")),
        exec(f.column("exec_ns")),
        segment(f.column("segment_s")) {
    for (std::size_t a = 0; a < 2; ++a) {
      const std::string p = std::string(kArm[a]) + "_";
      valid[a] = f.column(p + "valid");
      status[a] = f.column(p + "status");
      warn[a] = f.column(p + "warn");
      pos[a] = {f.column(p + "x_des"), f.column(p + "y_des"), f.column(p + "z_des")};
      rpy[a] = {f.column(p + "roll_des"), f.column(p + "pitch_des"), f.column(p + "yaw_des")};
      q[a] = joint_columns(f, kArm[a], "q_tgt");
      qd[a] = joint_columns(f, kArm[a], "qd_tgt");
    }
  }

  rt::IkTelemetry row(CsvReader& f) const {
    rt::IkTelemetry k;
    k.frame_time_ns = f.time_ns(t);
    k.frame_seq = f.integer<std::uint64_t>(frame_seq);
    k.target_seq = f.integer<std::uint64_t>(target_seq);
    k.exec_ns = f.integer<std::int64_t>(exec);
    k.segment_s = f.number(segment);
    for (std::size_t a = 0; a < 2; ++a) {
      k.valid[a] = f.integer<int>(valid[a]) != 0;
      k.status[a] = static_cast<std::uint8_t>(f.named<rt::IkArmStatus>(status[a]));
      for (std::size_t d = 0; d < 3; ++d) {
        k.pos_des[a][d] = f.number(pos[a][d]);
        k.rpy_des[a][d] = f.number(rpy[a][d]);
      }
      read_joints(f, q[a], k.q_target[a]);
      read_joints(f, qd[a], k.qd_target[a]);
      kin::ArmWarnings w;
      if (!kin::parse_warnings(f.text(warn[a]), w)) {
        f.fail_at(warn[a], "not a list of warnings");
      }
      k.warnings[a] = w.packed();
    }
    return k;
  }
};

// An event's value and limit: names where the writer wrote names (telemetry.cpp).
void event_value_limit(CsvReader& f, std::size_t vc, std::size_t lc, rt::Event& e) {
  using rt::EventKind;
  const auto code = [](auto v) { return static_cast<double>(static_cast<int>(v)); };
  switch (e.kind) {
    case EventKind::kStateChange:
      e.value = code(f.named<rt::State>(vc));
      e.limit = code(f.named<rt::State>(lc));
      return;
    case EventKind::kFault:
      e.value = code(f.named<rt::FaultReason>(vc));
      e.limit = f.number(lc);
      return;
    case EventKind::kCommand:
    case EventKind::kCommandRefused:
      e.value = code(f.named<rt::CommandKind>(vc));
      e.limit = f.number(lc);
      return;
    case EventKind::kSafetyInput:
      e.value = code(f.named<rt::SafetyInputChange>(vc));
      e.limit = f.text(lc).empty() ? 0.0 : code(f.named<rt::CommandReason>(lc));
      return;
    case EventKind::kGrip:
      e.value = f.text(vc) == "closed" ? 1.0 : 0.0;
      if (f.text(vc) != "closed" && f.text(vc) != "open") {
        f.fail_at(vc, "not closed or open");
      }
      e.limit = code(f.named<rt::GripSource>(lc));
      return;
    default:
      e.value = f.number(vc);
      e.limit = f.number(lc);
      return;
  }
}

// events.csv: t_s, tick, source, kind, arm, joint, value, limit.
std::optional<std::string> read_events(const std::string& path, std::vector<rt::Event>& out) {
  CsvReader f;
  if (auto e = f.open(path)) {
    return e;
  }
  const std::size_t t = f.column("t_s");
  const std::size_t tick = f.column("tick");
  const std::size_t kind = f.column("kind");
  const std::size_t arm = f.column("arm");
  const std::size_t joint = f.column("joint");
  const std::size_t value = f.column("value");
  const std::size_t limit = f.column("limit");
  while (f.next()) {
    rt::Event e;
    e.t_ns = f.time_ns(t);
    e.tick = f.integer<std::int64_t>(tick);
    e.kind = f.named<rt::EventKind>(kind);
    const std::string_view a = f.text(arm);
    e.arm = a == "left" ? 0 : a == "right" ? 1 : rt::kBothArms;
    if (a != "left" && a != "right" && a != "both") {
      f.fail_at(arm, "not left, right or both");
    }
    e.joint =
        f.text(joint).empty() ? rt::kNoJoint : static_cast<std::uint8_t>(f.integer<int>(joint) - 1);
    event_value_limit(f, value, limit, e);
    out.push_back(e);
  }
  return f.error();
}

template <typename Columns, typename Row>
std::optional<std::string> read_rows(const std::string& path, std::vector<Row>& out) {
  CsvReader f;
  if (auto e = f.open(path)) {
    return e;
  }
  const Columns cols(f);
  while (f.next()) {
    Row r = cols.row(f);
    if constexpr (std::is_same_v<Row, rt::RtTelemetry>) {
      // The RT rows are the ticks in order: the report's grid is laid on their times.
      if (!out.empty() && r.tick <= out.back().tick) {
        f.fail("tick", "not after the row before (" + std::to_string(out.back().tick) + ")");
      } else if (!out.empty() && r.t_ns < out.back().t_ns) {
        f.fail("t_s", "goes back in time from the row before");
      }
    }
    if (f.error()) {
      break;
    }
    out.push_back(r);
  }
  return f.error();
}

}  // namespace

std::optional<std::string> read_telemetry(const std::string& rt_csv, const std::string& ik_csv,
                                          const std::string& events_csv, TelemetryFiles& out) {
  out = TelemetryFiles{};
  if (auto e = read_rows<RtColumns>(rt_csv, out.rt)) {
    return e;
  }
  if (auto e = read_rows<IkColumns>(ik_csv, out.ik)) {
    return e;
  }
  return read_events(events_csv, out.events);
}

}  // namespace c3::teleop
