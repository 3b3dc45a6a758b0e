#include "c3/rt/joint_move.hpp"

#include <algorithm>
#include <cmath>

namespace c3::rt {

const char* to_string(MovePlanError e) noexcept {
  switch (e) {
    case MovePlanError::kNone: return "none";
    case MovePlanError::kNonFinite: return "non_finite";
    case MovePlanError::kBadLimits: return "bad_limits";
  }
  return "unknown";
}

MovePlanError JointMove::plan(const JointVec& from, const JointVec& to,
                              const JointMoveLimits& lim) noexcept {
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if (!std::isfinite(from[j]) || !std::isfinite(to[j])) {
      return MovePlanError::kNonFinite;
    }
    if (!(lim.v_max[j] > 0.0 && lim.a_max[j] > 0.0 && lim.j_max[j] > 0.0) ||
        !std::isfinite(lim.v_max[j] + lim.a_max[j] + lim.j_max[j])) {
      return MovePlanError::kBadLimits;
    }
  }
  std::array<jerk::Scan, kin::kJointsPerArm> scans{};
  std::array<jerk::Profile, kin::kJointsPerArm> prof{};
  double t_sync = 0.0;
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const jerk::Limits l{-lim.v_max[j], lim.v_max[j], lim.a_max[j], lim.j_max[j]};
    scans[j] = jerk::Scan(jerk::State{from[j] - to[j], 0.0, 0.0}, l);
    prof[j] = scans[j].min_time();
    t_sync = std::max(t_sync, prof[j].duration);
  }
  // Every joint stretched to the slowest one's time: they start and finish together. A
  // joint with no plan of that length (one already on its goal) keeps its own and waits.
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    if (prof[j].duration < t_sync) {
      (void)scans[j].in_time(t_sync, prof[j]);
    }
  }
  from_ = from;
  to_ = to;
  prof_ = prof;
  duration_ = t_sync;
  return MovePlanError::kNone;
}

void JointMove::sample(double t, JointVec& q, JointVec& qd) const noexcept {
  if (t >= duration_) {
    q = to_;
    qd.fill(0.0);
    return;
  }
  const double tc = std::max(t, 0.0);
  for (std::size_t j = 0; j < kin::kJointsPerArm; ++j) {
    const jerk::State s = jerk::eval(prof_[j], tc);
    q[j] = to_[j] + s.p;
    qd[j] = s.v;
  }
}

}  // namespace c3::rt
