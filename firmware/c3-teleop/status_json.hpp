// The controller's status as JSON for `c3-ctl status`, and a one-line summary.
// Host code.
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <string>

#include "c3/comms/input_source.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::teleop {

// The supervisor's intervention kinds by SupervisorFlag bit, as keys (status, report.json).
inline constexpr std::array<const char*, rt::kSupervisorFlagCount> kInterventionKeys{
    "joint_velocity_cap", "joint_acceleration_cap",
    "joint_range",        "tcp_speed_cap",
    "zone_brake",         "box_brake",
    "distance_brake",     "zone_prediction",
    "box_prediction",     "distance_prediction",
    "non_finite_target"};

nlohmann::json status_json(const rt::ControllerStatus& s);
nlohmann::json input_status_json(const comms::SourceStatus& s);
std::string status_summary(const rt::ControllerStatus& s);

}  // namespace c3::teleop
