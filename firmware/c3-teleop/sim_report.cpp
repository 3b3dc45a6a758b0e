#include "sim_report.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <memory>
#include <new>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <vector>

#include "c3/app/metrics.hpp"
#include "c3/app/safe_file.hpp"
#include "c3/comms/recording.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/fk.hpp"
#include "c3/kin/orientation.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/warnings.hpp"
#include "c3/rt/sim_driver.hpp"
#include "c3/rt/supervisor.hpp"
#include "c3/rt/telemetry.hpp"

#include "audit.hpp"
#include "gripper_report.hpp"
#include "report_html.hpp"
#include "session_analysis.hpp"
#include "status_json.hpp"
#include "tracking_report.hpp"

namespace c3::teleop {
namespace {

namespace fs = std::filesystem;
namespace m = app::metrics;
using nlohmann::json;
using P3 = c3::Vec3;

constexpr const char* kArmName[2] = {"left", "right"};
constexpr double kRad2Deg = 180.0 / std::numbers::pi;

// The supervisor's intervention kinds by SupervisorFlag bit as words (the sweep's "limited
// by"), beside their keys (status_json.hpp).
constexpr const auto& kFlagKeys = kInterventionKeys;
constexpr const char* kFlagWords[] = {"joint velocity cap", "joint acceleration cap",
                                      "joint range",        "TCP speed cap",
                                      "zone brake",         "box brake",
                                      "distance brake",     "zone prediction",
                                      "box prediction",     "distance prediction",
                                      "non-finite target"};
constexpr std::size_t kFlagKinds = std::size(kFlagKeys);
static_assert(std::size(kFlagWords) == kFlagKinds);
static_assert(std::tuple_size_v<decltype(rt::ControllerStatus::interventions)::value_type> ==
                  kFlagKinds,
              "one report key per supervisor intervention kind");

// Everything one simulated run leaves behind.
struct Recorder {
  std::vector<rt::RtTelemetry> rt;
  std::vector<rt::IkTelemetry> ik;
  std::vector<rt::Event> events;
  SafetyAudit* audit = nullptr;

  static void on_rt(void* c, const rt::RtTelemetry& r) {
    auto* self = static_cast<Recorder*>(c);
    self->rt.push_back(r);
    if (self->audit != nullptr) {
      self->audit->add(r);
    }
  }
  static void on_ik(void* c, const rt::IkTelemetry& r) {
    static_cast<Recorder*>(c)->ik.push_back(r);
  }
  static void on_event(void* c, const rt::Event& e, bool) {
    static_cast<Recorder*>(c)->events.push_back(e);
  }
};

struct RunOutcome {
  rt::ControllerStatus status{};
  std::array<rt::PlanLimitCounts, 2> plan{};       // which caps shaped the interpolator's plans
  std::array<rt::InterpolatorConfig, 2> interp{};  // the caps the plans kept
  std::uint64_t ticks = 0;
  std::string error;
};

// One run of the whole controller over `frames` in simulated time from t = 0: servo on,
// frames at their timestamps, until t_end, then servo off and a short tail.
RunOutcome simulate(const TeleopConfig& cfg, const std::vector<comms::HandFrame>& frames,
                    std::int64_t t_end_ns, Recorder& rec, const std::string& telemetry_csv) {
  RunOutcome out;
  hal::SimBus bus(cfg.sim);
  if (bus.open() != hal::BusStatus::kOk) {
    out.error = "SimBus did not open";
    return out;
  }
  auto ctl = std::make_unique<rt::Controller>(cfg.controller, bus);
  ctl->set_runtime_info(false, true);
  rt::TelemetryLogger logger;
  rt::LoggerOptions lo;
  lo.t0_ns = 0;
  if (!telemetry_csv.empty()) {
    const fs::path p(telemetry_csv);
    const std::string stem = (p.parent_path() / p.stem()).string();
    if (!logger.open_files(telemetry_csv.c_str(), (stem + "-ik.csv").c_str(),
                           (stem + "-events.csv").c_str(), lo)) {
      out.error = logger.error();
      return out;
    }
  } else {
    logger.open_tap_only(lo);
  }
  logger.set_tap({&rec, &Recorder::on_rt, &Recorder::on_ik, &Recorder::on_event});
  rt::SimDriver sim(*ctl, 0);
  (void)ctl->servo_on();
  std::size_t next = 0;
  const auto s1 = sim.run(frames.data(), frames.size(), next, t_end_ns,
                          &rt::TelemetryLogger::sim_hook, &logger, 1000);
  (void)ctl->servo_off();
  const auto s2 = sim.run(frames.data(), frames.size(), next, t_end_ns + 500'000'000,
                          &rt::TelemetryLogger::sim_hook, &logger, 1000);
  logger.drain(*ctl);
  out.ticks = s1.ticks + s2.ticks;
  out.status = ctl->status();
  for (std::size_t a = 0; a < 2; ++a) {
    out.plan[a] = ctl->interpolator(a).plan_limits();
    out.interp[a] = ctl->interpolator(a).config();
  }
  logger.close();
  return out;
}

// Commanded/plant TCP pose per tick, in the arm base frame.
struct PoseSeries {
  m::Uniform<P3> pos;
  std::vector<P3> rpy;
};

P3 to_p3(const kin::Vec3& v) {
  return {v.x(), v.y(), v.z()};
}

PoseSeries tcp_series(const kin::ArmModel& model, const std::vector<rt::RtTelemetry>& rows,
                      std::size_t arm, bool plant, double dt) {
  PoseSeries s;
  s.pos.t0 = rows.empty() ? 0.0 : static_cast<double>(rows.front().t_ns) * 1e-9;
  s.pos.dt = dt;
  s.pos.v.reserve(rows.size());
  s.rpy.reserve(rows.size());
  for (const auto& r : rows) {
    const kin::Pose p = kin::fk_tcp(model, plant ? r.q_act[arm] : r.q_cmd[arm]);
    s.pos.v.push_back(to_p3(p.t));
    s.rpy.push_back(to_p3(kin::euler_xyz_from_rotation(p.R)));
  }
  return s;
}

json stats_json(const m::Stats& s, double scale) {
  return {{"mean", s.mean * scale}, {"p95", s.p95 * scale}, {"max", s.max * scale}, {"n", s.n}};
}

struct ArmMetrics {
  bool active = false;
  std::size_t frames = 0;
  json commanded;
  json plant;
  std::vector<double> latency_s;
};

// The frames that count for an arm: its hand engaged (valid target) while in Teleop.
std::vector<std::size_t> active_frames(const Recorder& rec, std::size_t arm, double t0, double dt) {
  std::vector<std::size_t> ks;
  for (std::size_t k = 0; k < rec.ik.size(); ++k) {
    const auto& f = rec.ik[k];
    if (!f.valid[arm]) {
      continue;
    }
    const double t = static_cast<double>(f.frame_time_ns) * 1e-9;
    const auto i = static_cast<std::size_t>(std::max(0.0, std::ceil((t - t0) / dt - 1e-9)));
    if (i < rec.rt.size() && rec.rt[i].state == rt::State::kTeleop) {
      ks.push_back(k);
    }
  }
  return ks;
}

json error_block(const Recorder& rec, const std::vector<std::size_t>& ks, std::size_t arm,
                 const PoseSeries& ps, const m::LatencyOptions& lopt,
                 std::vector<double>* latency_out) {
  std::array<std::vector<double>, 3> pe;
  std::array<std::vector<double>, 3> oe;
  std::vector<double> ft;
  std::vector<P3> des;
  std::vector<P3> at;  // the series at the frames' ticks
  for (std::size_t k : ks) {
    const auto& f = rec.ik[k];
    const double t = static_cast<double>(f.frame_time_ns) * 1e-9;
    // The tick at (or just after) the frame's time: where the arm is commanded to be when
    // the hand is where the frame says.
    std::size_t i = ps.pos.index_at(t);
    if (ps.pos.t0 + static_cast<double>(i) * ps.pos.dt < t - 1e-12 && i + 1 < ps.pos.v.size()) {
      ++i;
    }
    for (std::size_t d = 0; d < 3; ++d) {
      pe[d].push_back(std::abs(ps.pos.v[i][d] - f.pos_des[arm][d]));
      oe[d].push_back(std::abs(m::wrap_pi(ps.rpy[i][d] - f.rpy_des[arm][d])));
    }
    ft.push_back(t);
    des.push_back({f.pos_des[arm][0], f.pos_des[arm][1], f.pos_des[arm][2]});
    at.push_back(ps.pos.v[i]);
  }
  const std::vector<double> lat = m::latency_s(ft, des, ps.pos, lopt);
  if (latency_out != nullptr) {
    *latency_out = lat;
  }
  json j;
  const char* axes[3] = {"x", "y", "z"};
  const char* angles[3] = {"roll", "pitch", "yaw"};
  for (std::size_t d = 0; d < 3; ++d) {
    j["position_error_mm"][axes[d]] = stats_json(m::summarize(pe[d]), 1e3);
    j["orientation_error_deg"][angles[d]] = stats_json(m::summarize(oe[d]), kRad2Deg);
  }
  j["latency_ms"] = stats_json(m::summarize(lat), 1e3);
  // Outside the span of the desired positions over the latency window (tracking_report.hpp).
  j["overshoot_mm"] = stats_json(m::summarize(overshoot_m(ft, des, at, lopt.window_s)), 1e3);
  return j;
}

// --- x-axis sine sweep (seed Fig. 5.15) ----------------------------------------------

struct BodePoint {
  double omega = 0.0;
  double gain_cmd = 0.0;
  double phase_cmd_deg = 0.0;
  double gain_plant = 0.0;
  double phase_plant_deg = 0.0;
  std::uint32_t sup_flags = 0;  // supervisor interventions while measuring
};

struct Sweep {
  std::vector<BodePoint> points;
  m::Bandwidth bw_cmd;
  m::Bandwidth bw_plant;
  std::size_t arm = 0;
  std::size_t axis = 0;
  std::string limited_by;
  std::string error;
};

std::string flag_names(std::uint32_t f) {
  std::string s;
  for (std::size_t b = 0; b < kFlagKinds; ++b) {
    if ((f & (1U << b)) != 0) {
      s += (s.empty() ? "" : ", ") + std::string(kFlagWords[b]);
    }
  }
  return s;
}

// The sweep's hand frames: the right hand held still long enough for the clutch to engage,
// then for each frequency whole periods of a sine along the tracker's x, then held again.
struct SweepInput {
  std::vector<comms::HandFrame> frames;
  std::vector<double> omegas;
  std::vector<std::pair<double, double>> blocks;  // measuring window per frequency
  double t_end_s = 0.0;
};

SweepInput sweep_input(const TeleopConfig& cfg, kin::Hand hand) {
  SweepInput in;
  const ReportConfig& rc = cfg.report;
  const kin::Box& ib = cfg.controller.ik.mapping.interaction_box_mm[kin::index(hand)];
  const kin::Vec3 centre = ib.centre();
  const double dt_frame = rc.sweep_frame_interval_s;
  for (int i = 0; i < rc.sweep_points; ++i) {
    in.omegas.push_back(rc.sweep_omega_min_rad_s *
                        std::pow(rc.sweep_omega_max_rad_s / rc.sweep_omega_min_rad_s,
                                 static_cast<double>(i) / (rc.sweep_points - 1)));
  }
  const double t_start = rc.start_delay_s;
  double t = t_start;
  std::uint64_t seq = 0;
  // Centred in its interaction box, palm down, fingers away from the user.
  auto emit = [&](double tf, double x_mm, double vx_mm_s) {
    comms::HandFrame f;
    f.timestamp_ns = static_cast<std::int64_t>(std::llround(tf * 1e9));
    f.source_timestamp_us = static_cast<std::int64_t>(std::llround(tf * 1e6));
    f.sequence = ++seq;
    f.source_frame_id = static_cast<std::int64_t>(seq);
    comms::HandSample& h = f.hand(hand);
    h.present = true;
    h.tracking_id = 1;
    h.palm_position_mm = {centre.x() + x_mm, centre.y(), centre.z()};
    h.palm_velocity_mm_s = {vx_mm_s, 0.0, 0.0};
    h.palm_normal = {0.0, -1.0, 0.0};
    h.direction = {0.0, 0.0, -1.0};
    h.confidence = 1.0F;
    h.extended_fingers = 5;
    in.frames.push_back(f);
  };
  // The frame clock accumulates dt_frame on purpose: these frame times are the report's
  // input, and its figures are compared to the last digit.
  // Hold still long enough for the clutch to engage.
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter)
  for (; t < t_start + 0.3; t += dt_frame) {
    emit(t, 0.0, 0.0);
  }
  const double a = rc.sweep_amplitude_mm;
  for (double w : in.omegas) {
    const double period = 2.0 * std::numbers::pi / w;
    // Whole periods, so each block ends where the next starts (x = 0).
    const double settle = std::ceil(rc.sweep_settle_s / period) * period;
    const double measure = std::ceil(std::max(rc.sweep_measure_s, 3.0 * period) / period) * period;
    const double t0 = t;
    // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter)
    for (; t < t0 + settle + measure - 1e-12; t += dt_frame) {
      const double ph = w * (t - t0);
      emit(t, a * std::sin(ph), a * w * std::cos(ph));
    }
    in.blocks.emplace_back(t0 + settle, t0 + settle + measure);
  }
  // NOLINTNEXTLINE(clang-analyzer-security.FloatLoopCounter)
  for (double te = t + 0.2; t < te; t += dt_frame) {
    emit(t, 0.0, 0.0);
  }
  in.t_end_s = t;
  return in;
}

// The desired TCP position of one arm per frame (its valid targets), and their times.
struct DesiredSeries {
  std::vector<double> t;
  std::array<std::vector<double>, 3> pos;
};

DesiredSeries desired_series(const Recorder& rec, std::size_t arm) {
  DesiredSeries des;
  for (const auto& f : rec.ik) {
    if (!f.valid[arm]) {
      continue;
    }
    des.t.push_back(static_cast<double>(f.frame_time_ns) * 1e-9);
    for (std::size_t d = 0; d < 3; ++d) {
      des.pos[d].push_back(f.pos_des[arm][d]);
    }
  }
  return des;
}

// The axis the hand's x maps to: the one the desired position moves along the most.
std::size_t moving_axis(const DesiredSeries& des) {
  std::size_t axis = 0;
  double best = -1.0;
  for (std::size_t d = 0; d < 3; ++d) {
    const auto [mn, mx] = std::minmax_element(des.pos[d].begin(), des.pos[d].end());
    if (*mx - *mn > best) {
      best = *mx - *mn;
      axis = d;
    }
  }
  return axis;
}

// Gain and phase of the commanded and plant TCP against the desired one at frequency w,
// from sine fits over the measuring window [ta, tb).
BodePoint bode_point(const Recorder& rec, const DesiredSeries& des, const PoseSeries& cmd,
                     const PoseSeries& plant, std::size_t axis, double w,
                     std::pair<double, double> window) {
  const auto [ta, tb] = window;
  std::vector<double> td;
  std::vector<double> yd;
  for (std::size_t k = 0; k < des.t.size(); ++k) {
    if (des.t[k] >= ta && des.t[k] < tb) {
      td.push_back(des.t[k]);
      yd.push_back(des.pos[axis][k]);
    }
  }
  std::vector<double> tt;
  std::vector<double> yc;
  std::vector<double> yp;
  std::uint32_t flags = 0;
  for (std::size_t i = 0; i < rec.rt.size(); ++i) {
    const double ti = static_cast<double>(rec.rt[i].t_ns) * 1e-9;
    if (ti >= ta && ti < tb) {
      tt.push_back(ti);
      yc.push_back(cmd.pos.v[i][axis]);
      yp.push_back(plant.pos.v[i][axis]);
      flags |= rec.rt[i].sup_flags;
    }
  }
  BodePoint p;
  p.omega = w;
  p.sup_flags = flags;
  if (td.size() >= 4 && tt.size() >= 4) {
    const m::SineFit fd = m::fit_sine(td, yd, w);
    const m::SineFit fc = m::fit_sine(tt, yc, w);
    const m::SineFit fp = m::fit_sine(tt, yp, w);
    if (fd.amplitude > 0.0) {
      p.gain_cmd = fc.amplitude / fd.amplitude;
      p.gain_plant = fp.amplitude / fd.amplitude;
      p.phase_cmd_deg = m::wrap_pi(fc.phase_rad - fd.phase_rad) * kRad2Deg;
      p.phase_plant_deg = m::wrap_pi(fp.phase_rad - fd.phase_rad) * kRad2Deg;
    }
  }
  return p;
}

// The sweep's points, their -3 dB bandwidths and the supervisor limits that acted at
// frequencies up to the commanded bandwidth.
void measure_sweep(const SweepInput& in, const Recorder& rec, const DesiredSeries& des,
                   const PoseSeries& cmd, const PoseSeries& plant, Sweep& sw) {
  std::vector<double> gains_cmd;
  std::vector<double> gains_plant;
  for (std::size_t b = 0; b < in.omegas.size(); ++b) {
    const BodePoint p = bode_point(rec, des, cmd, plant, sw.axis, in.omegas[b], in.blocks[b]);
    sw.points.push_back(p);
    gains_cmd.push_back(p.gain_cmd);
    gains_plant.push_back(p.gain_plant);
  }
  sw.bw_cmd = m::bandwidth_3db(in.omegas, gains_cmd);
  sw.bw_plant = m::bandwidth_3db(in.omegas, gains_plant);
  std::uint32_t binding = 0;
  for (const auto& p : sw.points) {
    if (p.omega <= sw.bw_cmd.omega_rad_s * 1.3) {
      binding |= p.sup_flags;
    }
  }
  sw.limited_by = flag_names(binding);
}

// The x-axis sine sweep: the right hand drives the left arm in mirror mode, the right arm
// in direct mode.
Sweep run_sweep(const TeleopConfig& cfg) {
  Sweep sw;
  const kin::Hand hand = kin::Hand::kRight;
  const kin::MapMode mode = cfg.controller.ik.mapping.mode;
  sw.arm = kin::index(kin::hand_for_arm(mode, kin::Arm::kLeft) == hand ? kin::Arm::kLeft
                                                                       : kin::Arm::kRight);
  const SweepInput in = sweep_input(cfg, hand);
  Recorder rec;
  const RunOutcome run =
      simulate(cfg, in.frames, static_cast<std::int64_t>(in.t_end_s * 1e9), rec, "");
  if (!run.error.empty()) {
    sw.error = run.error;
    return sw;
  }
  const kin::ArmModel& model = cfg.controller.safety.model;
  const double dt = static_cast<double>(cfg.controller.period_ns) * 1e-9;
  const PoseSeries cmd = tcp_series(model, rec.rt, sw.arm, false, dt);
  const PoseSeries plant = tcp_series(model, rec.rt, sw.arm, true, dt);
  const DesiredSeries des = desired_series(rec, sw.arm);
  if (des.t.size() < 10) {
    sw.error = "the sweep's hand never engaged";
    return sw;
  }
  sw.axis = moving_axis(des);
  measure_sweep(in, rec, des, cmd, plant, sw);
  return sw;
}

// --- outputs -------------------------------------------------------------------------

// Every file of the report replaces what had its name (safe_file.hpp): a report directory
// can be a session folder from someone else, whose symlinks must not be written through.
std::optional<std::string> write_frames_csv(const fs::path& path, const Recorder& rec,
                                            const std::vector<std::size_t>& ks, std::size_t arm,
                                            const PoseSeries& cmd, const PoseSeries& plant,
                                            const std::vector<double>& lat) {
  std::ostringstream o;
  o << "t_s";
  for (const char* who : {"des", "cmd", "plant"}) {
    for (const char* c : {"x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"}) {
      o << "," << who << "_" << c;
    }
  }
  for (int j = 1; j <= 6; ++j) {
    o << ",ik_q" << j << "_deg";
  }
  o << ",latency_ms\n";
  char buf[64];
  auto put = [&](double v) {
    std::snprintf(buf, sizeof(buf), ",%.6f", v);
    o << buf;
  };
  for (std::size_t n = 0; n < ks.size(); ++n) {
    const auto& f = rec.ik[ks[n]];
    const double t = static_cast<double>(f.frame_time_ns) * 1e-9;
    std::snprintf(buf, sizeof(buf), "%.6f", t);
    o << buf;
    for (std::size_t d = 0; d < 3; ++d)
      put(f.pos_des[arm][d] * 1e3);
    for (std::size_t d = 0; d < 3; ++d)
      put(f.rpy_des[arm][d] * kRad2Deg);
    for (const PoseSeries* ps : {&cmd, &plant}) {
      std::size_t i = ps->pos.index_at(t);
      if (ps->pos.t0 + static_cast<double>(i) * ps->pos.dt < t - 1e-12 &&
          i + 1 < ps->pos.v.size()) {
        ++i;
      }
      for (std::size_t d = 0; d < 3; ++d)
        put(ps->pos.v[i][d] * 1e3);
      for (std::size_t d = 0; d < 3; ++d) {
        // Unwrap toward the desired angle so the plots do not jump at +-180 deg.
        put((f.rpy_des[arm][d] + m::wrap_pi(ps->rpy[i][d] - f.rpy_des[arm][d])) * kRad2Deg);
      }
    }
    for (std::size_t j = 0; j < 6; ++j)
      put(f.q_target[arm][j] * kRad2Deg);
    put(n < lat.size() ? lat[n] * 1e3 : 0.0);
    o << "\n";
  }
  return app::replace_file(path.string(), o.str());
}

std::optional<std::string> write_ticks_csv(const fs::path& path, const Recorder& rec,
                                           std::size_t arm, const PoseSeries& cmd,
                                           const PoseSeries& plant, int decimation, double t_from,
                                           double t_to) {
  std::ostringstream o;
  o << "t_s";
  for (const char* who : {"cmd", "plant"}) {
    for (const char* c : {"x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"}) {
      o << "," << who << "_" << c;
    }
  }
  for (const char* w : {"q_cmd", "q_act"}) {
    for (int j = 1; j <= 6; ++j) {
      o << "," << w << j << "_deg";
    }
  }
  o << "\n";
  char buf[64];
  auto put = [&](double v) {
    std::snprintf(buf, sizeof(buf), ",%.6f", v);
    o << buf;
  };
  const std::size_t step = static_cast<std::size_t>(std::max(1, decimation));
  for (std::size_t i = 0; i < rec.rt.size(); i += step) {
    const auto& r = rec.rt[i];
    const double t = static_cast<double>(r.t_ns) * 1e-9;
    if (t < t_from || t > t_to) {
      continue;
    }
    std::snprintf(buf, sizeof(buf), "%.6f", t);
    o << buf;
    for (const PoseSeries* ps : {&cmd, &plant}) {
      for (std::size_t d = 0; d < 3; ++d)
        put(ps->pos.v[i][d] * 1e3);
      for (std::size_t d = 0; d < 3; ++d)
        put(ps->rpy[i][d] * kRad2Deg);
    }
    for (std::size_t j = 0; j < 6; ++j)
      put(r.q_cmd[arm][j] * kRad2Deg);
    for (std::size_t j = 0; j < 6; ++j)
      put(r.q_act[arm][j] * kRad2Deg);
    o << "\n";
  }
  return app::replace_file(path.string(), o.str());
}

std::string fmt(double v, int prec = 2) {
  char b[64];
  std::snprintf(b, sizeof(b), "%.*f", prec, v);
  return b;
}

// --- the report, stage by stage ------------------------------------------------------

// The report directory and the recording, bounded by report.max_simulated_ms before
// anything is allocated for the run (the telemetry keeps a row per tick). False: `res`
// says why (exit 3).
bool load_input(const TeleopConfig& cfg, const SimReportRequest& req, comms::Recording& out,
                std::int64_t& t_end_ns, SimReportResult& res) {
  std::error_code ec;
  fs::create_directories(req.report_dir, ec);
  if (ec) {
    res.exit_code = 3;
    res.message = "cannot create " + req.report_dir + ": " + ec.message();
    return false;
  }
  comms::LoadOptions lo;
  lo.validation = cfg.input.validation;
  lo.start_ns = static_cast<std::int64_t>(cfg.report.start_delay_s * 1e9);
  std::string err;
  auto loaded = comms::load_recording(req.recording, lo, &err);
  if (!loaded) {
    res.exit_code = 3;
    res.message = "cannot load " + req.recording + ": " + err;
    return false;
  }
  out = std::move(loaded.value());
  t_end_ns = out.frames.back().timestamp_ns + static_cast<std::int64_t>(cfg.report.tail_s * 1e9);
  // The loader already turned clock jumps into gaps, so this is the stream's real length.
  const double needed_s = static_cast<double>(t_end_ns) * 1e-9;
  if (!(needed_s <= cfg.report.max_simulated_s)) {
    res.exit_code = 3;
    char b[256];
    std::snprintf(b, sizeof(b),
                  "%s needs %.1f s of simulated time (%zu frames over %.1f s), more than "
                  "report.max_simulated_ms = %.0f ms: raise it or shorten the recording",
                  req.recording.c_str(), needed_s, out.frames.size(), out.stats.duration_s(),
                  cfg.report.max_simulated_s * 1e3);
    res.message = b;
    return false;
  }
  return true;
}

// A recording with no accepted hand (wrong format, every hand rejected) has nothing to
// report: false, and `res` says why (exit 6), before anything is simulated.
bool has_hands(const comms::Recording& recording, SimReportResult& res) {
  if (recording.stats.frames_with_left + recording.stats.frames_with_right > 0) {
    return true;
  }
  std::ostringstream why;
  why << recording.path << ": no usable frame, nothing to report: " << recording.frames.size()
      << " frames accepted, none with a hand; " << recording.validation.hands_rejected
      << " hands rejected";
  const char* sep = " (";
  for (std::size_t r = 1; r < comms::kRejectReasonCount; ++r) {
    if (const std::uint64_t n = recording.validation.by_reason[r]; n != 0) {
      why << sep << comms::to_string(static_cast<comms::RejectReason>(r)) << " " << n;
      sep = ", ";
    }
  }
  why << (sep[0] == ',' ? ")" : "") << ", " << recording.stats.parse_errors << " parse errors";
  res.exit_code = 6;
  res.message = why.str();
  return false;
}

// The run as a whole: recording, mode, frame timing, ticks, losses, final state.
json run_json(const TeleopConfig& cfg, const SimReportRequest& req,
              const comms::Recording& recording, const RunOutcome& run, bool ended_in_fault,
              const json& live) {
  json report;
  report["source"] = live.is_null() ? "simulation" : "live session";
  report["recording"] = fs::path(req.recording).filename().string();
  report["mode"] = kin::to_string(cfg.controller.ik.mapping.mode);
  report["frames"] = recording.frames.size();
  report["duration_s"] = recording.stats.duration_s();
  report["frame_interval_ms"] = {
      {"min", static_cast<double>(recording.stats.interval_min_us) * 1e-3},
      {"median", static_cast<double>(recording.stats.interval_median_us) * 1e-3},
      {"max", static_cast<double>(recording.stats.interval_max_us) * 1e-3}};
  report["resyncs"] = recording.stats.resyncs;
  report[live.is_null() ? "simulated_ticks" : "ticks"] = run.ticks;
  // Times the controller saw its input stop (stale) or a hand go (the clock jumps of a
  // recording are gaps, so each shows here).
  report["input_losses"] = run.status.stale_events + run.status.hand_lost_events;
  report["rt_period_us"] = cfg.controller.period_ns / 1000;
  report["final_state"] = rt::to_string(run.status.state);
  report["ended_in_fault"] = ended_in_fault;
  if (!live.is_null()) {  // the plant is the drives themselves: their measured feedback
    report["session"] = live;
    report["plant"] = {{"measured", true}, {"bus", live.value("bus", std::string())}};
    return report;
  }
  // The simulated plant: the deployed topology unless the config says otherwise.
  const hal::SimBusConfig& sim = cfg.sim;
  report["plant"] = {{"exchange_period_ticks", sim.exchange_period_ticks},
                     {"exchange_period_ms", static_cast<double>(sim.exchange_period_ticks) *
                                                static_cast<double>(sim.period_ns) * 1e-6},
                     {"drive_interpolation", hal::to_string(sim.interpolation)},
                     {"transport_delay_ms", cfg.sim_transport_delay_s * 1e3},
                     {"natural_freq_hz", sim.natural_freq_hz}};
  return report;
}

// Per arm: the frames that count, the commanded and plant TCP series, the latencies.
struct ArmFigures {
  std::array<ArmMetrics, 2> am;
  std::array<std::vector<std::size_t>, 2> frames;
  std::array<PoseSeries, 2> cmd;
  std::array<PoseSeries, 2> plant;
};

// Each arm's error and latency blocks into report[arm].
// How many of the arm's IK targets carried each operator warning (kin/warnings.hpp).
json warned_targets_json(const Recorder& rec, std::size_t arm) {
  std::array<std::uint64_t, kin::kWarningBits.size()> singular{};
  std::uint64_t near_limit = 0;
  for (const rt::IkTelemetry& k : rec.ik) {
    const kin::ArmWarnings w = kin::ArmWarnings::unpack(k.warnings[arm]);
    for (std::size_t i = 0; i < singular.size(); ++i) {
      singular[i] += (w.singular & kin::kWarningBits[i]) != 0 ? 1 : 0;
    }
    near_limit += w.near_limit != 0 ? 1 : 0;
  }
  json counts;
  for (std::size_t i = 0; i < singular.size(); ++i) {
    counts[kin::to_string(kin::kWarningBits[i])] = singular[i];
  }
  counts["near_limit"] = near_limit;
  return counts;
}

// The arm's frames split by whether their motion fitted the caps (tracking_report.hpp).
json split_json(const Recorder& rec, const ArmFigures& af, std::size_t a,
                const m::LatencyOptions& lopt) {
  const std::vector<bool> fits = frames_within_caps(rec.rt, rec.ik, a);
  std::array<std::vector<std::size_t>, 2> part;  // within, beyond
  for (std::size_t k : af.frames[a]) {
    part[fits[k] ? 0 : 1].push_back(k);
  }
  json j;
  const char* names[2] = {"within_caps", "beyond_caps"};
  for (std::size_t p = 0; p < 2; ++p) {
    j[names[p]] = {{"frames", part[p].size()},
                   {"commanded", error_block(rec, part[p], a, af.cmd[a], lopt, nullptr)},
                   {"plant", error_block(rec, part[p], a, af.plant[a], lopt, nullptr)}};
  }
  return j;
}

// The catch-up episodes against their non-causal bound.
json catch_up_json(const std::vector<CatchUpEpisode>& eps) {
  std::vector<double> time;
  std::vector<double> ratio;
  double sum_time = 0.0;
  double sum_bound = 0.0;
  json list = json::array();  // [start s, time ms, bound ms]
  for (const CatchUpEpisode& e : eps) {
    list.push_back({e.t_start, e.duration * 1e3, e.bound * 1e3});
    time.push_back(e.duration);
    if (e.bound > 0.0) {
      ratio.push_back(e.duration / e.bound);
      sum_time += e.duration;
      sum_bound += e.bound;
    }
  }
  return {{"episodes", eps.size()},
          {"bounded", ratio.size()},
          {"time_ms", stats_json(m::summarize(time), 1e3)},
          {"ratio_to_bound", stats_json(m::summarize(ratio), 1.0)},
          {"total_ratio_to_bound", sum_bound > 0.0 ? sum_time / sum_bound : 1.0},
          {"list_start_s_time_ms_bound_ms", list}};
}

void arm_figures(const TeleopConfig& cfg, const Recorder& rec, const RunOutcome& run,
                 ArmFigures& af, json& report) {
  const kin::ArmModel& model = cfg.controller.safety.model;
  const double dt = static_cast<double>(cfg.controller.period_ns) * 1e-9;
  m::LatencyOptions lopt;
  lopt.tolerance_m = cfg.report.latency_tolerance_mm * 1e-3;
  lopt.window_s = cfg.report.latency_window_s;
  const double t0 = rec.rt.empty() ? 0.0 : static_cast<double>(rec.rt.front().t_ns) * 1e-9;
  for (std::size_t a = 0; a < 2; ++a) {
    af.frames[a] = active_frames(rec, a, t0, dt);
    ArmMetrics& am = af.am[a];
    am.frames = af.frames[a].size();
    am.active = !af.frames[a].empty();
    json ja;
    ja["driven_by"] = std::string(comms::to_string(kin::hand_for_arm(cfg.controller.ik.mapping.mode,
                                                                     static_cast<kin::Arm>(a)))) +
                      " hand";
    ja["frames_evaluated"] = am.frames;
    if (am.active) {
      af.cmd[a] = tcp_series(model, rec.rt, a, false, dt);
      af.plant[a] = tcp_series(model, rec.rt, a, true, dt);
      ja["commanded"] = error_block(rec, af.frames[a], a, af.cmd[a], lopt, &am.latency_s);
      ja["plant"] = error_block(rec, af.frames[a], a, af.plant[a], lopt, nullptr);
      ja.update(split_json(rec, af, a, lopt));
      ja["catch_up"] = catch_up_json(catch_up_episodes(rec.rt, rec.ik, a, run.interp[a], dt));
      // What the plans aimed at (interp.catch_up_to_rest; ADR 0107).
      ja["catch_up"]["aim"] = run.interp[a].catch_up_to_rest ? "rest" : "line";
    }
    ja["warned_targets"] = warned_targets_json(rec, a);
    report[kArmName[a]] = ja;
  }
}

json interventions_json(const RunOutcome& run) {
  json inter;
  for (std::size_t a = 0; a < 2; ++a) {
    for (std::size_t b = 0; b < kFlagKinds; ++b) {
      inter[kArmName[a]][kFlagKeys[b]] = run.status.interventions[a][b];
    }
  }
  inter["stop_requests"] = run.status.stop_requests;
  return inter;
}

// What held the figures back: frames whose unstretched cubic exceeded a cap (the
// interpolator then slowed the segment down or tracked in catch-up mode), by joint and
// cap. The supervisor never sees these: the plan already respects the caps. held_back
// receives, per arm, the three caps that acted most.
json plan_limits_json(const RunOutcome& run, std::array<std::string, 2>& held_back) {
  json plan_limits;
  for (std::size_t a = 0; a < 2; ++a) {
    const rt::PlanLimitCounts& pl = run.plan[a];
    json jl = {{"segments", pl.segments}, {"stretched", pl.stretched}, {"catch_ups", pl.catch_ups}};
    std::vector<std::pair<std::uint64_t, std::string>> by;
    for (std::size_t j = 0; j < 6; ++j) {
      std::string jn(1, 'J');  // appended: GCC 12 -O3 reports a false -Wrestrict on "J" + string&&
      jn += std::to_string(j + 1);
      jl["acceleration_cap"][jn] = pl.accel_limited[j];
      jl["velocity_cap"][jn] = pl.vel_limited[j];
      if (pl.accel_limited[j] != 0)
        by.emplace_back(pl.accel_limited[j], jn + " acceleration cap");
      if (pl.vel_limited[j] != 0)
        by.emplace_back(pl.vel_limited[j], jn + " velocity cap");
    }
    std::sort(by.begin(), by.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
    for (std::size_t i = 0; i < by.size() && i < 3; ++i) {  // the three that acted most
      held_back[a] +=
          (i == 0 ? "" : ", ") + by[i].second + " (" + std::to_string(by[i].first) + " frames)";
    }
    jl["held_back_by"] = held_back[a];
    plan_limits[kArmName[a]] = jl;
  }
  return plan_limits;
}

// Input rejections per validator reason, and parse errors per status (those that occurred).
json rejections_json(const comms::Recording& recording) {
  json rej;
  for (std::size_t r = 1; r < comms::kRejectReasonCount; ++r) {
    rej[comms::to_string(static_cast<comms::RejectReason>(r))] = recording.validation.by_reason[r];
  }
  for (std::size_t p = 1; p < comms::kParseStatusCount; ++p) {
    const std::uint64_t n = recording.parse_errors[p];
    if (n != 0) {
      rej[std::string("parse_") + comms::to_string(static_cast<comms::ParseStatus>(p))] = n;
    }
  }
  return rej;
}

// The sweep's figures into the report (and bode.csv), or the reason it has none.
void sweep_json(const TeleopConfig& cfg, const SimReportRequest& req, const Sweep& sw,
                json& report) {
  if (!sw.error.empty()) {
    report["bandwidth_error"] = sw.error;
    return;
  }
  report["bandwidth_rad_s"] = sw.bw_cmd.omega_rad_s;
  report["bandwidth"] = {
      {"commanded_rad_s", sw.bw_cmd.omega_rad_s},
      {"commanded_found", sw.bw_cmd.found},
      {"plant_rad_s", sw.bw_plant.omega_rad_s},
      {"plant_found", sw.bw_plant.found},
      {"arm", kArmName[sw.arm]},
      {"axis", std::string(1, "xyz"[sw.axis]) + " (arm base frame; the hand's x)"},
      {"amplitude_mm", cfg.report.sweep_amplitude_mm},
      {"limited_by", sw.limited_by}};
  std::ostringstream bo;
  bo << "omega_rad_s,gain_cmd,phase_cmd_deg,gain_plant,phase_plant_deg,sup_flags\n";
  for (const auto& p : sw.points) {
    bo << p.omega << "," << p.gain_cmd << "," << p.phase_cmd_deg << "," << p.gain_plant << ","
       << p.phase_plant_deg << "," << p.sup_flags << "\n";
  }
  if (auto e = app::replace_file((fs::path(req.report_dir) / "bode.csv").string(), bo.str())) {
    report["bandwidth_error"] = "cannot write bode.csv: " + *e;
  }
}

// frames_<arm>.csv and ticks_<arm>.csv of each driven arm, for the plots. The first file
// that could not be written, if any.
std::optional<std::string> write_arm_csvs(const TeleopConfig& cfg, const SimReportRequest& req,
                                          const Recorder& rec, const ArmFigures& af) {
  for (std::size_t a = 0; a < 2; ++a) {
    if (!af.am[a].active) {
      continue;
    }
    const fs::path dir(req.report_dir);
    if (auto e = write_frames_csv(dir / ("frames_" + std::string(kArmName[a]) + ".csv"), rec,
                                  af.frames[a], a, af.cmd[a], af.plant[a], af.am[a].latency_s)) {
      return e;
    }
    const double tf = static_cast<double>(rec.ik[af.frames[a].front()].frame_time_ns) * 1e-9;
    const double tl = static_cast<double>(rec.ik[af.frames[a].back()].frame_time_ns) * 1e-9;
    if (auto e =
            write_ticks_csv(dir / ("ticks_" + std::string(kArmName[a]) + ".csv"), rec, a, af.cmd[a],
                            af.plant[a], cfg.report.tick_csv_decimation, tf - 0.05, tl + 0.2)) {
      return e;
    }
  }
  return std::nullopt;
}

// Runs the plot script over the report directory; returns the PNGs it wrote. Its other
// output goes to stderr; a failure sets report["plot_error"].
std::vector<std::string> run_plots(const SimReportRequest& req, json& report) {
  std::vector<std::string> plots;
  if (req.plot_script.empty()) {
    return plots;
  }
  const char* plant =
      report.value("source", std::string()) == "live session" ? "measured" : "simulated servo";
  const std::string cmdline =
      "/usr/bin/python3 '" + req.plot_script + "' '" + req.report_dir + "' '" + plant + "' 2>&1";
  if (FILE* p = popen(cmdline.c_str(), "r")) {
    char line[1024];
    while (std::fgets(line, sizeof(line), p) != nullptr) {
      std::string s(line);
      while (!s.empty() && (s.back() == '\n' || s.back() == '\r'))
        s.pop_back();
      if (s.size() > 4 && s.substr(s.size() - 4) == ".png") {
        plots.push_back(fs::path(s).filename().string());
      } else if (!s.empty()) {
        std::fprintf(stderr, "plot_report: %s\n", s.c_str());
      }
    }
    if (pclose(p) != 0) {
      report["plot_error"] = "plot_report.py failed (see stderr)";
    }
  }
  return plots;
}

// The goals on the commanded setpoints (kReportGoals), stated against the figures: the
// tracking goals on the frames whose motion fitted the caps, the catch-up and overshoot
// goals on the rest and on every frame.
json goals_json(const json& report, const ArmFigures& af, std::uint64_t violations) {
  const ReportGoals& g = kReportGoals;
  json goals;
  for (std::size_t a = 0; a < 2; ++a) {
    if (!af.am[a].active) {
      continue;
    }
    const json& arm = report[kArmName[a]];
    const json& c = arm["within_caps"]["commanded"];
    double pmean = 0.0;
    double pmax = 0.0;
    for (const char* ax : {"x", "y", "z"}) {
      pmean = std::max(pmean, c["position_error_mm"][ax]["mean"].get<double>());
      pmax = std::max(pmax, c["position_error_mm"][ax]["max"].get<double>());
    }
    double omean = 0.0;
    for (const char* an : {"roll", "pitch", "yaw"}) {
      omean = std::max(omean, c["orientation_error_deg"][an]["mean"].get<double>());
    }
    const double lmean = c["latency_ms"]["mean"].get<double>();
    const double lmax = c["latency_ms"]["max"].get<double>();
    const double ratio = arm["catch_up"]["total_ratio_to_bound"].get<double>();
    const double over = arm["commanded"]["overshoot_mm"]["max"].get<double>();
    goals[kArmName[a]] = {{"position_mean_le_2mm", pmean <= g.position_mean_max_mm},
                          {"position_max_le_10mm", pmax <= g.position_max_max_mm},
                          {"orientation_mean_le_2deg", omean <= g.orientation_mean_max_deg},
                          {"latency_mean_le_10ms", lmean <= g.latency_mean_max_ms},
                          {"latency_max_le_25ms", lmax <= g.latency_max_max_ms},
                          {"catch_up_le_1.2x_bound", ratio <= g.catch_up_ratio_max},
                          {"overshoot_le_2mm", over <= g.overshoot_max_mm}};
  }
  if (report.contains("bandwidth_rad_s")) {
    goals["bandwidth_ge_30rad_s"] =
        report["bandwidth_rad_s"].get<double>() >= g.bandwidth_min_rad_s;
  }
  goals["no_violations"] = violations == 0;
  return goals;
}

// --- report.md: the same figures for people -----------------------------------------

// The simulated plant in one sentence: which bus topology the figures belong to.
std::string plant_sentence(const TeleopConfig& cfg) {
  const hal::SimBusConfig& sim = cfg.sim;
  const double exchange_ms =
      static_cast<double>(sim.exchange_period_ticks) * static_cast<double>(sim.period_ns) * 1e-6;
  std::ostringstream s;
  s << "Plant: SimBus, ";
  if (sim.exchange_period_ticks > 1) {
    s << "setpoints exchanged every " << sim.exchange_period_ticks << " ticks (" << fmt(exchange_ms)
      << " ms, bus.exchange_period_ticks";
    s << (sim.exchange_period_ticks == hal::kBusExchangeTicks ? ": the deployed CANopen SYNC)"
                                                              : ")");
    s << ", drives interpolating " << hal::to_string(sim.interpolation)
      << " between the targets of two SYNCs, feedback sampled at each SYNC";
  } else {
    s << "an ideal bus: a setpoint and a feedback sample every tick (bus.exchange_period_ticks = "
         "1, not the deployed topology)";
  }
  s << "; " << fmt(cfg.sim_transport_delay_s * 1e3) << " ms transport delay, "
    << fmt(sim.natural_freq_hz, 0) << " Hz servo loop.";
  return s.str();
}

// A live session's source and plant in a paragraph: what ran, and what the report's
// telemetry lacks (rows the logger lost, releases the RT task skipped).
std::string session_sentence(const json& session) {
  std::ostringstream s;
  s << "A live session (`--record`): bus " << session.value("bus", std::string("?")) << ", input `"
    << session.value("input", std::string("?")) << "`, configuration `"
    << session.value("config", std::string("?")) << "`"
    << (session.value("finished", false) ? "" : "; it did not finish (no final counters)")
    << ". Plant: the drives' measured feedback (q_act), not a simulation. Telemetry: "
    << session.value("ticks_lost", 0) << " RT rows lost by the logger, "
    << session.value("releases_skipped", 0)
    << " releases skipped by the RT task (both held from the row before).";
  return s.str();
}

// What the report is about (recording, mode, run) and how its figures are measured.
void md_intro(const TeleopConfig& cfg, const comms::Recording& recording, const RunOutcome& run,
              const json& report, std::ostringstream& md) {
  const bool live = report.contains("session");
  md << (live ? "# Session report: " : "# Simulation report: ")
     << (live ? report["session"].value("dir", std::string())
              : report["recording"].get<std::string>())
     << "\n\n"
     << "Mode " << report["mode"].get<std::string>() << ", " << recording.frames.size()
     << " frames over " << fmt(recording.stats.duration_s()) << " s (frame interval median "
     << fmt(static_cast<double>(recording.stats.interval_median_us) * 1e-3) << " ms, max "
     << fmt(static_cast<double>(recording.stats.interval_max_us) * 1e-3) << " ms), " << run.ticks
     << " RT ticks of " << cfg.controller.period_ns / 1000
     << (live ? " us recorded" : " us in simulated time")
     << ". Final state: " << rt::to_string(run.status.state) << ".\n\n"
     << (live ? session_sentence(report["session"]) : plant_sentence(cfg)) << "\n\n"
     << "Errors are measured at each frame's time between the frame's desired TCP pose (the "
        "mapping's output) and the commanded (supervised setpoint) or plant ("
     << (live ? "measured" : "simulated servo")
     << ") TCP pose, in the arm's base frame. Latency per frame is the seed's measure (Fig. "
        "5.1): the time until the commanded TCP comes within "
     << fmt(cfg.report.latency_tolerance_mm, 1)
     << " mm of the frame's desired position, or its closest approach within "
     << fmt(cfg.report.latency_window_s * 1e3, 0) << " ms.\n\n";
}

// What the arm could follow and what it could not (issue 11 item 5), and its overshoot.
void md_split(const json& arm, std::ostringstream& md) {
  const auto worst = [](const json& b, const char* key, const char* stat) {
    double w = 0.0;
    for (auto it = b[key].begin(); it != b[key].end(); ++it) {
      w = std::max(w, (*it)[stat].get<double>());
    }
    return w;
  };
  md << "| commanded, by frame | frames | latency mean / max [ms] | position mean / max [mm] "
        "| orientation mean [deg] |\n|---|---|---|---|---|\n";
  for (const char* part : {"within_caps", "beyond_caps"}) {
    const json& c = arm[part]["commanded"];
    md << "| " << (part[0] == 'w' ? "motion within the caps" : "beyond the caps (catch-up)")
       << " | " << arm[part]["frames"].get<std::size_t>() << " | " << fmt(c["latency_ms"]["mean"])
       << " / " << fmt(c["latency_ms"]["max"]) << " | "
       << fmt(worst(c, "position_error_mm", "mean")) << " / "
       << fmt(worst(c, "position_error_mm", "max")) << " | "
       << fmt(worst(c, "orientation_error_deg", "mean")) << " |\n";
  }
  const json& cu = arm["catch_up"];
  md << "\nCatch-up (plans aimed "
     << (cu["aim"] == "rest" ? "at each frame's target at rest" : "onto each frame's moving line")
     << ", interp.catch_up_to_rest; ADR 0107): " << cu["episodes"].get<std::size_t>()
     << " episodes, " << fmt(cu["time_ms"]["mean"]) << " ms mean, " << fmt(cu["time_ms"]["max"])
     << " ms max; against the non-causal bound (same caps, whole future known; "
     << cu["bounded"].get<std::size_t>() << " bounded) " << fmt(cu["total_ratio_to_bound"])
     << "x in total, per episode " << fmt(cu["ratio_to_bound"]["mean"]) << "x mean / "
     << fmt(cu["ratio_to_bound"]["p95"])
     << "x p95. Overshoot past the desired path: " << fmt(arm["commanded"]["overshoot_mm"]["max"])
     << " mm commanded, " << fmt(arm["plant"]["overshoot_mm"]["max"]) << " mm plant (max).\n\n";
}

// One table per arm: position, orientation and latency, commanded and plant.
void md_arms(const ArmFigures& af, const json& report, std::ostringstream& md) {
  for (std::size_t a = 0; a < 2; ++a) {
    md << "## " << kArmName[a] << " arm (" << report[kArmName[a]]["driven_by"].get<std::string>()
       << ")\n\n";
    if (!af.am[a].active) {
      md << "No hand drove this arm in this recording.\n\n";
      continue;
    }
    const json& w = report[kArmName[a]]["warned_targets"];
    md << af.am[a].frames << " frames evaluated. Targets with warnings (docs/kinematics.md): "
       << w["cone"].get<std::uint64_t>() << " bounded by the orientation cone, "
       << w["near_limit"].get<std::uint64_t>() << " near a joint's range end, "
       << w["wrist"].get<std::uint64_t>() + w["elbow"].get<std::uint64_t>() +
              w["shoulder"].get<std::uint64_t>()
       << " near a singularity.\n\n"
       << "| measure | commanded mean | commanded max | plant mean | plant max |\n"
       << "|---|---|---|---|---|\n";
    const json& c = report[kArmName[a]]["commanded"];
    const json& p = report[kArmName[a]]["plant"];
    for (const char* ax : {"x", "y", "z"}) {
      md << "| position " << ax << " [mm] | " << fmt(c["position_error_mm"][ax]["mean"]) << " | "
         << fmt(c["position_error_mm"][ax]["max"]) << " | "
         << fmt(p["position_error_mm"][ax]["mean"]) << " | "
         << fmt(p["position_error_mm"][ax]["max"]) << " |\n";
    }
    for (const char* an : {"roll", "pitch", "yaw"}) {
      md << "| " << an << " [deg] | " << fmt(c["orientation_error_deg"][an]["mean"]) << " | "
         << fmt(c["orientation_error_deg"][an]["max"]) << " | "
         << fmt(p["orientation_error_deg"][an]["mean"]) << " | "
         << fmt(p["orientation_error_deg"][an]["max"]) << " |\n";
    }
    md << "| latency [ms] (p95 " << fmt(c["latency_ms"]["p95"]) << " / "
       << fmt(p["latency_ms"]["p95"]) << ") | " << fmt(c["latency_ms"]["mean"]) << " | "
       << fmt(c["latency_ms"]["max"]) << " | " << fmt(p["latency_ms"]["mean"]) << " | "
       << fmt(p["latency_ms"]["max"]) << " |\n\n";
    md_split(report[kArmName[a]], md);
  }
}

void md_sweep(const TeleopConfig& cfg, const Sweep& sw, std::ostringstream& md) {
  md << "## x-axis frequency response (seed Fig. 5.15)\n\n"
     << "Sine sweep of the right hand along the tracker's x, amplitude "
     << fmt(cfg.report.sweep_amplitude_mm, 1) << " mm, " << cfg.report.sweep_points
     << " frequencies from " << fmt(cfg.report.sweep_omega_min_rad_s, 1) << " to "
     << fmt(cfg.report.sweep_omega_max_rad_s, 0) << " rad/s, frames every "
     << fmt(cfg.report.sweep_frame_interval_s * 1e3, 1) << " ms, measured on the "
     << kArmName[sw.arm] << " arm.\n\n"
     << "- commanded: -3 dB at " << fmt(sw.bw_cmd.omega_rad_s, 1) << " rad/s"
     << (sw.bw_cmd.found ? "" : " (not reached: gain stays above -3 dB up to here)") << "\n"
     << "- plant: -3 dB at " << fmt(sw.bw_plant.omega_rad_s, 1) << " rad/s"
     << (sw.bw_plant.found ? "" : " (not reached)") << "\n"
     << "- supervisor limits acting up to the commanded bandwidth: "
     << (sw.limited_by.empty() ? "none" : sw.limited_by) << "\n\n";
}

// The audit, the supervisor's interventions and the input rejections.
void md_safety(const SafetyAudit& audit, std::uint64_t violations, const RunOutcome& run,
               const json& rej, std::ostringstream& md) {
  md << "## Safety\n\n"
     << "Independent audit of " << audit.ticks_checked()
     << " commanded ticks (joint ranges, velocity and acceleration caps, zones, inter-arm "
        "distance, cell box, TCP speed): "
     << violations << " violations"
     << (audit.first().empty() ? "" : " (first: " + audit.first() + ")")
     << "; closest approach between the arms " << fmt(audit.min_distance_m() * 1e3, 1)
     << " mm.\n\nSupervisor interventions (ticks on which each acted):\n\n"
     << "| kind | left | right |\n|---|---|---|\n";
  for (std::size_t b = 0; b < kFlagKinds; ++b) {
    md << "| " << kFlagKeys[b] << " | " << run.status.interventions[0][b] << " | "
       << run.status.interventions[1][b] << " |\n";
  }
  md << "\nInput rejections: ";
  std::string rj;
  for (auto it = rej.begin(); it != rej.end(); ++it) {
    if (it.value().get<std::uint64_t>() != 0) {
      rj += (rj.empty() ? "" : ", ") + it.key() + " " +
            std::to_string(it.value().get<std::uint64_t>());
    }
  }
  md << (rj.empty() ? "none" : rj) << ".\n\n";
}

void md_plan_limits(const RunOutcome& run, const std::array<std::string, 2>& held_back,
                    std::ostringstream& md) {
  md << "## Limits that shaped the motion\n\n"
     << "Frames whose cubic segment, planned over the frame interval, would have exceeded a "
        "joint's velocity or acceleration cap (the interpolator slowed the segment down, all "
        "joints together, or tracked the target in catch-up mode; ADR 0046). These caps are "
        "what holds the error and latency figures back on fast hand motion.\n\n"
     << "| arm | segments | stretched | catch-up | limiting joint and cap "
        "|\n|---|---|---|---|---|\n";
  for (std::size_t a = 0; a < 2; ++a) {
    const rt::PlanLimitCounts& pl = run.plan[a];
    md << "| " << kArmName[a] << " | " << pl.segments << " | " << pl.stretched << " | "
       << pl.catch_ups << " | " << (held_back[a].empty() ? "none" : held_back[a]) << " |\n";
  }
}

void md_goals(const json& goals, const std::array<std::string, 2>& held_back,
              std::ostringstream& md) {
  md << "\n## Goals (commanded setpoints)\n\n";
  for (auto it = goals.begin(); it != goals.end(); ++it) {
    if (it.value().is_boolean()) {
      md << "- " << it.key() << ": " << (it.value().get<bool>() ? "met" : "NOT met") << "\n";
    } else {
      for (auto g = it.value().begin(); g != it.value().end(); ++g) {
        md << "- " << it.key() << " " << g.key() << ": "
           << (g.value().get<bool>() ? "met" : "NOT met");
        const std::size_t a = it.key() == "left" ? 0 : 1;
        if (!g.value().get<bool>() && !held_back[a].empty()) {
          md << " (held back by the " << kArmName[a] << " arm's " << held_back[a] << ")";
        }
        if (!g.value().get<bool>() &&
            (g.key() == "catch_up_le_1.2x_bound" || g.key() == "overshoot_le_2mm")) {
          // The two goals on the frames beyond the caps pull against each other (ADR 0107).
          md << "; no causal plan can meet this and "
             << (g.key() == "overshoot_le_2mm" ? "catch_up_le_1.2x_bound" : "overshoot_le_2mm")
             << " on every input (ADR 0107)";
        }
        md << "\n";
      }
    }
  }
}

void md_plots(const std::vector<std::string>& plots, std::ostringstream& md) {
  if (!plots.empty()) {
    md << "\n## Plots\n\n";
    for (const auto& p : plots) {
      md << "![" << p << "](" << p << ")\n";
    }
  }
}

// Everything the report measured, gathered for report.json and report.md.
struct Figures {
  ArmFigures arms;
  std::array<std::string, 2> held_back;
  Sweep sweep;
  std::vector<std::string> plots;
};

std::optional<std::string> write_report_md(const TeleopConfig& cfg, const SimReportRequest& req,
                                           const comms::Recording& recording, const RunOutcome& run,
                                           const SafetyAudit& audit, std::uint64_t violations,
                                           const Figures& fig, const json& report) {
  std::ostringstream md;
  md_intro(cfg, recording, run, report, md);
  md_arms(fig.arms, report, md);
  if (report.contains("bandwidth_rad_s")) {
    md_sweep(cfg, fig.sweep, md);
  }
  md_grippers(report["grippers"], md);
  md_safety(audit, violations, run, report["rejections"], md);
  md_plan_limits(run, fig.held_back, md);
  md_goals(report["goals"], fig.held_back, md);
  md_plots(fig.plots, md);
  return app::replace_file((fs::path(req.report_dir) / "report.md").string(), md.str());
}

// The console line and the exit code of a written report.
void set_outcome(const SimReportRequest& req, const Figures& fig, SimReportResult& res) {
  std::ostringstream msg;
  msg << "report written to " << req.report_dir << " (report.json, report.md, report.html, "
      << fig.plots.size() << " plots); violations " << res.violations;
  res.message = msg.str();
  const bool evaluated = fig.arms.am[0].active || fig.arms.am[1].active;
  if (!evaluated) {
    res.message += "; but no frame was evaluated: no hand engaged either arm's clutch";
  }
  if (res.violations != 0) {
    res.exit_code = 5;
  } else if (res.ended_in_fault) {
    res.exit_code = 4;
  } else if (!evaluated) {
    res.exit_code = 6;
  }
}

// The figures of a run, however it came about (`live`: null for a simulation, else what
// the session was), into report.json and report.md; `rec` and `run` as the run left them.
SimReportResult write_report(const TeleopConfig& cfg, const SimReportRequest& req,
                             const comms::Recording& recording, const Recorder& rec,
                             const RunOutcome& run, const SafetyAudit& audit, const json& live) {
  SimReportResult res;
  const bool faulted = std::any_of(rec.rt.begin(), rec.rt.end(), [](const rt::RtTelemetry& r) {
    return r.state == rt::State::kFault;
  });
  // A simulation should never fault; a live session may have, and been reset by its
  // operator (an e-stop is part of a session): there only the final state is its outcome.
  res.ended_in_fault = run.status.state == rt::State::kFault || (live.is_null() && faulted);
  json report = run_json(cfg, req, recording, run, res.ended_in_fault, live);
  report["faulted_during_run"] = faulted;
  Figures fig;
  arm_figures(cfg, rec, run, fig.arms, report);
  report["interventions"] = interventions_json(run);
  report["plan_limits"] = plan_limits_json(run, fig.held_back);
  report["rejections"] = rejections_json(recording);
  report["grippers"] = grippers_json(cfg.controller.gripper.enabled, rec.rt, rec.events);
  report["violations"] = audit.violations();
  report["audit"] = {{"ticks_checked", audit.ticks_checked()},
                     {"min_arm_distance_m", audit.min_distance_m()},
                     {"first_violation", audit.first()}};
  res.violations = audit.total();
  if (cfg.report.sweep && live.is_null()) {  // the sweep is a simulation of its own
    fig.sweep = run_sweep(cfg);
    sweep_json(cfg, req, fig.sweep, report);
  }
  // A report that cannot be written is not a report (exit 3); report.html is a warning.
  const auto cannot_write = [&](const std::string& e) {
    res.exit_code = 3;
    res.message = "cannot write the report: " + e;
    return res;
  };
  if (auto e = write_arm_csvs(cfg, req, rec, fig.arms)) {
    return cannot_write(*e);
  }
  fig.plots = run_plots(req, report);
  report["plots"] = fig.plots;
  report["goals"] = goals_json(report, fig.arms, res.violations);
  if (auto e = app::replace_file((fs::path(req.report_dir) / "report.json").string(),
                                 report.dump(2) + "\n")) {
    return cannot_write(*e);
  }
  if (auto e = write_report_md(cfg, req, recording, run, audit, res.violations, fig, report)) {
    return cannot_write(*e);
  }
  // The run played back in the operator page's view (report_html.hpp): without it the
  // report stands, so a file that cannot be written is a warning.
  const ReportHtml html{req.report_dir, report, report_frames(cfg, rec.rt, rec.ik), fig.plots};
  if (auto e = write_report_html(cfg, html, res.warnings)) {
    res.warnings.push_back(*e);
  }
  set_outcome(req, fig, res);
  return res;
}

SimReportResult run_report(const TeleopConfig& cfg, const SimReportRequest& req) {
  SimReportResult res;
  comms::Recording recording;
  std::int64_t t_end = 0;
  if (!load_input(cfg, req, recording, t_end, res) || !has_hands(recording, res)) {
    return res;
  }
  Recorder rec;
  SafetyAudit audit(cfg.controller);
  rec.audit = &audit;
  rec.rt.reserve(static_cast<std::size_t>(t_end / cfg.controller.period_ns) + 10000);
  const RunOutcome run = simulate(cfg, recording.frames, t_end, rec, req.telemetry_csv);
  if (!run.error.empty()) {
    res.exit_code = 3;
    res.message = run.error;
    return res;
  }
  return write_report(cfg, req, recording, rec, run, audit, json());
}

// The audit over the rows as recorded: consecutive ticks are consecutive setpoints; a row
// the logger lost breaks the chain (nothing is derived across the hole).
void audit_rows(const std::vector<rt::RtTelemetry>& rows, SafetyAudit& audit) {
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (i > 0 && rows[i].tick != rows[i - 1].tick + 1) {
      audit.restart();
    }
    audit.add(rows[i]);
  }
}

// What the report says of the session itself (report.json "session").
json session_info(const AnalyseRequest& req, const RecordedSession& ses, const GridHoles& holes) {
  const std::string& dir = req.session_dir;
  fs::path name = fs::path(dir).lexically_normal();
  if (name.filename().empty()) {  // "DIR/"
    name = name.parent_path();
  }
  return {{"dir", name.filename().string()},
          {"bus", ses.bus},
          {"input", ses.input},
          {"config", req.config_file},
          {"started_unix_s", ses.started_unix_s},
          {"finished", ses.finished},
          {"rows", ses.tel.rt.size()},
          {"ticks_lost", holes.ticks_lost},
          {"releases_skipped", holes.releases_skipped}};
}

// The recorded frames, for the report's frame figures and rejections (the validator run
// again over what it saw live).
bool load_frames(const TeleopConfig& cfg, const std::string& path, comms::Recording& out,
                 SimReportResult& res) {
  comms::LoadOptions lo;
  lo.validation = cfg.input.validation;
  lo.follow_links = false;  // the session folder may be someone else's (ADR 0108)
  std::string err;
  auto loaded = comms::load_recording(path, lo, &err);
  if (!loaded) {
    res.exit_code = 3;
    res.message = "cannot load " + path + ": " + err;
    return false;
  }
  out = std::move(loaded.value());
  return true;
}

SimReportResult analyse(const TeleopConfig& cfg, const AnalyseRequest& areq) {
  SimReportResult res;
  RecordedSession ses;
  if (auto e = load_session(areq.session_dir, ses)) {
    res.exit_code = 3;
    res.message = *e;
    return res;
  }
  if (ses.tel.rt.empty()) {
    res.exit_code = 3;
    res.message = areq.session_dir + ": the telemetry has no RT rows";
    return res;
  }
  if (auto e = check_tick_grid(ses.tel.rt, cfg.controller.period_ns)) {
    res.exit_code = 3;
    res.message = (fs::path(areq.session_dir) / "telemetry.csv").string() + ": " + *e;
    return res;
  }
  SimReportRequest req;
  req.recording = ses.frames_file;
  req.report_dir = areq.session_dir;
  req.plot_script = areq.plot_script;
  comms::Recording recording;
  if (!load_frames(cfg, req.recording, recording, res) || !has_hands(recording, res)) {
    return res;
  }
  SafetyAudit audit(cfg.controller);
  audit_rows(ses.tel.rt, audit);
  GridHoles holes;
  Recorder rec;
  rec.rt = on_tick_grid(ses.tel.rt, cfg.controller.period_ns, holes);
  rec.ik = std::move(ses.tel.ik);
  rec.events = std::move(ses.tel.events);
  RunOutcome run;
  run.status = ses.status;  // the counters (zero when the session did not finish)
  run.status.state = ses.finished ? ses.status.state : ses.tel.rt.back().state;
  run.plan = ses.plan;
  run.interp.fill(rt::interpolator_config(cfg.controller));
  run.ticks = ses.tel.rt.size();
  return write_report(cfg, req, recording, rec, run, audit, session_info(areq, ses, holes));
}

}  // namespace

SimReportResult run_session_analysis(const TeleopConfig& cfg, const AnalyseRequest& req) {
  try {
    return analyse(cfg, req);
  } catch (const std::bad_alloc&) {
    SimReportResult res;
    res.exit_code = 3;
    res.message = "out of memory analysing " + req.session_dir;
    return res;
  }
}

SimReportResult run_sim_report(const TeleopConfig& cfg, const SimReportRequest& req) {
  // report.max_simulated_ms bounds what a recording can ask for; this is the backstop for
  // a host that has less memory than that needs: a clear error, never an abort.
  try {
    return run_report(cfg, req);
  } catch (const std::bad_alloc&) {
    SimReportResult res;
    res.exit_code = 3;
    res.message = "out of memory simulating " + req.recording +
                  " (lower report.max_simulated_ms or shorten the recording)";
    return res;
  }
}

}  // namespace c3::teleop
