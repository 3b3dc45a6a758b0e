#include "c3/rt/ik_step.hpp"

#include <algorithm>
#include <cmath>

#include "c3/kin/fk.hpp"
#include "c3/kin/ik.hpp"
#include "c3/kin/orientation.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::rt {
namespace {

kin::HandInput to_input(const comms::HandSample& h, std::int64_t t_ns) noexcept {
  kin::HandInput in;
  in.palm_position_mm = h.palm_position_mm;
  in.palm_velocity_mm_s = h.palm_velocity_mm_s;
  in.palm_normal = h.palm_normal;
  in.direction = h.direction;
  in.timestamp_ns = t_ns;
  return in;
}

}  // namespace

const char* to_string(IkArmStatus s) noexcept {
  switch (s) {
    case IkArmStatus::kIdle: return "idle";
    case IkArmStatus::kConfirming: return "confirming";
    case IkArmStatus::kEngaged: return "engaged";
    case IkArmStatus::kHoldIkFailed: return "hold_ik_failed";
    case IkArmStatus::kMapFailed: return "map_failed";
    case IkArmStatus::kDisengaged: return "disengaged";
  }
  return "unknown";
}

ConfigError IkStepConfig::validate() const noexcept {
  for (ConfigError e : {cell.validate(), mapping.validate(), selector.validate(), dls.validate(),
                        params::check_ranges(kIkStepParams, *this)}) {
    if (!e.ok()) {
      return e;
    }
  }
  if (!(min_confidence >= 0.0F && min_confidence <= 1.0F)) {
    return ConfigError::bad("input.validation.min_confidence", "must be in [0, 1]");
  }
  if (!(catch_up_segment_s >= nominal_segment_s)) {
    return ConfigError::bad(params::key(kIkStepParams, "ik.catch_up_segment_ms"),
                            "must be >= ik.nominal_segment_ms");
  }
  return ConfigError::none();
}

IkStep::IkStep(const IkStepConfig& cfg, const kin::ArmModel& model, double min_segment_s,
               double max_segment_s) noexcept
    : cfg_(cfg),
      model_(model),
      cell_(kin::make_cell(cfg.cell, model)),
      min_segment_s_(min_segment_s),
      max_segment_s_(max_segment_s),
      mapper_{kin::HandMapper(cfg.mapping, cell_, kin::Arm::kLeft),
              kin::HandMapper(cfg.mapping, cell_, kin::Arm::kRight)},
      selector_{kin::BranchSelector(model, cfg.selector), kin::BranchSelector(model, cfg.selector)},
      dls_(model, cfg.dls),
      warn_thr_(kin::warning_thresholds(model, cfg.dls, cfg.warn_limit_margin)) {}

void IkStep::disengage(std::size_t a) noexcept {
  ArmState& s = arm_[a];
  s.engaged = false;
  s.confirm = 0;
  s.failures = 0;
  s.status = IkArmStatus::kIdle;
  s.warnings = kin::ArmWarnings{};
  mapper_[a].reset();
  selector_[a].reset();
}

IkStep::FrameTiming IkStep::measure_interval(std::int64_t timestamp_ns) noexcept {
  // `interval`: the measured time since the previous frame (clamped), for the end velocity
  // (displacement / interval). `segment`: the planned segment duration, the median of the
  // last kIntervalHistory measured intervals, so one late frame does not make the arm take
  // that long to catch up (tracker intervals are irregular: median 9 ms, peaks about 3x;
  // ADR 0046).
  double interval = cfg_.nominal_segment_s;
  if (have_frame_) {
    interval = static_cast<double>(timestamp_ns - last_frame_ns_) * 1e-9;
  }
  if (!(interval >= min_segment_s_)) {
    interval = min_segment_s_;  // also catches non-monotonic timestamps
  }
  if (interval > max_segment_s_) {
    interval = max_segment_s_;
  }
  if (have_frame_) {
    intervals_[interval_next_ % intervals_.size()] = interval;
    ++interval_next_;
  }
  FrameTiming ft{interval, interval};
  if (cfg_.median_segment && interval_next_ > 0) {
    ft.segment_s = median_interval();
  }
  last_frame_ns_ = timestamp_ns;
  have_frame_ = true;
  return ft;
}

double IkStep::median_interval() const noexcept {
  const std::size_t n = std::min<std::size_t>(interval_next_, intervals_.size());
  // Insertion sort of at most kIntervalHistory values (std::sort's inlined introsort
  // trips GCC 12's -Warray-bounds under ASan on this tiny array).
  std::array<double, kIntervalHistory> sorted{};
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t k = i;
    for (; k > 0 && sorted[k - 1] > intervals_[i]; --k) {
      sorted[k] = sorted[k - 1];
    }
    sorted[k] = intervals_[i];
  }
  return n % 2 == 1 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
}

bool usable_sample(const comms::HandSample& hs, float min_confidence) noexcept {
  return hs.present && hs.confidence >= min_confidence && finite3(hs.palm_position_mm) &&
         finite3(hs.palm_velocity_mm_s) && finite3(hs.palm_normal) && finite3(hs.direction);
}

void IkStep::emit(EventSink* events, EventKind kind, std::size_t arm, std::int64_t tick,
                  std::int64_t now_ns, double value, std::uint8_t joint, double limit) noexcept {
  if (events == nullptr) {
    return;
  }
  Event e;
  e.tick = tick;
  e.t_ns = now_ns;
  e.kind = kind;
  e.arm = static_cast<std::uint8_t>(arm);
  e.value = value;
  e.joint = joint;
  e.limit = limit;
  events->emit(e);
}

bool IkStep::clutch(std::size_t a, const kin::HandInput& in, const JointVec& q_cmd) noexcept {
  ArmState& s = arm_[a];
  s.status = IkArmStatus::kConfirming;
  s.confirm = norm(in.palm_velocity_mm_s) <= cfg_.confirm_max_speed_mm_s ? s.confirm + 1 : 0;
  if (s.confirm < cfg_.confirm_frames) {
    return false;
  }
  // Clutch: the hand's pose now <-> the arm's commanded pose now.
  kin::Pose tcp_ref = kin::fk_tcp(model_, q_cmd);
  // An arm that came to rest just outside its safe box (a stop overshoots the last
  // target) is re-engaged with its reference moved onto the box: a small, rate-limited
  // approach instead of an arm that can never be engaged again. Whether clamp() moved it
  // is not needed: the distance it moved it decides.
  const kin::Vec3 before = tcp_ref.t;
  (void)cfg_.mapping.safe_box[a].clamp(tcp_ref.t);
  if ((tcp_ref.t - before).norm() > cfg_.capture_tolerance_m ||
      mapper_[a].capture(in, tcp_ref) != kin::MapStatus::kOk) {
    ++s.counters.map_failures;
    s.status = IkArmStatus::kMapFailed;
    s.confirm = 0;
    return false;
  }
  selector_[a].reset();
  selector_[a].seed(kin::branch_of(model_, q_cmd));
  s.q_last = q_cmd;
  s.have_prev = false;
  s.engaged = true;
  s.failures = 0;
  ++s.counters.engaged;
  return true;
}

bool IkStep::solve_arm(std::size_t a, const kin::HandInput& in, const FrameTiming& ft,
                       ArmSolution& sol, IkTelemetry& tel) noexcept {
  ArmState& s = arm_[a];
  const auto mapped = mapper_[a].map(in);
  if (!mapped.ok()) {
    ++s.counters.map_failures;
    return false;
  }
  const kin::MappedTarget& mt = mapped.value();
  s.tilt_limited = mt.tilt_limited;
  if (mt.tilt_limited) {
    ++s.counters.tilt_limited;
  }
  for (std::size_t i = 0; i < 3; ++i) {
    tel.pos_des[a][i] = mt.pose.t[static_cast<Eigen::Index>(i)];
  }
  const kin::Vec3 rpy = kin::euler_xyz_from_rotation(mt.pose.R);
  for (std::size_t i = 0; i < 3; ++i) {
    tel.rpy_des[a][i] = rpy[static_cast<Eigen::Index>(i)];
  }
  kin::IkResult ik;
  // solve_ik's status only summarises `ik` (no branch valid, or the pose out of reach):
  // the selector sees the same from the candidates and says why it found none.
  (void)kin::solve_ik(model_, mt.pose, s.q_last, ik);
  auto sel = selector_[a].select(ik, s.q_last, ft.segment_s);
  if (!sel.ok() && sel.error() == kin::SelectStatus::kUnreachable) {
    // A jump the joints cannot make within one frame (the hand moved faster than the arm
    // can follow): keep the branch the joints can reach soonest; the interpolator and the
    // supervisor cap the speed, so the arm follows as fast as it may.
    sel = selector_[a].select(ik, s.q_last, cfg_.catch_up_segment_s);
  }
  if (!sel.ok()) {
    ++s.counters.ik_failures;
    sol.select_error = sel.error();
    return false;
  }
  sol.q = sel.value().q;
  if (sel.value().branch_changed) {
    ++s.counters.branch_changes;
  }
  sol.qd = end_velocity(a, sol.q, mt.twist, ft.interval_s);
  return true;
}

JointVec IkStep::end_velocity(std::size_t a, const JointVec& q_t, const kin::Vec6& twist,
                              double interval_s) const noexcept {
  // The DLS joint velocity of the hand's twist, blended with the finite difference of
  // consecutive targets (consistent with the positions by construction; the tracker's
  // velocity is filtered and its angular rate noisy).
  const ArmState& s = arm_[a];
  JointVec dls_qd{};
  bool have_dls = false;
  if (cfg_.dls_weight > 0.0) {
    const auto d = dls_.solve(q_t, twist);
    if (d.ok()) {
      dls_qd = d.value().qd;
      have_dls = true;
    }
  }
  const double w = have_dls ? cfg_.dls_weight : 0.0;
  JointVec qd_t{};
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const double fd = s.have_prev ? (q_t[j] - s.q_last[j]) / interval_s : 0.0;
    qd_t[j] = cfg_.end_velocity_gain * (w * dls_qd[j] + (1.0 - w) * fd);
  }
  return qd_t;
}

void IkStep::commit_arm(std::size_t a, bool ok, const ArmSolution& sol, JointTarget& out,
                        IkTelemetry& tel) noexcept {
  ArmState& s = arm_[a];
  if (ok) {
    s.failures = 0;
    s.status = IkArmStatus::kEngaged;
  } else {
    ++s.failures;
    s.status =
        s.failures > cfg_.max_hold_failures ? IkArmStatus::kDisengaged : IkArmStatus::kHoldIkFailed;
  }
  if (s.status == IkArmStatus::kDisengaged) {
    disengage(a);
    s.status = IkArmStatus::kDisengaged;
    return;
  }
  s.have_prev = true;
  s.q_last = sol.q;
  out.arm[a].valid = true;
  out.arm[a].q = sol.q;
  out.arm[a].qd = sol.qd;
  tel.valid[a] = true;
  tel.q_target[a] = sol.q;
  tel.qd_target[a] = sol.qd;
}

void IkStep::process_arm(std::size_t a, const comms::HandFrame& frame, const RtPublished& rt,
                         std::int64_t now_ns, const FrameTiming& ft, JointTarget& out,
                         IkTelemetry& tel, EventSink* events) noexcept {
  ArmState& s = arm_[a];
  const kin::Hand h = kin::hand_for_arm(cfg_.mapping.mode, static_cast<kin::Arm>(a));
  const comms::HandSample& hs = frame.hands[kin::index(h)];
  const bool usable = usable_sample(hs, cfg_.min_confidence);
  // Only a commanded arm engages (per-arm servo), and none in a move-home: its commanded
  // pose is still moving.
  const bool allowed = (rt.state == State::kStandby || rt.state == State::kTeleop) &&
                       rt.arm_active[a] && !rt.arm_moving[a];
  if (!usable || !allowed) {
    if (s.engaged) {
      emit(events, EventKind::kHandLost, a, rt.tick, now_ns);
    }
    disengage(a);
    s.tracking_id = usable ? hs.tracking_id : -1;
    s.acquisition = hs.acquisition;
    return;
  }
  // A new track id, or the validator's re-acquisition counter moving (gap, swap,
  // reconnect): the hand is a new one and the clutch must capture again.
  if (hs.tracking_id != s.tracking_id || hs.acquisition != s.acquisition) {
    if (s.engaged) {
      emit(events, EventKind::kHandLost, a, rt.tick, now_ns, static_cast<double>(hs.tracking_id));
    }
    disengage(a);
    s.tracking_id = hs.tracking_id;
    s.acquisition = hs.acquisition;
  }
  const kin::HandInput in = to_input(hs, frame.timestamp_ns);
  if (!s.engaged) {
    if (!clutch(a, in, rt.q_cmd[a])) {
      return;
    }
    emit(events, EventKind::kClutch, a, rt.tick, now_ns, 0.0,
         static_cast<std::uint8_t>(kin::index(h)));
  }
  ArmSolution sol;
  sol.q = s.q_last;
  const bool ok = solve_arm(a, in, ft, sol, tel);
  if (!ok && s.failures == 0 && sol.select_error != kin::SelectStatus::kOk) {
    emit(events, EventKind::kIkFailed, a, rt.tick, now_ns, static_cast<double>(sol.select_error));
  }
  if (!ok) {
    sol.q = s.q_last;  // hold the previous target at zero end velocity
    sol.qd = JointVec{};
  }
  commit_arm(a, ok, sol, out, tel);
  warn_arm(a, out, rt, now_ns, tel, events);
}

void IkStep::warn_arm(std::size_t a, const JointTarget& out, const RtPublished& rt,
                      std::int64_t now_ns, IkTelemetry& tel, EventSink* events) noexcept {
  ArmState& s = arm_[a];
  if (!out.arm[a].valid) {
    s.warnings = kin::ArmWarnings{};
    return;
  }
  kin::ArmWarnings w = kin::arm_warnings(model_, out.arm[a].q, warn_thr_);
  if (s.tilt_limited) {
    w.singular = static_cast<std::uint8_t>(w.singular | kin::kWarnCone);
  }
  tel.warnings[a] = w.packed();
  const auto started_singular =
      static_cast<std::uint8_t>(w.singular & ~s.warnings.singular & ~kin::kWarnCone);
  if (started_singular != 0) {
    emit(events, EventKind::kNearSingularity, a, rt.tick, now_ns, started_singular);
  }
  const auto started_limit = static_cast<std::uint8_t>(w.near_limit & ~s.warnings.near_limit);
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if ((started_limit & (1U << j)) != 0) {
      const double q = out.arm[a].q[j];
      const double lo = model_.limits.q_min[j];
      const double hi = model_.limits.q_max[j];
      emit(events, EventKind::kNearLimit, a, rt.tick, now_ns, q, static_cast<std::uint8_t>(j),
           q - lo < hi - q ? lo : hi);
    }
  }
  s.warnings = w;
}

void IkStep::process(const comms::HandFrame& frame, const RtPublished& rt, std::int64_t now_ns,
                     JointTarget& out, IkTelemetry& tel, EventSink* events) noexcept {
  ++frames_;
  const FrameTiming ft = measure_interval(frame.timestamp_ns);
  if (rt.epoch != epoch_) {
    // A new engagement session (the RT task re-entered Standby): every clutch re-captures.
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      disengage(a);
    }
    epoch_ = rt.epoch;
  }
  out = JointTarget{};
  out.seq = ++seq_;
  out.frame_seq = frame.sequence;
  out.frame_time_ns = frame.timestamp_ns;
  out.segment_s = ft.segment_s;
  out.epoch = epoch_;
  tel = IkTelemetry{};
  tel.frame_time_ns = frame.timestamp_ns;
  tel.frame_seq = frame.sequence;
  tel.target_seq = out.seq;
  tel.segment_s = out.segment_s;
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    process_arm(a, frame, rt, now_ns, ft, out, tel, events);
    tel.status[a] = static_cast<std::uint8_t>(arm_[a].status);
  }
  out.produced_ns = now_ns;
}

}  // namespace c3::rt
