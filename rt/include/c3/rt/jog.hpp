// Jog: hold-to-run motion of one arm in Standby, per joint or Cartesian in the arm's base
// frame or its tool frame (issue 10, ADR 0099).
//
// A jog request names an arm, a frame and six axis values in [-1, 1]:
//   joint  axis[j]: joint j's speed as a fraction of the jog joint speed
//          (jog.joint_speed_fraction x Table 4.1)
//   base   (vx, vy, vz, wx, wy, wz) of the TCP in the arm's base frame, as fractions of
//   tool   jog.tcp_speed_mm_s and jog.angular_speed_deg_s; tool: in the TCP's own frame
// The operator's client repeats the request while the button is held; the RT task moves
// the arm while requests keep coming and stops it (the Stopping profile) once none came
// for jog.timeout_ms: every joint is then ramped down together (the direction holds, so a
// Cartesian jog ends on its line). Config is checked so that the arm is at rest within
// kJogStopWithinS of the last request (ISO 10218-1 hold-to-run; ControllerConfig::validate).
// A stop request, a servo-off or leaving Standby end a jog with the Stopping profile.
//
// JogStep is the motion of one tick: the joint velocity the request asks for, capped so
// that every joint stays within its jog speed and the TCP within jog.tcp_speed_mm_s (the
// reduced speed of ISO 10218-1: 250 mm/s at most), then ramped towards it within the jog
// acceleration (all joints scaled together, so the direction holds). Cartesian requests go
// through kin's damped least squares (DlsSolver): near a singularity the arm slows rather
// than spins. The supervisor checks the result every tick as for any motion.
//
// Units: rad, rad/s, rad/s^2, m/s, s. RT safety: JogStep's functions are noexcept, fixed
// size and allocation-free (FK, a 6x6 Jacobian and a 6x6 solve per tick). Errors: values
// (valid() false, a DLS failure gives zero velocity: the arm holds).
#pragma once

#include <array>
#include <cstdint>
#include <numbers>

#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/kin/c3_model.hpp"
#include "c3/kin/dls.hpp"
#include "c3/rt/supervisor.hpp"
#include "c3/rt/types.hpp"

namespace c3::rt {

// A jog stream that stops must leave the arm at rest within this (s).
inline constexpr double kJogStopWithinS = 0.1;
// ISO 10218-1's reduced speed: the TCP speed a jog may never exceed (m/s).
inline constexpr double kReducedSpeedMS = 0.25;
// The TCP cap is applied to the velocity at the start of each tick; over the tick the TCP
// moves along a curve whose chord can be longer by a relative 1e-5 (measured). The cap
// keeps this margin below jog.tcp_speed_mm_s so the distance per tick never exceeds it.
inline constexpr double kJogTcpCapMargin = 0.999;

enum class JogFrame : std::uint8_t { kJoint = 0, kBase, kTool };
const char* to_string(JogFrame f) noexcept;  // "joint", "base", "tool"

struct JogRequest {
  std::uint64_t seq = 0;  // set by Controller::jog(); increases per request
  std::uint8_t arm = 0;   // 0 left, 1 right
  JogFrame frame = JogFrame::kJoint;
  std::array<double, kin::kJointsPerArm> axis{};  // each in [-1, 1]
};
// Arm 0 or 1, a known frame, finite axis values within [-1, 1].
[[nodiscard]] bool valid(const JogRequest& r) noexcept;

struct JogConfig {
  double joint_speed_fraction = 0.1;  // (0, 0.25] of Table 4.1, never above the caps
  double tcp_speed = 0.25;            // m/s, (0, 0.25]: Cartesian jog speed and TCP cap
  double angular_speed = 30.0 * std::numbers::pi / 180.0;  // rad/s (30 deg/s), Cartesian rotation
  double accel_fraction = 0.25;  // (0, 1] of the supervisor's acceleration caps
  double timeout_s = 0.04;       // no request for this long: the arm stops
};

// The jog's own limits, derived from the config and the supervisor's caps.
struct JogLimits {
  JointVec v{};  // rad/s per joint
  JointVec a{};  // rad/s^2 per joint
  double tcp_speed = 0.0;
  double angular_speed = 0.0;
};
JogLimits jog_limits(const JogConfig& c, const JointCaps& caps,
                     const kin::JointLimits& limits) noexcept;

// An upper bound of the time from the last request to rest (s): the timeout, the tick that
// sees it, and the release ramp from the jog speed at the jog acceleration.
double jog_stop_bound_s(const JogConfig& c, const JogLimits& l, double dt) noexcept;

class JogStep {
 public:
  JogStep(const kin::ArmModel& model, const kin::DlsConfig& dls, const JogLimits& limits) noexcept;

  // The capped joint velocity r asks for at q (zero if r is not valid or the DLS fails).
  [[nodiscard]] JointVec desired(const JogRequest& r, const JointVec& q) const noexcept;
  // One tick: from the commanded (q, qd) towards qd_des within the jog acceleration.
  void advance(const JointVec& q, const JointVec& qd, const JointVec& qd_des, double dt,
               JointVec& q_next, JointVec& qd_next) const noexcept;
  // The TCP's linear speed (m/s) for qd at q.
  [[nodiscard]] double tcp_speed(const JointVec& q, const JointVec& qd) const noexcept;
  [[nodiscard]] const JogLimits& limits() const noexcept { return lim_; }

 private:
  kin::ArmModel model_;
  kin::DlsSolver dls_;
  JogLimits lim_;
};

}  // namespace c3::rt
