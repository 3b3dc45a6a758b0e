#include "c3/rt/ik_step.hpp"

#include <algorithm>
#include <cmath>

#include "c3/kin/fk.hpp"
#include "c3/kin/ik.hpp"
#include "c3/kin/orientation.hpp"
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

double speed(const comms::Vec3d& v) noexcept {
  return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

bool finite3(const comms::Vec3d& v) noexcept {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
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
      mapper_{kin::HandMapper(cfg.mapping, cell_, cfg::Arm::kLeft),
              kin::HandMapper(cfg.mapping, cell_, cfg::Arm::kRight)},
      selector_{kin::BranchSelector(model, cfg.selector), kin::BranchSelector(model, cfg.selector)},
      dls_(model, cfg.dls) {}

void IkStep::disengage(std::size_t a) noexcept {
  ArmState& s = arm_[a];
  s.engaged = false;
  s.confirm = 0;
  s.failures = 0;
  s.status = IkArmStatus::kIdle;
  mapper_[a].reset();
  selector_[a].reset();
}

void IkStep::process(const comms::HandFrame& frame, const RtPublished& rt, std::int64_t now_ns,
                     JointTarget& out, IkTelemetry& tel, EventSink* events) noexcept {
  ++frames_;
  // `interval`: the measured time since the previous frame (clamped), for the end velocity
  // (displacement / interval). `seg`: the planned segment duration, the median of the last
  // kIntervalHistory measured intervals, so one late frame does not make the arm take that
  // long to catch up (tracker intervals are irregular: median 9 ms, peaks about 3x; ADR 0046).
  double interval = cfg_.nominal_segment_s;
  if (have_frame_) {
    interval = static_cast<double>(frame.timestamp_ns - last_frame_ns_) * 1e-9;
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
  double seg = interval;
  if (cfg_.median_segment && interval_next_ > 0) {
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
    seg = n % 2 == 1 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
  }
  last_frame_ns_ = frame.timestamp_ns;
  have_frame_ = true;

  const bool allowed = rt.state == State::kStandby || rt.state == State::kTeleop;
  if (rt.epoch != epoch_) {
    // A new engagement session (the RT task re-entered Standby): every clutch re-captures.
    for (std::size_t a = 0; a < cfg::kArms; ++a) {
      disengage(a);
    }
    epoch_ = rt.epoch;
  }

  out = JointTarget{};
  out.seq = ++seq_;
  out.frame_seq = frame.sequence;
  out.frame_time_ns = frame.timestamp_ns;
  out.segment_s = seg;
  out.epoch = epoch_;
  tel = IkTelemetry{};
  tel.frame_time_ns = frame.timestamp_ns;
  tel.frame_seq = frame.sequence;
  tel.target_seq = out.seq;

  for (std::size_t a = 0; a < cfg::kArms; ++a) {
    ArmState& s = arm_[a];
    const cfg::Hand h = kin::hand_for_arm(cfg_.mapping.mode, static_cast<cfg::Arm>(a));
    const comms::HandSample& hs = frame.hands[cfg::index(h)];
    const bool usable = hs.present && hs.confidence >= cfg_.min_confidence &&
                        finite3(hs.palm_position_mm) && finite3(hs.palm_velocity_mm_s) &&
                        finite3(hs.palm_normal) && finite3(hs.direction);
    if (!usable || !allowed) {
      if (s.engaged && events != nullptr) {
        Event e;
        e.tick = rt.tick;
        e.t_ns = now_ns;
        e.kind = EventKind::kHandLost;
        e.arm = static_cast<std::uint8_t>(a);
        events->emit(e);
      }
      disengage(a);
      s.tracking_id = usable ? hs.tracking_id : -1;
      s.acquisition = hs.acquisition;
      tel.status[a] = static_cast<std::uint8_t>(s.status);
      continue;
    }
    // A new track id, or the validator's re-acquisition counter moving (gap, swap,
    // reconnect): the hand is a new one and the clutch must capture again.
    if (hs.tracking_id != s.tracking_id || hs.acquisition != s.acquisition) {
      if (s.engaged && events != nullptr) {
        Event e;
        e.tick = rt.tick;
        e.t_ns = now_ns;
        e.kind = EventKind::kHandLost;
        e.arm = static_cast<std::uint8_t>(a);
        e.value = static_cast<double>(hs.tracking_id);
        events->emit(e);
      }
      disengage(a);
      s.tracking_id = hs.tracking_id;
      s.acquisition = hs.acquisition;
    }
    const kin::HandInput in = to_input(hs, frame.timestamp_ns);
    if (!s.engaged) {
      s.status = IkArmStatus::kConfirming;
      s.confirm = speed(hs.palm_velocity_mm_s) <= cfg_.confirm_max_speed_mm_s ? s.confirm + 1 : 0;
      if (s.confirm < cfg_.confirm_frames) {
        tel.status[a] = static_cast<std::uint8_t>(s.status);
        continue;
      }
      // Clutch: the hand's pose now <-> the arm's commanded pose now.
      const JointVec q_ref = rt.q_cmd[a];
      kin::Pose tcp_ref = kin::fk_tcp(model_, q_ref);
      // An arm that came to rest just outside its safe box (a stop overshoots the last
      // target) is re-engaged with its reference moved onto the box: a small, rate-
      // limited approach instead of an arm that can never be engaged again.
      const kin::Vec3 before = tcp_ref.t;
      (void)cfg_.mapping.safe_box[a].clamp(tcp_ref.t);
      if ((tcp_ref.t - before).norm() > cfg_.capture_tolerance_m ||
          mapper_[a].capture(in, tcp_ref) != kin::MapStatus::kOk) {
        ++s.counters.map_failures;
        s.status = IkArmStatus::kMapFailed;
        s.confirm = 0;
        tel.status[a] = static_cast<std::uint8_t>(s.status);
        continue;
      }
      selector_[a].reset();
      selector_[a].seed(kin::branch_of(model_, q_ref));
      s.q_last = q_ref;
      s.have_prev = false;
      s.engaged = true;
      s.failures = 0;
      ++s.counters.engaged;
      if (events != nullptr) {
        Event e;
        e.tick = rt.tick;
        e.t_ns = now_ns;
        e.kind = EventKind::kClutch;
        e.arm = static_cast<std::uint8_t>(a);
        e.joint = static_cast<std::uint8_t>(cfg::index(h));
        events->emit(e);
      }
    }

    const auto mapped = mapper_[a].map(in);
    bool ok = mapped.ok();
    JointVec q_t = s.q_last;
    JointVec qd_t{};
    if (!ok) {
      ++s.counters.map_failures;
    } else {
      const kin::MappedTarget& mt = mapped.value();
      for (std::size_t i = 0; i < 3; ++i) {
        tel.pos_des[a][i] = mt.pose.t[static_cast<Eigen::Index>(i)];
      }
      const kin::Vec3 rpy = kin::euler_xyz_from_rotation(mt.pose.R);
      for (std::size_t i = 0; i < 3; ++i) {
        tel.rpy_des[a][i] = rpy[static_cast<Eigen::Index>(i)];
      }
      kin::IkResult ik;
      (void)kin::solve_ik(model_, mt.pose, s.q_last, ik);
      auto sel = selector_[a].select(ik, s.q_last, seg);
      if (!sel.ok() && sel.error() == kin::SelectStatus::kUnreachable) {
        // A jump the joints cannot make within one frame (the hand moved faster than the
        // arm can follow): keep the branch the joints can reach soonest; the interpolator
        // and the supervisor cap the speed, so the arm follows as fast as it may.
        sel = selector_[a].select(ik, s.q_last, cfg_.catch_up_segment_s);
      }
      if (!sel.ok()) {
        ok = false;
        ++s.counters.ik_failures;
        if (events != nullptr && s.failures == 0) {
          Event e;
          e.tick = rt.tick;
          e.t_ns = now_ns;
          e.kind = EventKind::kIkFailed;
          e.arm = static_cast<std::uint8_t>(a);
          e.value = static_cast<double>(sel.error());
          events->emit(e);
        }
      } else {
        q_t = sel.value().q;
        if (sel.value().branch_changed) {
          ++s.counters.branch_changes;
        }
        // End velocity: the DLS joint velocity of the hand's twist, blended with the
        // finite difference of consecutive targets (consistent with the positions by
        // construction; the tracker's velocity is filtered and its angular rate noisy).
        JointVec dls_qd{};
        bool have_dls = false;
        if (cfg_.dls_weight > 0.0) {
          const auto d = dls_.solve(q_t, mt.twist);
          if (d.ok()) {
            dls_qd = d.value().qd;
            have_dls = true;
          }
        }
        const double w = have_dls ? cfg_.dls_weight : 0.0;
        for (std::size_t j = 0; j < cfg::kJointsPerArm; ++j) {
          const double fd = s.have_prev ? (q_t[j] - s.q_last[j]) / interval : 0.0;
          qd_t[j] = cfg_.end_velocity_gain * (w * dls_qd[j] + (1.0 - w) * fd);
        }
      }
    }
    if (ok) {
      s.failures = 0;
      s.status = IkArmStatus::kEngaged;
    } else {
      ++s.failures;
      s.status = s.failures > cfg_.max_hold_failures ? IkArmStatus::kDisengaged
                                                     : IkArmStatus::kHoldIkFailed;
    }
    if (s.status == IkArmStatus::kDisengaged) {
      disengage(a);
      s.status = IkArmStatus::kDisengaged;
      tel.status[a] = static_cast<std::uint8_t>(s.status);
      continue;
    }
    s.have_prev = true;
    s.q_last = q_t;
    out.arm[a].valid = true;
    out.arm[a].q = q_t;
    out.arm[a].qd = qd_t;
    tel.valid[a] = true;
    tel.q_target[a] = q_t;
    tel.qd_target[a] = qd_t;
    tel.status[a] = static_cast<std::uint8_t>(s.status);
  }
  out.produced_ns = now_ns;
}

}  // namespace c3::rt
