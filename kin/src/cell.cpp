#include "c3/kin/cell.hpp"

#include <cmath>

#include "c3/kin/robot.hpp"

namespace c3::kin {

ConfigError CellConfig::validate() const noexcept {
  return params::check_ranges(kCellParams, *this);
}

Mat3 ceiling_mount_rotation() noexcept {
  Mat3 r;
  r << 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0;  // RotX(pi), exact
  return r;
}

CellModel make_cell(const CellConfig& config, const ArmModel& arm_model) noexcept {
  CellModel cell;
  cell.arm[kin::index(kin::Arm::kLeft)] = arm_model;
  cell.arm[kin::index(kin::Arm::kRight)] = arm_model;
  const Mat3 r = ceiling_mount_rotation();
  cell.world_from_base[kin::index(kin::Arm::kLeft)] =
      Pose{r, Vec3{0.0, +0.5 * config.separation, config.mount_z}};
  cell.world_from_base[kin::index(kin::Arm::kRight)] =
      Pose{r, Vec3{0.0, -0.5 * config.separation, config.mount_z}};
  return cell;
}

}  // namespace c3::kin
