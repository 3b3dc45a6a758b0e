// The cell: two Epson C3 arms mounted on the ceiling side by side, and the world frame they
// share.
//
// World frame W (right-handed, m):
//   origin  on the ceiling plane (the arms' mounting plates), midway between the two J1 axes
//   +x      forward: the direction both arms face at q1 = 0 (toward the operator's station)
//   +y      to the robot's left (seen from behind the robot, looking along +x)
//   +z      up (so the working volume has z < 0)
// "Left" and "right" are the robot's own: the left arm (kin::Arm::kLeft) is at +y.
// An operator facing the robot sees the left arm on their right-hand side.
//
// Arm base frame B (one per arm; the seed's M_L / M_R): Epson's floor-mount base frame,
// origin at the centre of the mounting plate on the J1 axis, z_B along J1 away from the
// plate, x_B the arm's forward at q1 = 0. Ceiling mounting turns it upside down about x:
//   world_from_base = Trans(0, +-separation/2, mount_z) * RotX(pi)
// so x_B = +x_W (forward), y_B = -y_W, z_B = -z_W (down, toward the floor).
//
// Units: m. RT safety: CellModel is plain data; its functions are noexcept and never
// allocate. Errors: CellConfig::validate() names the bad key.
#pragma once

#include <array>

#include "c3/core/config.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/kin/c3_model.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/types.hpp"

namespace c3::kin {

struct CellConfig {
  // Distance between the two J1 axes (m). Assumption (no drawing of the real cage): 0.60 m
  // leaves 0.34 m between the default safe boxes of docs/kinematics.md. Range (0.2, 3].
  double separation = 0.60;
  // World z of the mounting plates (m); 0 puts the world origin on the ceiling plane.
  double mount_z = 0.0;

  // The ranges of kCellParams.
  [[nodiscard]] ConfigError validate() const noexcept;
};

// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kCellParams{
    params::number<&CellConfig::separation>("cell.separation_m", "m", params::above(0.2, 3.0), "distance between the two J1 axes (assumption: 0.60 m)"),
    params::number<&CellConfig::mount_z>("cell.mount_z_m", "m", params::closed(-5.0, 5.0), "world z of the mounting plates"),
};
// clang-format on

struct CellModel {
  std::array<ArmModel, kin::kArms> arm{};          // [0] left, [1] right
  std::array<Pose, kin::kArms> world_from_base{};  // per arm

  const ArmModel& model(kin::Arm a) const noexcept { return arm[kin::index(a)]; }
  const Pose& base(kin::Arm a) const noexcept { return world_from_base[kin::index(a)]; }
};

// Builds the cell from a validated config; both arms get `arm_model` (give each its own
// tool afterwards if they differ).
CellModel make_cell(const CellConfig& config, const ArmModel& arm_model) noexcept;
inline CellModel make_default_cell() noexcept {
  return make_cell(CellConfig{}, c3_default_model());
}

// The rotation part shared by both arms: world_from_base.R = RotX(pi).
Mat3 ceiling_mount_rotation() noexcept;

}  // namespace c3::kin
