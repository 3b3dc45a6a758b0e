#include "c3/kin/selection.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace c3::kin {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The cheapest reachable candidate of every branch, and what the diagnostics report.
struct BranchScores {
  std::array<double, kIkBranches> best_cost{};
  std::array<double, kIkBranches> best_time{};
  std::array<std::size_t, kIkBranches> best_idx{};
  double fastest = kInf;  // s, the least time any valid candidate needs
  unsigned n_valid = 0;
  unsigned n_reach = 0;
};

// Scoring stage: per valid candidate the time T_k its slowest joint needs at qd_max and
// the cost T_k + sum_weight * sum_i t_i; reachable when T_k <= t_allowed.
BranchScores score_candidates(const IkResult& ik, const JointArray& q_now,
                              const JointArray& inv_qd_max, double sum_weight,
                              double t_allowed) noexcept {
  BranchScores sc;
  sc.best_cost.fill(kInf);
  for (std::size_t k = 0; k < ik.candidates.size(); ++k) {
    const IkCandidate& c = ik.candidates[k];
    if (!c.valid) {
      continue;
    }
    ++sc.n_valid;
    double t_max = 0.0;
    double t_sum = 0.0;
    for (std::size_t i = 0; i < kDof; ++i) {
      const double t = std::abs(c.q[i] - q_now[i]) * inv_qd_max[i];
      t_max = std::max(t_max, t);
      t_sum += t;
    }
    sc.fastest = std::min(sc.fastest, t_max);
    if (!(t_max <= t_allowed)) {
      continue;
    }
    ++sc.n_reach;
    const double cost = t_max + sum_weight * t_sum;
    const std::size_t b = c.branch & (kIkBranches - 1);
    if (cost < sc.best_cost[b]) {
      sc.best_cost[b] = cost;
      sc.best_time[b] = t_max;
      sc.best_idx[b] = k;
    }
  }
  return sc;
}

std::size_t cheapest_branch(const BranchScores& sc) noexcept {
  std::size_t best = 0;
  for (std::size_t b = 1; b < kIkBranches; ++b) {
    if (sc.best_cost[b] < sc.best_cost[best]) {
      best = b;
    }
  }
  return best;
}

}  // namespace

const char* to_string(SelectStatus s) noexcept {
  switch (s) {
    case SelectStatus::kOk: return "ok";
    case SelectStatus::kInvalidInput: return "invalid input";
    case SelectStatus::kNoValidCandidate: return "no valid candidate";
    case SelectStatus::kUnreachable: return "no candidate reachable within the segment";
  }
  return "?";
}

ConfigError SelectorConfig::validate() const noexcept {
  return params::check_ranges(kSelectorParams, *this);
}

BranchSelector::BranchSelector(const ArmModel& model, const SelectorConfig& config) noexcept
    : cfg_(config) {
  for (std::size_t i = 0; i < kDof; ++i) {
    inv_qd_max_[i] = 1.0 / model.limits.qd_max[i];
  }
}

void BranchSelector::reset() noexcept {
  has_branch_ = false;
  branch_ = 0;
  diag_ = SelectionDiagnostics{};
}

void BranchSelector::seed(std::uint8_t branch) noexcept {
  branch_ = static_cast<std::uint8_t>(branch & (kIkBranches - 1));
  has_branch_ = true;
}

Result<Selection, SelectStatus> BranchSelector::select(const IkResult& ik, const JointArray& q_now,
                                                       double segment_duration) noexcept {
  diag_ = SelectionDiagnostics{};
  const bool q_ok =
      std::all_of(q_now.begin(), q_now.end(), [](double v) { return std::isfinite(v); });
  if (!q_ok || !std::isfinite(segment_duration) || segment_duration <= 0.0) {
    diag_.status = SelectStatus::kInvalidInput;
    return diag_.status;
  }

  const double t_allowed = cfg_.speed_fraction * segment_duration;
  const BranchScores sc = score_candidates(ik, q_now, inv_qd_max_, cfg_.sum_weight, t_allowed);
  diag_.n_valid = static_cast<std::uint8_t>(sc.n_valid);
  diag_.n_reachable = static_cast<std::uint8_t>(sc.n_reach);
  diag_.fastest_time = sc.n_valid > 0 ? sc.fastest : 0.0;
  if (sc.n_valid == 0) {
    diag_.status = SelectStatus::kNoValidCandidate;
    return diag_.status;
  }
  if (sc.n_reach == 0) {
    diag_.status = SelectStatus::kUnreachable;
    return diag_.status;
  }

  // Hysteresis: the kept branch stays unless the cheapest is clearly better.
  const std::size_t best = cheapest_branch(sc);
  std::size_t chosen = best;
  if (has_branch_ && best != branch_ && sc.best_cost[branch_] < kInf) {
    const double kept = sc.best_cost[branch_];
    const double challenger = sc.best_cost[best];
    const bool clearly_better =
        challenger < kept - cfg_.hysteresis_s && challenger < (1.0 - cfg_.hysteresis_ratio) * kept;
    if (!clearly_better) {
      chosen = branch_;
      diag_.held_by_hysteresis = true;
    }
  }

  Selection s;
  s.index = sc.best_idx[chosen];
  s.q = ik.candidates[s.index].q;
  s.branch = static_cast<std::uint8_t>(chosen);
  s.required_time = sc.best_time[chosen];
  s.cost = sc.best_cost[chosen];
  s.branch_changed = has_branch_ && chosen != branch_;
  branch_ = static_cast<std::uint8_t>(chosen);
  has_branch_ = true;
  diag_.status = SelectStatus::kOk;
  return s;
}

}  // namespace c3::kin
