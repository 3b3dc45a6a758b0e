// Closed-form inverse kinematics of one C3 arm: every branch, every 2*pi-equivalent that the
// joint ranges allow, each candidate marked valid or invalid, in a fixed-capacity result.
//
// Method (seed 3.6, Siciliano et al. 2.12): the spherical wrist decouples position and
// orientation. The wrist centre gives q1 (two shoulder branches), q3 (two elbow branches)
// and q2; R_36 = R_03^T R gives q4, q5, q6 (two wrist branches). 2 x 2 x 2 = 8 branches.
// J1, J2, J3 and J5 span less than 360 deg, so each branch has at most one in-range value of
// them; J4 (+-200 deg) allows up to 2 and J6 (+-360 deg) up to 3 equivalents, so a branch
// whose J1/J2/J3/J5 are in range gives 1..6 valid candidates. A branch with any of those
// out of range gives one candidate, valid = false, with the violating joints in
// `violations` (its q4/q6 wrapped into (-pi, pi]). At most 8 x 6 = 48 = kMaxIkCandidates.
//
// Branch bits (IkCandidate::branch, Epson-like pose flags, see docs/kinematics.md):
//   bit 0 kBranchBack   shoulder: wrist centre behind the J1 axis w.r.t. the J2 offset a1
//                       (the arm reaches over its own base)
//   bit 1 kBranchElbowB elbow: cos q3 < 0 (forearm folded past the stretched pose)
//   bit 2 kBranchFlip   wrist: sin q5 < 0
// The bits say which root the solver took, so they stay meaningful on a singularity.
//
// Singularities (defined behaviour, never NaN):
//   wrist    (|sin q5| < kWristSingularEps): J4 is kept at q_ref[3] (flip branch: q_ref[3]
//            +- pi) and J6 takes the whole rotation about the aligned axes;
//   shoulder (r_wc < kShoulderSingularEps m): J1 is kept at q_ref[0] (back branch: +- pi);
//   elbow    (|cos q3| < kElbowSingularEps, arm stretched): the two elbow branches
//            coincide; both are returned. A wrist centre up to kReachEps (relative, on the
//            cosine of the elbow angle) beyond reach is solved as the stretched arm.
// Targets beyond reach (wrist centre farther than a2 + d4 from the J2 axis, or closer than
// |a2 - d4|) give no candidates for that shoulder branch.
//
// Units: m, rad (Epson q). RT safety: noexcept, no allocation, fixed loop bounds.
// Errors: IkStatus; on kInvalidInput the result holds no candidates.
#pragma once

#include <cstddef>
#include <cstdint>

#include "c3/core/config.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/kin/c3_model.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

enum class [[nodiscard]] IkStatus : std::uint8_t{
    kOk = 0,            // at least one valid candidate
    kInvalidInput,      // non-finite pose or q_ref, or rotation not orthonormal (1e-6)
    kUnreachable,       // the wrist centre is out of reach for every branch
    kNoValidCandidate,  // reachable, but every candidate violates a joint range
};
const char* to_string(IkStatus s) noexcept;

inline constexpr std::uint8_t kBranchBack = 1U << 0U;
inline constexpr std::uint8_t kBranchElbowB = 1U << 1U;
inline constexpr std::uint8_t kBranchFlip = 1U << 2U;
inline constexpr std::size_t kIkBranches = 8;

inline constexpr double kWristSingularEps = 1e-9;     // |sin q5| below: wrist-singular
inline constexpr double kShoulderSingularEps = 1e-9;  // m, r_wc below: shoulder-singular
inline constexpr double kReachEps = 1e-9;             // relative, on cos(elbow angle)
inline constexpr double kElbowSingularEps = 1e-6;     // |cos q3| below: elbow-singular

// Flags in IkResult::singular.
inline constexpr std::uint8_t kSingularWrist = 1U << 0U;
inline constexpr std::uint8_t kSingularElbow = 1U << 1U;
inline constexpr std::uint8_t kSingularShoulder = 1U << 2U;

struct IkCandidate {
  JointArray q{};               // Epson q, rad
  std::uint8_t branch = 0;      // kBranch* bits
  std::uint8_t violations = 0;  // bit i: q_i outside its range (0 when valid)
  bool valid = false;           // every q_i within JointLimits
};

using IkCandidates = FixedVector<IkCandidate, kin::kMaxIkCandidates>;

struct IkResult {
  IkCandidates candidates{};
  IkStatus status = IkStatus::kInvalidInput;
  std::uint8_t singular = 0;  // kSingular* flags of the target (which rule was applied)
  std::uint8_t n_valid = 0;   // number of candidates with valid == true
};

// Solves for a TCP pose in the base frame (flange pose when the model has no tool).
// q_ref (Epson q, usually the current joints) only fixes the free joint on a singularity.
// `out` is cleared first; the return value equals out.status.
IkStatus solve_ik(const ArmModel& m, const Pose& tcp_in_base, const JointArray& q_ref,
                  IkResult& out) noexcept;

// The branch bits of an arbitrary joint vector (the same rules the solver uses), for tests
// and for seeding a selector from measured joints.
std::uint8_t branch_of(const ArmModel& m, const JointArray& q) noexcept;

}  // namespace c3::kin
