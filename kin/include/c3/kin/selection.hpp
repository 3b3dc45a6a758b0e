// Branch selection for teleoperation: which IK candidate the arm should go to next.
//
// The seed (eq. 3.14) takes the candidate minimising sum |dq|; that ignores that J6 is 1.6x
// faster than J1, and lets the choice flip between frames (its Fig. 5.9-5.14). Here:
//
//   time per joint     t_i  = |q_i - q_now_i| / qd_max_i                  (s)
//   required time      T_k  = max_i t_i    (the time-optimal lower bound at the speed limits)
//   cost               C_k  = T_k + sum_weight * sum_i t_i   (the sum breaks ties)
//   reachable          T_k <= speed_fraction * segment_duration
//
// speed_fraction < 1 leaves headroom for the interpolation: a rest-to-rest cubic over one
// segment peaks at 1.5x its mean speed, so the default 2/3 keeps such a cubic within the
// catalogue speeds. Hysteresis: once a branch (IkCandidate::branch bits) is selected it stays
// selected while one of its candidates is valid and reachable, unless another branch is
// cheaper by more than hysteresis_s (absolute) AND by hysteresis_ratio (relative). Within
// the kept branch the cheapest 2*pi-equivalent wins (equivalents differ by >= 2 pi, so the
// continuous one is always the cheapest).
//
// Nothing reachable is a status (kUnreachable), never a guess: the caller holds or stops.
// A failed select() does not change the selector's state.
//
// Units: rad, rad/s, s. RT safety: select() and reset() are noexcept, allocation-free, and
// loop over at most kMaxIkCandidates. Errors: SelectStatus; SelectorConfig::validate().
#pragma once

#include <cstddef>
#include <cstdint>

#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/core/result.hpp"
#include "c3/kin/c3_model.hpp"
#include "c3/kin/ik.hpp"

namespace c3::kin {

struct SelectorConfig {
  double speed_fraction = 2.0 / 3.0;  // (0, 1]: share of qd_max a segment may plan with
  double sum_weight = 0.1;            // [0, 10]: weight of sum_i t_i against max_i t_i
  double hysteresis_s = 0.002;        // s, >= 0: absolute margin to leave the kept branch
  double hysteresis_ratio = 0.5;      // [0, 1): the new cost must be below (1 - r) * kept
  // The ranges of kSelectorParams.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kSelectorParams{
    params::number<&SelectorConfig::speed_fraction>("selector.speed_fraction", "", params::closed(0.01, 1.0), "share of the joint speed limits a segment may plan with"),
    params::number<&SelectorConfig::sum_weight>("selector.sum_weight", "", params::closed(0.0, 10.0), "weight of the summed joint times against the slowest joint"),
    params::number<&SelectorConfig::hysteresis_s>("selector.hysteresis_ms", "ms", params::closed(0.0, 1000.0), "absolute margin a new branch must win by").scaled(params::kMs),
    params::number<&SelectorConfig::hysteresis_ratio>("selector.hysteresis_ratio", "", params::below(0.0, 1.0), "relative margin a new branch must win by"),
};
// clang-format on

enum class [[nodiscard]] SelectStatus : std::uint8_t{
    kOk = 0,
    kInvalidInput,      // segment_duration not finite or <= 0, or q_now not finite
    kNoValidCandidate,  // the IK result holds no valid candidate
    kUnreachable,       // valid candidates exist, none reachable within the segment
};
const char* to_string(SelectStatus s) noexcept;

struct Selection {
  std::size_t index = 0;        // into IkResult::candidates
  JointArray q{};               // the chosen joints (Epson q, rad)
  std::uint8_t branch = 0;      // its kBranch* bits
  double required_time = 0.0;   // s, T_k of the chosen candidate
  double cost = 0.0;            // s, C_k
  bool branch_changed = false;  // differs from the previously selected branch (false first)
};

// What the last select() saw, successful or not (for telemetry).
struct SelectionDiagnostics {
  SelectStatus status = SelectStatus::kOk;
  std::uint8_t n_valid = 0;
  std::uint8_t n_reachable = 0;
  double fastest_time = 0.0;        // s, the smallest T_k among valid candidates (0 if none)
  bool held_by_hysteresis = false;  // a cheaper branch existed but the kept one stayed
};

class BranchSelector {
 public:
  BranchSelector(const ArmModel& model, const SelectorConfig& config) noexcept;

  // Chooses among ik.candidates for a segment of `segment_duration` seconds starting at
  // q_now (the joints at the start of the segment: the last commanded target).
  [[nodiscard]] Result<Selection, SelectStatus> select(const IkResult& ik, const JointArray& q_now,
                                                       double segment_duration) noexcept;

  // Forgets the kept branch (next select() takes the cheapest reachable candidate).
  void reset() noexcept;
  // Makes `branch` the kept branch, e.g. branch_of(measured q) when teleoperation starts.
  void seed(std::uint8_t branch) noexcept;

  [[nodiscard]] bool has_branch() const noexcept { return has_branch_; }
  [[nodiscard]] std::uint8_t branch() const noexcept { return branch_; }
  [[nodiscard]] const SelectionDiagnostics& diagnostics() const noexcept { return diag_; }
  [[nodiscard]] const SelectorConfig& config() const noexcept { return cfg_; }

 private:
  JointArray inv_qd_max_{};
  SelectorConfig cfg_{};
  SelectionDiagnostics diag_{};
  std::uint8_t branch_ = 0;
  bool has_branch_ = false;
};

}  // namespace c3::kin
