// The controller's status as JSON for `c3-ctl status`, and a one-line summary.
// Host code.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "c3/comms/input_source.hpp"
#include "c3/rt/controller.hpp"

namespace c3::teleop {

nlohmann::json status_json(const rt::ControllerStatus& s);
nlohmann::json input_status_json(const comms::SourceStatus& s);
std::string status_summary(const rt::ControllerStatus& s);

}  // namespace c3::teleop
