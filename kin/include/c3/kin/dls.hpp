// Differential kinematics: joint velocities from a desired TCP twist by damped least
// squares, with the damping driven by the three singularity measures (jacobian.hpp).
//
// The linear rows are divided by a characteristic length L (a2 + d4 = 0.5 m) so that both
// halves of the twist are in rad/s and one damping factor fits both:
//   J_w = W J,  t_w = W t,  W = diag(1/L, 1/L, 1/L, 1, 1, 1)
//   qd  = J_w^T (J_w J_w^T + lambda^2 I)^-1 t_w
// A singular value s of J_w amplifies by s / (s^2 + lambda^2) <= 1 / (2 lambda), so
//   lambda_max = max(v_design / L, w_design) / (2 * min_i qd_max_i)
// keeps the design twist within the slowest joint's catalogue speed even on a singularity.
// Damping is zero away from singularities (exact inverse) and rises smoothly (Nakamura /
// Chiaverini) inside each measure's threshold m0:
//   lambda^2 = lambda_max^2 * max_k (1 - (m_k / m0_k)^2)_+
// The thresholds are where the undamped inverse would need a joint beyond its speed limit
// for the design twist (C3.md):
//   wrist    m0 = w_design / qd_max[J4]             = 1 / 9.65 = 0.104 (|q5| < 5.9 deg)
//   elbow    m0 = v_design (a2 + d4) / (a2 d4 qd_max[J3]) = 0.446 (reach > 97 %)
//   shoulder m0 = v_design / (qd_max[J1] (a1 + a2 + d4)) = 0.106 (r_wc < 64 mm)
// (not MoveIt Servo's condition-number thresholds: a condition number mixes units and the
// three singularities of this arm are known in closed form).
// Finally, if any |qd_i| > qd_max_i the whole vector is scaled down by one factor, keeping
// its direction (reported as `scale`), when scale_to_limits is set.
//
// Units: m/s, rad/s, m. RT safety: solve() is noexcept, fixed-size (6x6 LLT), allocation-
// free. Errors: DlsStatus; DlsConfig::validate().
#pragma once

#include <cstdint>

#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/core/result.hpp"
#include "c3/kin/c3_model.hpp"
#include "c3/kin/jacobian.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

struct DlsConfig {
  double linear_speed_design = 0.5;   // m/s, > 0: the fastest TCP speed teleop asks for
  double angular_speed_design = 1.0;  // rad/s, > 0: the fastest TCP rotation rate
  double char_length = 0.5;           // m, > 0: L above (default a2 + d4)
  bool scale_to_limits = true;        // scale qd into the speed limits, keeping direction
  // The ranges of kDlsParams.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// DlsConfig's parameters (params.hpp): its TOML keys, units, ranges and docs.
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kDlsParams{
    params::number<&DlsConfig::linear_speed_design>("dls.linear_speed_design_m_s", "m/s", params::closed(0.01, 10.0), "fastest TCP speed teleoperation asks for (sets the damping thresholds)"),
    params::number<&DlsConfig::angular_speed_design>("dls.angular_speed_design_rad_s", "rad/s", params::closed(0.01, 50.0), "fastest TCP rotation rate teleoperation asks for"),
    params::number<&DlsConfig::char_length>("dls.char_length_m", "m", params::closed(0.01, 5.0), "characteristic length weighting rotation against translation"),
    params::flag<&DlsConfig::scale_to_limits>("dls.scale_to_limits", "scale joint velocities into the speed limits, keeping their direction"),
};
// clang-format on

// The numbers a DlsSolver derives from (model, config); documented above.
struct DlsTuning {
  double lambda_max = 0.0;
  double m0_wrist = 0.0;
  double m0_elbow = 0.0;
  double m0_shoulder = 0.0;
};
DlsTuning dls_tuning(const ArmModel& m, const DlsConfig& c) noexcept;

enum class [[nodiscard]] DlsStatus : std::uint8_t{
    kOk = 0,
    kInvalidInput,  // non-finite q or twist
    kSolveFailed,   // the damped normal matrix was not positive definite (undamped exact
                    // singularity; cannot happen with lambda_max > 0 inside the thresholds)
};
const char* to_string(DlsStatus s) noexcept;

struct DlsOutput {
  JointArray qd{};                 // rad/s, Epson joints
  double lambda = 0.0;             // damping used
  double scale = 1.0;              // (0, 1]: factor applied to meet qd_max (1 = none)
  SingularityMeasures measures{};  // at q
};

class DlsSolver {
 public:
  DlsSolver(const ArmModel& model, const DlsConfig& config) noexcept;

  // twist = (v; w) of the TCP in the base frame (m/s, rad/s), at joints q.
  [[nodiscard]] Result<DlsOutput, DlsStatus> solve(const JointArray& q,
                                                   const Vec6& twist) const noexcept;
  // Same with the Jacobian and measures already computed for q.
  [[nodiscard]] Result<DlsOutput, DlsStatus> solve(const Mat6& jac, const SingularityMeasures& s,
                                                   const Vec6& twist) const noexcept;

  [[nodiscard]] const DlsTuning& tuning() const noexcept { return tuning_; }
  // lambda for the given measures (exposed for tests and telemetry).
  [[nodiscard]] double damping(const SingularityMeasures& s) const noexcept;

 private:
  ArmModel model_;
  DlsConfig cfg_;
  DlsTuning tuning_;
};

}  // namespace c3::kin
