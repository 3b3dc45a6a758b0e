#include "c3/kin/dls.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace c3::kin {

namespace {
constexpr std::size_t kJ1 = 0;
constexpr std::size_t kJ3 = 2;
constexpr std::size_t kJ4 = 3;

// (1 - (m / m0)^2)_+ : 0 outside the threshold, 1 on the singularity.
double ramp(double m, double m0) noexcept {
  if (!(m < m0)) {
    return 0.0;
  }
  const double r = m / m0;
  return 1.0 - r * r;
}
}  // namespace

const char* to_string(DlsStatus s) noexcept {
  switch (s) {
    case DlsStatus::kOk: return "ok";
    case DlsStatus::kInvalidInput: return "invalid input";
    case DlsStatus::kSolveFailed: return "solve failed";
  }
  return "?";
}

ConfigError DlsConfig::validate() const noexcept {
  return params::check_ranges(kDlsParams, *this);
}

DlsTuning dls_tuning(const ArmModel& m, const DlsConfig& c) noexcept {
  const JointArray& qd = m.limits.qd_max;
  const C3Dimensions& d = m.dim;
  DlsTuning t;
  const double slowest = *std::min_element(qd.begin(), qd.end());
  t.lambda_max =
      std::max(c.linear_speed_design / c.char_length, c.angular_speed_design) / (2.0 * slowest);
  // Wrist: a rotation rate w about the aligned J4/J6 direction needs |qd4| ~ w / |sin q5|.
  t.m0_wrist = std::min(1.0, c.angular_speed_design / qd[kJ4]);
  // Elbow: radial speed v needs |qd3| = v r / (a2 d4 |cos q3|), r <= a2 + d4.
  t.m0_elbow = std::min(1.0, c.linear_speed_design * (d.a2 + d.d4) / (d.a2 * d.d4 * qd[kJ3]));
  // Shoulder: tangential speed v needs |qd1| = v / r_wc; normalised by a1 + a2 + d4.
  t.m0_shoulder = std::min(1.0, c.linear_speed_design / (qd[kJ1] * (d.a1 + d.a2 + d.d4)));
  return t;
}

DlsSolver::DlsSolver(const ArmModel& model, const DlsConfig& config) noexcept
    : model_(model), cfg_(config), tuning_(dls_tuning(model, config)) {}

double DlsSolver::damping(const SingularityMeasures& s) const noexcept {
  const double w = std::max({ramp(s.wrist, tuning_.m0_wrist), ramp(s.elbow, tuning_.m0_elbow),
                             ramp(s.shoulder, tuning_.m0_shoulder)});
  return tuning_.lambda_max * std::sqrt(w);
}

Result<DlsOutput, DlsStatus> DlsSolver::solve(const JointArray& q,
                                              const Vec6& twist) const noexcept {
  const bool q_ok = std::all_of(q.begin(), q.end(), [](double v) { return std::isfinite(v); });
  if (!q_ok) {
    return DlsStatus::kInvalidInput;
  }
  return solve(jacobian(model_, q), singularity_measures(model_, q), twist);
}

Result<DlsOutput, DlsStatus> DlsSolver::solve(const Mat6& jac, const SingularityMeasures& s,
                                              const Vec6& twist) const noexcept {
  if (!jac.allFinite() || !twist.allFinite()) {
    return DlsStatus::kInvalidInput;
  }
  const double inv_l = 1.0 / cfg_.char_length;
  Mat6 jac_w = jac;
  jac_w.topRows<3>() *= inv_l;
  Vec6 tw = twist;
  tw.head<3>() *= inv_l;

  DlsOutput out;
  out.measures = s;
  out.lambda = damping(s);
  Vec6 qd;
  if (out.lambda == 0.0) {
    // Outside every threshold: the exact inverse (J is well conditioned here).
    const Eigen::PartialPivLU<Mat6> lu(jac_w);
    qd = lu.solve(tw);
  } else {
    Mat6 a = jac_w * jac_w.transpose();
    a.diagonal().array() += out.lambda * out.lambda;
    const Eigen::LLT<Mat6> llt(a);
    if (llt.info() != Eigen::Success) {
      return DlsStatus::kSolveFailed;
    }
    qd = jac_w.transpose() * llt.solve(tw);
  }
  if (!qd.allFinite()) {
    return DlsStatus::kSolveFailed;
  }

  double ratio = 0.0;
  for (std::size_t i = 0; i < kDof; ++i) {
    ratio = std::max(ratio, std::abs(qd[static_cast<Eigen::Index>(i)]) / model_.limits.qd_max[i]);
  }
  if (cfg_.scale_to_limits && ratio > 1.0) {
    out.scale = 1.0 / ratio;
    qd *= out.scale;
  }
  for (std::size_t i = 0; i < kDof; ++i) {
    out.qd[i] = qd[static_cast<Eigen::Index>(i)];
  }
  return out;
}

}  // namespace c3::kin
