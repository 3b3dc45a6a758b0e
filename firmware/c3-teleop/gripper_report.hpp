// The grippers in the report (issue 10 item 3): per arm, how often the gripper closed and
// opened and who asked (the hand or a command), how long it was closed, the shortest time
// between two changes (what the dwell bought against chatter), and, where the bus senses
// the jaws (SimBus), how long they took to arrive after each change (the plant's figure).
//
// Host code over a recorded run (allocates; not for the RT path). Units: s.
#pragma once

#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "c3/rt/events.hpp"
#include "c3/rt/types.hpp"

namespace c3::teleop {

// report["grippers"]: {"enabled": false} when gripper.enabled is false; else per arm
// "closes", "opens", "by_hand", "by_command", "closed_s", "min_change_interval_s" (null
// with fewer than two changes) and "jaws" ({"sensed": false}, or the arrival times' "mean_s"
// and "max_s" over the changes whose jaws arrived, with their count "arrived").
nlohmann::json grippers_json(bool enabled, const std::vector<rt::RtTelemetry>& rows,
                             const std::vector<rt::Event>& events);

// The report.md section of grippers_json's result (nothing when the grippers are off).
void md_grippers(const nlohmann::json& grippers, std::ostringstream& md);

}  // namespace c3::teleop
