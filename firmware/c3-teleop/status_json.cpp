#include "status_json.hpp"

#include <cmath>
#include <numbers>

#include "c3/hal/servo_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/kin/warnings.hpp"
#include "c3/rt/supervisor.hpp"

namespace c3::teleop {
namespace {

constexpr const char* kArm[2] = {"left", "right"};
nlohmann::json deg(const rt::JointVec& q) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : q) {
    a.push_back(std::round(x * 180.0 / std::numbers::pi * 1000.0) / 1000.0);
  }
  return a;
}

nlohmann::json bus_faults(std::uint32_t f) {
  static const char* names[] = {
      "drive",         "emergency",  "heartbeat_lost", "feedback_missing", "following_error",
      "bus_off",       "tx_overrun", "rx_overflow",    "bus_error",        "feedback_frozen",
      "power_timeout", "protocol",   "warning"};
  nlohmann::json a = nlohmann::json::array();
  for (int b = 0; b < 13; ++b) {
    if ((f & (1U << b)) != 0) {
      a.push_back(names[b]);
    }
  }
  return a;
}

// One arm's part of the status: power, joints, interventions, warnings.
nlohmann::json arm_json(const rt::ControllerStatus& s, std::size_t a) {
  nlohmann::json arm;
  arm["power"] = hal::to_string(s.power[a]);
  arm["following"] = s.arm_following[a];
  arm["homing"] = s.arm_homing[a];
  arm["servo"] = s.arm_servo[a];  // in the servo set: powered or powering up
  arm["activity"] = rt::to_string(s.arm_activity[a]);
  arm["q_cmd_deg"] = deg(s.q_cmd[a]);
  arm["q_act_deg"] = deg(s.q_act[a]);
  if (s.grippers_enabled) {  // gripper.enabled
    const rt::GripperView& g = s.grippers[a];
    arm["gripper"] = {{"command", g.closed ? "closed" : "open"},
                      {"source", rt::to_string(g.source)},
                      {"closes", g.closes},
                      {"opens", g.opens}};
    if (g.measured.present) {
      arm["gripper"]["closed_fraction"] = g.measured.closed_fraction;
      // An electric gripper's drive (ADR 0103): its own health, never an arm stop.
      arm["gripper"]["valid"] = g.measured.valid;
      arm["gripper"]["faults"] = g.measured.faults;
    }
  }
  // The same names as ik.csv's <arm>_warn, as a list.
  nlohmann::json names = nlohmann::json::array();
  kin::for_each_warning(kin::ArmWarnings::unpack(s.warnings[a]),
                        [&names](const char* name) { names.push_back(name); });
  arm["warnings"] = names;
  for (std::size_t b = 0; b < rt::kSupervisorFlagCount; ++b) {
    arm["interventions"][kInterventionKeys[b]] = s.interventions[a][b];
  }
  return arm;
}

}  // namespace

nlohmann::json status_json(const rt::ControllerStatus& s) {
  nlohmann::json j;
  j["state"] = rt::to_string(s.state);
  j["tick"] = s.tick;
  j["rt_scheduling"] = s.rt_scheduling;
  j["simulated"] = s.simulated;
  j["bus_faults"] = bus_faults(s.bus_faults);
  j["last_fault"] = rt::to_string(s.last_fault);
  j["homes"] = {{"done", s.homes_done}, {"aborted", s.homes_aborted}};
  j["jogs"] = s.jogs;
  if (s.io.monitored) {  // the safety I/O node (safety_io.enabled)
    j["io"] = {{"node", s.io.lost ? "lost" : "ok"},
               {"inputs", s.io.inputs},
               {"estop", s.io.estop},
               {"discrepancy", s.io.discrepancy},
               {"enabled", s.io.enabled},
               {"door_closed", s.io.door_closed},
               {"motion_permitted", s.io.permits_motion()}};
  }
  nlohmann::json faults = nlohmann::json::array();
  const std::uint32_t n =
      std::min<std::uint32_t>(s.faults_count, static_cast<std::uint32_t>(s.faults.size()));
  for (std::uint32_t i = 0; i < n; ++i) {
    const auto idx = (s.faults_count - n + i) % s.faults.size();
    const rt::FaultRecord& f = s.faults[idx];
    faults.push_back({{"tick", f.tick},
                      {"reason", rt::to_string(f.reason)},
                      {"bus_faults", bus_faults(f.bus_faults)}});
  }
  j["faults"] = faults;
  const rt::BusRefusals& br = s.bus_refusals;
  j["bus_refusals"] = {{"write", br.write},
                       {"power_on", br.power_on},
                       {"power_off", br.power_off},
                       {"quick_stop", br.quick_stop},
                       {"fault_reset", br.fault_reset}};
  if (!s.assert_site.empty()) {
    j["assert"] = {{"file", s.assert_site.file},
                   {"line", s.assert_site.line},
                   {"expression", s.assert_site.expr},
                   {"failures", s.assert_failures}};
  }
  for (std::size_t a = 0; a < kin::kArms; ++a) {
    j["arms"][kArm[a]] = arm_json(s, a);
  }
  j["min_arm_distance_m"] = s.min_distance;
  j["counters"] = {{"targets_taken", s.targets_taken},
                   {"targets_wrong_epoch", s.targets_wrong_epoch},
                   {"targets_dropped", s.targets_dropped},
                   {"stop_requests", s.stop_requests},
                   {"stale_events", s.stale_events},
                   {"hand_lost_events", s.hand_lost_events},
                   {"commands_accepted", s.commands_accepted},
                   {"commands_refused", s.commands_refused},
                   {"ik_frames", s.ik_frames},
                   {"ik_frames_skipped", s.ik_frames_skipped},
                   {"ik_failures", s.ik_failures},
                   {"rt_events_dropped", s.rt_events_dropped},
                   {"rt_telemetry_dropped", s.rt_telemetry_dropped},
                   {"ik_events_dropped", s.ik_events_dropped},
                   {"ik_telemetry_dropped", s.ik_telemetry_dropped}};
  const rt::TimingStats& t = s.timing;
  j["timing"] = {{"period_ns", t.period_ns},
                 {"wake_last_ns", t.wake_last_ns},
                 {"wake_max_ns", t.wake_max_ns},
                 {"wake_mean_ns", t.wake_mean_ns},
                 {"exec_last_ns", t.exec_last_ns},
                 {"exec_max_ns", t.exec_max_ns},
                 {"exec_mean_ns", t.exec_mean_ns},
                 {"slips", t.slips},
                 {"missed_releases", t.missed_releases},
                 {"slips_last_second", t.slips_last_second}};
  return j;
}

nlohmann::json input_status_json(const comms::SourceStatus& s) {
  nlohmann::json j;
  j["spec"] = s.spec;
  j["state"] = comms::to_string(s.state);
  j["last_error"] = s.last_error;
  j["messages"] = s.messages;
  j["frames_in"] = s.frames_in;
  j["published"] = s.published;
  j["connects"] = s.connects;
  j["disconnects"] = s.disconnects;
  j["stalls"] = s.stalls;
  j["loops"] = s.loops;
  j["last_frame_ns"] = s.last_frame_ns;
  // ADR 0110: input arriving but every frame refused is a state of its own, not
  // "streaming": refused_streak counts the frames since the last accepted one.
  j["refused_streak"] = s.refused_streak;
  j["starved"] = s.starved;
  j["starvations"] = s.starvations;
  if (s.protocol_version != 0) {
    j["protocol_version"] = s.protocol_version;
  }
  if (!s.service_version.empty()) {
    j["service_version"] = s.service_version;
  }
  j["shm_rejected"] = s.shm_rejected;
  j["rate_hz"] = s.validation.rate_hz;
  // Every counter the source keeps (format_status() has the same), by name: parse errors
  // per reason (Leap, replay), datagrams per receiver status (UDP), the validator's totals.
  nlohmann::json parse = nlohmann::json::object();
  for (std::size_t p = 1; p < comms::kParseStatusCount; ++p) {
    parse[comms::to_string(static_cast<comms::ParseStatus>(p))] = s.parse_errors[p];
  }
  j["parse_errors"] = parse;
  nlohmann::json udp = nlohmann::json::object();
  for (std::size_t d = 0; d < comms::kDatagramStatusCount; ++d) {
    udp[comms::to_string(static_cast<comms::DatagramStatus>(d))] = s.datagrams[d];
  }
  j["udp"] = udp;
  j["udp_resyncs"] = s.udp_resyncs;
  j["dds"] = {{"wrong_frame", s.dds.wrong_frame},
              {"bad_orientation", s.dds.bad_orientation},
              {"foreign_writer", s.dds.foreign_writer},
              {"stale", s.dds.stale},
              {"writer_switches", s.dds.writer_switches},
              {"refused", s.dds.refused},
              {"resyncs", s.dds.resyncs}};
  const comms::ValidatorCounters& v = s.validation;
  j["validation"] = {{"frames_in", v.frames_in},
                     {"frames_accepted", v.frames_accepted},
                     {"frames_rejected", v.frames_rejected},
                     {"hands_accepted", v.hands_accepted},
                     {"hands_rejected", v.hands_rejected},
                     {"acquisitions", v.acquisitions},
                     {"gaps", v.gaps},
                     {"resyncs", v.resyncs},
                     {"discontinuities", v.discontinuities}};
  nlohmann::json rej = nlohmann::json::object();
  for (std::size_t r = 1; r < comms::kRejectReasonCount; ++r) {
    if (s.validation.by_reason[r] != 0) {
      rej[comms::to_string(static_cast<comms::RejectReason>(r))] = s.validation.by_reason[r];
    }
  }
  j["rejections"] = rej;
  return j;
}

std::string status_summary(const rt::ControllerStatus& s) {
  std::uint64_t inter = 0;
  for (const auto& arm : s.interventions) {
    for (std::uint64_t n : arm) {
      inter += n;
    }
  }
  return "ticks " + std::to_string(s.tick) + ", IK frames " + std::to_string(s.ik_frames) +
         ", slips " + std::to_string(s.timing.slips) + ", interventions " + std::to_string(inter) +
         ", last fault " + rt::to_string(s.last_fault);
}

}  // namespace c3::teleop
