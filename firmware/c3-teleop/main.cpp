// c3-teleop: the dual-arm teleoperation controller.
//
//   c3-teleop --bus sim --input replay:FILE --report DIR      simulation report (main job)
//   c3-teleop --bus sim|mock|canopen --input SPEC              live controller
//   c3-teleop --bus canopen --bus-load                         bus load of the topology
//   c3-teleop --print-config | --print-config-markdown         every parameter and default
//
// Exit codes: 0 ok; 1 usage; 2 bad configuration; 3 start-up failed (bus, input, socket,
// files); 4 the run ended in Fault (not reset); 5 the simulation found safety violations;
// 6 the report had nothing to evaluate (no usable hand, or no arm engaged).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "c3/app/control_channel.hpp"
#include "c3/app/safe_file.hpp"
#include "c3/comms/source_spec.hpp"
#include "c3/hal/canopen/bus_load.hpp"
#include "c3/hal/canopen/stack.hpp"
#include "c3/hal/mock_bus.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/kin/robot.hpp"
#include "c3/rt/clock.hpp"
#include "c3/rt/live_runtime.hpp"
#include "c3/rt/telemetry.hpp"

#include "jog_command.hpp"
#include "session_analysis.hpp"
#include "session_record.hpp"
#include "sim_io_command.hpp"
#include "sim_report.hpp"
#include "status_json.hpp"
#include "teleop_config.hpp"
#include "ui_scene.hpp"
#if C3_HAVE_DDS
#include "c3/comms/dds_bridge.hpp"
#include "c3/comms/dds_source.hpp"

#include "dds_publish.hpp"
#endif

namespace {

constexpr int kExitOk = 0;
constexpr int kExitUsage = 1;
constexpr int kExitConfig = 2;
constexpr int kExitStartup = 3;
constexpr int kExitFault = 4;
constexpr int kExitNothingEvaluated = 6;  // run_sim_report's own code (5 is its violations)

volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int s) {
  g_signal = s;
}

// Live runs stop in a controlled way (servo off, files closed) on every signal that asks a
// program to end: SIGINT, SIGTERM, SIGHUP (a dropped ssh session or terminal) and SIGQUIT.
// SIGPIPE is ignored: a closed stdout pipe or a client that went away is an EPIPE error
// of that write, never the end of the robot's controller (docs/operator.md).
void install_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (const int s : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) {
    (void)sigaction(s, &sa, nullptr);
  }
  struct sigaction ign {};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  (void)sigaction(SIGPIPE, &ign, nullptr);
}

const char* signal_name(int s) {
  switch (s) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    case SIGQUIT: return "SIGQUIT";
    default: return "signal";
  }
}

// How long the control handler waits for the RT task's verdict on a command. The RT task
// takes commands every tick (<= 10 ms), so this is only reached when it is not running;
// it stays well inside c3-ctl's default 2 s timeout.
constexpr int kVerdictWaitMs = 500;

std::string refusal_text(c3::rt::CommandReason r, c3::rt::State s) {
  using c3::rt::CommandReason;
  const std::string state = c3::rt::to_string(s);
  switch (r) {
    case CommandReason::kNone: return "accepted";
    case CommandReason::kNotServoOff:
      return "the controller is in " + state + "; servo-on waits for the stop to end";
    case CommandReason::kAlreadyOn: return "the arms named are already on (or powering up)";
    case CommandReason::kInFault:
      return "the controller is in Fault (drives off): `c3-ctl reset` first";
    case CommandReason::kAlreadyRequested: return "a servo-on is already powering up the drives";
    case CommandReason::kAlreadyOff: return "the drives are already off (ServoOff)";
    case CommandReason::kNotInFault:
      return "reset only leaves Fault; the controller is in " + state;
    case CommandReason::kEstopNewer:
      return "an e-stop arrived after this reset and stands; reset again to leave Fault";
    case CommandReason::kInvalid: return "invalid command";
    case CommandReason::kBusRefused:
      return "the servo bus refused the request (see the status: bus_refusals)";
    case CommandReason::kNotStandby:
      return "the controller is in " + state +
             "; move-home and jog need Standby (`c3-ctl servo-on`, not teleoperating)";
    case CommandReason::kBusy:
      return "the arm is busy: moving home, in a controlled stop, leaving, or a servo-off is "
             "pending";
    case CommandReason::kNoArm:
      return "the arm is not enabled (rt.arms), or not powered (move-home, jog)";
    case CommandReason::kPathBlocked:
      return "the path to the home pose leaves the safety limits or enters a margin (see "
             "\"blocked\"); move the arm clear first";
    case CommandReason::kMoved:
      return "the arm moved between planning and the RT task's verdict; ask again";
    case CommandReason::kNotEnabled:
      return "the enabling switch is not held in its middle position (safety I/O)";
    case CommandReason::kDoorOpen:
      return "the cell door is open or the light curtain is broken (safety I/O)";
    case CommandReason::kInputsUnhealthy:
      return "the safety inputs are not healthy: release the e-stop (both channels; after a "
             "discrepancy press and release it again), close the door, and check the I/O "
             "node (status: io)";
    case CommandReason::kNoGripper: return "this cell has no grippers (gripper.enabled = false)";
    case CommandReason::kNotPowered:
      return "the controller is in " + state + "; grip needs the arms powered (`c3-ctl servo-on`)";
    case CommandReason::kGripperUnavailable:
      return "that arm's gripper drive is not available (lost, faulted or not enabled: status "
             "arms.<arm>.gripper.valid and faults)";
  }
  return "refused";
}

// The reply to a command once the RT task decided: ok only when it accepted it.
nlohmann::json verdict_json(const std::string& name, std::uint64_t id,
                            const c3::rt::CommandOutcome& o) {
  nlohmann::json j = {
      {"id", id}, {"state", c3::rt::to_string(o.state)}, {"tick", o.tick}, {"t_ns", o.t_ns}};
  if (o.accepted()) {
    j["ok"] = true;
    j["accepted"] = name;
  } else {
    j["ok"] = false;
    j["refused"] = name;
    j["reason"] = c3::rt::to_string(o.reason);
    j["error"] = name + " refused: " + refusal_text(o.reason, o.state);
  }
  return j;
}

// The report's plot script: $C3_PLOT_SCRIPT, else c3-teleop-plot.py next to this binary
// (build/<preset>/bin/ and an installed bin/ both have it), else the source tree's copy.
std::string default_plot_script() {
  if (const char* e = std::getenv("C3_PLOT_SCRIPT"); e != nullptr && *e != '\0') {
    return e;
  }
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const auto next_to = exe.parent_path() / "c3-teleop-plot.py";
    if (std::filesystem::exists(next_to, ec)) {
      return next_to.string();
    }
  }
  return C3_SOURCE_DIR "/scripts/plot_report.py";
}

struct Options {
  std::string config_file;
  bool print_config = false;
  bool print_config_md = false;
  std::string bus = "sim";
  std::string canopen_transport = "socketcan";
  bool bus_load = false;
  std::string input;
  std::string mode;
  std::string report_dir;
  std::string telemetry;
  std::string record_dir;
  std::string analyse_dir;
  std::string effective_config;  // --record: the configuration as TOML, for DIR/config.toml
  std::string control_socket;
  double duration_s = 0.0;
  bool servo_on = false;
  bool no_plots = false;
};

// The servo bus and, for --bus canopen, its CANopen stack (for the boot report).
struct LiveBus {
  std::unique_ptr<c3::hal::ServoBus> bus;
  c3::hal::CanOpenStack* canopen = nullptr;  // no dynamic_cast: the HAL is built without RTTI
  c3::hal::SimBus* sim = nullptr;            // --bus sim: its simulated I/O node (sim-io)
  c3::hal::FakeIoNode* io_node = nullptr;    // --bus canopen, virtual: the fake CiA 401 node
};

// The virtual rig (fake drives in-process) stands at sim.start_*_deg, as the SimBus
// does, and its drives are faster than Table 4.1 so that only the controller's own caps
// shape the motion.
c3::hal::VirtualRigConfig virtual_rig(const c3::teleop::TeleopConfig& cfg) {
  using namespace c3;
  hal::VirtualRigConfig rig;
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    rig.initial_q_rad[j] = cfg.sim.initial_q[j];
  }
  double fastest_counts_s = 0.0;
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    const double per_rad = cfg.canopen.joints[j].scaling.counts_per_rad();
    fastest_counts_s =
        std::max(fastest_counts_s,
                 per_rad * cfg.controller.safety.model.limits.qd_max[j % kin::kJointsPerArm]);
  }
  rig.drive.max_velocity_counts_s =
      std::max(rig.drive.max_velocity_counts_s, 1.5 * fastest_counts_s);
  rig.io.initial_inputs = rt::healthy_inputs(cfg.controller.io);  // a healthy cell at rest
  return rig;
}

// Builds the --bus the options name and opens it. Returns kExitOk or the exit code.
int open_bus(const c3::teleop::TeleopConfig& cfg, const Options& opt, LiveBus& out) {
  using namespace c3;
  if (opt.bus == "sim") {
    auto sim = std::make_unique<hal::SimBus>(cfg.sim);
    out.sim = sim.get();
    out.bus = std::move(sim);
  } else if (opt.bus == "mock") {
    auto mock = std::make_unique<hal::MockBus>();
    if (cfg.controller.io.enabled) {  // a healthy I/O node that never changes
      mock->set_io(true, true, rt::healthy_inputs(cfg.controller.io));
    }
    out.bus = std::move(mock);
  } else {
    hal::CanTransportKind kind{};
    if (!hal::parse_transport_kind(opt.canopen_transport, kind)) {
      std::fprintf(stderr, "c3-teleop: --canopen-transport must be socketcan or virtual\n");
      return kExitUsage;
    }
    std::string err;
    auto b = hal::CanOpenStack::create(cfg.canopen, kind, virtual_rig(cfg), &err);
    if (!b) {
      std::fprintf(stderr, "c3-teleop: canopen: %s\n", err.c_str());
      return kExitStartup;
    }
    out.canopen = b.get();
    out.io_node = b->io_node();
    out.bus = std::move(b);
  }
  std::printf("c3-teleop: opening the %s bus\n", out.bus->name());
  if (const hal::BusStatus s = out.bus->open(); s != hal::BusStatus::kOk) {
    std::string detail;
    if (out.canopen != nullptr) {
      detail = ": " + out.canopen->master().boot_report().message;
    }
    std::fprintf(stderr, "c3-teleop: the %s bus did not open (%s)%s\n", out.bus->name(),
                 hal::to_string(s), detail.c_str());
    return kExitStartup;
  }
  return kExitOk;
}

// The InputSource of spec (not started); nullptr with a message if it cannot be built.
std::unique_ptr<c3::comms::InputSource> make_input(const c3::teleop::TeleopConfig& cfg,
                                                   const c3::comms::SourceSpec& spec,
                                                   std::string* err) {
  if (spec.kind != c3::comms::SourceKind::kDds) {
    return c3::comms::make_source(spec, cfg.input, err);
  }
#if C3_HAVE_DDS
  return c3::comms::make_dds_source(spec, cfg.input, cfg.dds, err);
#else
  *err = "this c3-teleop was built without DDS (C3_WITH_DDS=OFF)";
  return nullptr;
#endif
}

// Parses --input and starts that source. Returns kExitOk or the exit code (the bus stays
// open: the caller closes it).
int start_input(const c3::teleop::TeleopConfig& cfg, const Options& opt,
                std::unique_ptr<c3::comms::InputSource>& source,
                c3::teleop::SessionRecord* record) {
  using namespace c3;
  std::string err;
  const auto spec = comms::parse_source_spec(opt.input, &err);
  if (!spec) {
    std::fprintf(stderr, "c3-teleop: %s\n", err.c_str());
    return kExitUsage;
  }
  source = make_input(cfg, *spec, &err);
  if (source && record != nullptr) {
    record->attach(*source);  // before the input thread runs: every frame is recorded
  }
  if (!source || !source->start(&err)) {
    std::fprintf(stderr, "c3-teleop: input %s: %s\n", opt.input.c_str(), err.c_str());
    return kExitStartup;
  }
  return kExitOk;
}

// The telemetry logger: CSV files beside `csv` (--telemetry FILE, or --record's), else only
// the tap (status).
bool open_telemetry(c3::rt::TelemetryLogger& logger, const std::string& csv, bool create_new) {
  c3::rt::LoggerOptions lo;
  lo.t0_ns = c3::rt::monotonic_ns();
  lo.create_new = create_new;  // --record: new files only (ADR 0108)
  if (csv.empty()) {
    logger.open_tap_only(lo);
    return true;
  }
  const std::filesystem::path p(csv);
  const std::string stem = (p.parent_path() / p.stem()).string();
  if (!logger.open_files(csv.c_str(), (stem + "-ik.csv").c_str(), (stem + "-events.csv").c_str(),
                         lo)) {
    std::fprintf(stderr, "c3-teleop: telemetry: %s\n", logger.error());
    return false;
  }
  return true;
}

// Queues a command for the RT task and answers with its verdict: a deferred reply that the
// server's loop polls (it never blocks other clients).
c3::app::ControlResponse await_verdict(c3::rt::Controller& ctl, const std::string& name,
                                       const c3::rt::CommandTicket& t, bool estop,
                                       const nlohmann::json& extra = nlohmann::json::object()) {
  using namespace c3;
  if (t.status != rt::CommandStatus::kOk) {
    return nlohmann::json{{"ok", false},
                          {"reason", "queue_full"},
                          {"error", name + " not queued: the command queue is full"}};
  }
  const std::uint64_t id = t.id;
  rt::Controller* c = &ctl;
  return app::ControlResponse::deferred(
      [c, name, id, estop, extra](bool expired) -> std::optional<nlohmann::json> {
        rt::CommandOutcome o;
        const bool decided = estop ? (o = c->estop_taken()).id >= id : c->outcome(id, o);
        if (decided) {
          nlohmann::json j = verdict_json(name, id, o);
          j.update(extra);
          return j;
        }
        if (!expired) {
          return std::nullopt;
        }
        // Not "failed": the request is still there and the RT task acts on it when it
        // runs. Saying it failed would be false.
        const std::string what =
            estop ? "e-stop requested; the RT task has not confirmed it within " +
                        std::to_string(kVerdictWaitMs) +
                        " ms. The request stays raised and acts at the RT task's next tick"
                  : name + " is queued; the RT task has not decided on it within " +
                        std::to_string(kVerdictWaitMs) + " ms and may still act on it";
        return nlohmann::json{{"ok", false}, {"pending", true}, {"id", id}, {"error", what}};
      },
      kVerdictWaitMs);
}

c3::app::ControlResponse queue_command(c3::rt::Controller& ctl, const std::string& name,
                                       c3::rt::CommandKind k) {
  return await_verdict(ctl, name, ctl.submit(k), k == c3::rt::CommandKind::kEstop);
}

// The arms a command names: "left", "right", "both" or nothing (both). Empty: not an arm.
std::optional<std::uint8_t> arms_named(const std::vector<std::string>& w) {
  if (w.size() < 2 || w[1] == "both") {
    return c3::rt::kArmsBoth;
  }
  if (w[1] == "left") {
    return c3::rt::kArmLeftBit;
  }
  if (w[1] == "right") {
    return c3::rt::kArmRightBit;
  }
  return std::nullopt;
}

// move-home [left|right|both]: planned and checked here (Controller::move_home), then the
// RT task's verdict. A blocked path is refused with where and why.
c3::app::ControlResponse move_home_command(c3::rt::Controller& ctl,
                                           const std::vector<std::string>& w) {
  using namespace c3;
  const std::optional<std::uint8_t> arms = arms_named(w);
  if (w.size() > 2 || !arms) {
    return nlohmann::json{{"ok", false}, {"error", "usage: move-home [left|right|both]"}};
  }
  const rt::MoveRequest r = ctl.move_home(*arms);
  if (r.reason != rt::CommandReason::kNone) {
    const rt::RtPublished p = ctl.published();
    nlohmann::json j = {{"ok", false},
                        {"refused", "move-home"},
                        {"state", rt::to_string(p.state)},
                        {"reason", rt::to_string(r.reason)},
                        {"error", "move-home refused: " + refusal_text(r.reason, p.state)}};
    if (r.reason == rt::CommandReason::kPathBlocked) {
      j["blocked"] = {{"issue", rt::to_string(r.blocked.issue)},
                      {"arm", r.blocked.issue == rt::PoseIssue::kDistance
                                  ? "both"
                                  : (r.blocked.arm == 0 ? "left" : "right")},
                      {"at_fraction", r.blocked_at}};
    }
    return j;
  }
  return await_verdict(ctl, "move-home", r.ticket, false, {{"duration_s", r.duration_s}});
}

#if C3_HAVE_DDS
using DdsPublisher = c3::teleop::DdsStatePublisher;
#else
struct DdsPublisher {};  // never made: the build has no DDS
#endif

// jog ARM ...: one hold-to-run request (jog_command.hpp), then the RT task's verdict.
c3::app::ControlResponse jog_command(c3::rt::Controller& ctl, const std::vector<std::string>& w) {
  using namespace c3;
  std::string err;
  const std::optional<rt::JogRequest> r = teleop::parse_jog(w, &err);
  if (!r) {
    return nlohmann::json{{"ok", false}, {"error", err}};
  }
  const std::uint64_t seq = ctl.jog(*r);
  rt::Controller* c = &ctl;
  const std::uint8_t arm = r->arm;
  const nlohmann::json extra = {{"arm", arm == 0 ? "left" : "right"},
                                {"frame", rt::to_string(r->frame)}};
  return app::ControlResponse::deferred(
      [c, seq, arm, extra](bool expired) -> std::optional<nlohmann::json> {
        rt::CommandOutcome o;
        if (c->jog_outcome(arm, seq, o)) {
          nlohmann::json j = verdict_json("jog", seq, o);
          j.update(extra);
          return j;
        }
        if (!expired) {
          return std::nullopt;
        }
        return nlohmann::json{
            {"ok", false},
            {"pending", true},
            {"id", seq},
            {"error", "jog: the RT task has not decided within " + std::to_string(kVerdictWaitMs) +
                          " ms; without newer requests the arm does not move"}};
      },
      kVerdictWaitMs);
}

// What the live controller is made of once it runs; the control handler reads it.
struct Live {
  c3::rt::Controller& ctl;
  c3::hal::ServoBus& bus;
  c3::comms::InputSource& source;
  c3::rt::LiveRuntime& runtime;
  DdsPublisher* dds = nullptr;             // dds.enabled
  c3::hal::SimBus* sim = nullptr;          // --bus sim
  c3::hal::FakeIoNode* io_node = nullptr;  // --bus canopen --canopen-transport virtual
  const c3::rt::SafetyIoConfig* io = nullptr;
  const c3::rt::TelemetryLogger* logger = nullptr;    // its write errors, in the status
  const c3::teleop::SessionRecord* record = nullptr;  // --record
};

// dds.enabled: the DDS bridge and what feeds it (the logger's tap, the status).
struct LiveDds {
#if C3_HAVE_DDS
  std::unique_ptr<c3::comms::DdsBridge> bridge;
#endif
  std::unique_ptr<DdsPublisher> publisher;
  void stop() noexcept {
#if C3_HAVE_DDS
    if (bridge) {
      bridge->stop();  // after the last drain: what it posted is written
    }
#endif
  }
};

// Starts DDS if the config asks for it. False (with the message printed) if it cannot.
bool start_dds(const c3::teleop::TeleopConfig& cfg, c3::rt::TelemetryLogger& logger, LiveDds& out) {
  if (!cfg.dds.enabled) {
    return true;
  }
#if C3_HAVE_DDS
  std::string err;
  out.bridge = c3::comms::DdsBridge::create(cfg.dds, &err);
  if (!out.bridge) {
    std::fprintf(stderr, "c3-teleop: %s\n", err.c_str());
    return false;
  }
  out.publisher = std::make_unique<c3::teleop::DdsStatePublisher>(cfg, *out.bridge);
  logger.set_tap(out.publisher->tap());
  std::printf(
      "c3-teleop: DDS on (domain %lld, namespace \"%s\"): joint_states, "
      "joint_commands, tf, diagnostics, left/right_hand_target\n",
      static_cast<long long>(cfg.dds.domain_id), cfg.dds.ros_namespace.c_str());
  return true;
#else
  (void)logger;
  (void)out;
  std::fprintf(stderr,
               "c3-teleop: dds.enabled: this c3-teleop was built without DDS "
               "(C3_WITH_DDS=OFF)\n");
  return false;
#endif
}

// Diagnostics over DDS at their rate (dds.enabled).
void publish_status(const Live& live, const c3::rt::ControllerStatus& st) {
#if C3_HAVE_DDS
  if (live.dds != nullptr) {
    live.dds->on_status(st, live.source.status(), c3::rt::monotonic_ns());
  }
#else
  (void)live;
  (void)st;
#endif
}

// sim-io: the inputs of the simulated safety I/O node (--bus sim) or of the fake CiA 401
// node (--bus canopen --canopen-transport virtual), with safety_io.enabled.
c3::app::ControlResponse sim_io_command(const Live& live, const std::vector<std::string>& w) {
  using namespace c3;
  if ((live.sim == nullptr && live.io_node == nullptr) || !live.io->enabled) {
    return nlohmann::json{{"ok", false},
                          {"error",
                           "sim-io sets a simulated safety I/O node: --bus sim, or --bus "
                           "canopen --canopen-transport virtual, with safety_io.enabled = true"}};
  }
  std::string err;
  const std::uint8_t now = live.sim != nullptr ? live.sim->io_inputs() : live.io_node->inputs();
  const std::optional<teleop::SimIoChange> c = teleop::parse_sim_io(w, *live.io, now, &err);
  if (!c) {
    return nlohmann::json{{"ok", false}, {"error", err}};
  }
  if (live.sim != nullptr) {
    live.sim->set_io_inputs(c->inputs);
    if (c->lost) {
      live.sim->set_io_lost(*c->lost);
    }
  } else {
    live.io_node->set_inputs(c->inputs);
    if (c->lost) {
      live.io_node->set_silent(*c->lost);  // a silent node: no heartbeat, no TPDO
    }
  }
  return nlohmann::json{{"ok", true}, {"command", "sim-io"}, {"inputs", c->inputs}};
}

// grip open|close [left|right|both]: the RT task's verdict (powered: Standby, Teleop or
// Stopping; the arm in the servo set, the guards closed); the hand's next change of level overrides
// it again.
c3::app::ControlResponse grip_command(c3::rt::Controller& ctl, const std::vector<std::string>& w) {
  using namespace c3;
  const std::vector<std::string> rest(w.begin() + (w.size() > 1 ? 1 : 0), w.end());
  const std::optional<std::uint8_t> arms = arms_named(rest);
  if (w.size() < 2 || w.size() > 3 || (w[1] != "open" && w[1] != "close") || !arms) {
    return nlohmann::json{{"ok", false}, {"error", "usage: grip open|close [left|right|both]"}};
  }
  const rt::CommandKind k =
      w[1] == "close" ? rt::CommandKind::kGripClose : rt::CommandKind::kGripOpen;
  return await_verdict(ctl, "grip " + w[1], ctl.submit(k, *arms), false);
}

// The control channel's commands: servo-on, servo-off, move-home, jog, grip, estop, reset,
// status, sim-io.
// `c3-ctl status`'s reply (and the operator page's status stream).
nlohmann::json status_reply(const Live& live) {
  nlohmann::json j = c3::teleop::status_json(live.ctl.status());
  j["ok"] = true;
  j["bus"] = live.bus.name();
  j["input"] = c3::teleop::input_status_json(live.source.status());
  const c3::rt::SchedulingReport& rt = live.runtime.report().rt;
  if (live.record != nullptr && live.logger != nullptr) {
    // A failed write is said at once on stderr and stays visible here (issue 30 item 8).
    const std::string tel = live.logger->write_error();
    const std::uint64_t frames = live.record->frame_write_failures();
    j["record"] = {{"dir", live.record->dir().string()},
                   {"complete_so_far", tel.empty() && frames == 0},
                   {"telemetry_write_error", tel},
                   {"frame_write_failures", frames}};
  }
  j["scheduling"] = {{"rt", live.runtime.report().rt_scheduling},
                     {"pm_qos",
                      {{"held", rt.pm_qos_us >= 0},
                       {"cpu_dma_latency_us", rt.pm_qos_us},
                       {"note", rt.pm_qos_note.data()}}}};
  return j;
}

c3::app::ControlServer::Handler control_handler(const Live& live) {
  using namespace c3;
  return [live](const std::vector<std::string>& w) -> app::ControlResponse {
    if (w[0] == "move-home") {
      return move_home_command(live.ctl, w);
    }
    if (w[0] == "jog") {
      return jog_command(live.ctl, w);
    }
    if (w[0] == "sim-io") {
      return sim_io_command(live, w);
    }
    if (w[0] == "grip") {
      return grip_command(live.ctl, w);
    }
    if (w[0] == "servo-on" || w[0] == "servo-off") {
      const std::optional<std::uint8_t> arms = arms_named(w);
      if (w.size() > 2 || !arms) {
        return nlohmann::json{{"ok", false}, {"error", "usage: " + w[0] + " [left|right|both]"}};
      }
      const rt::CommandKind k =
          w[0] == "servo-on" ? rt::CommandKind::kServoOn : rt::CommandKind::kServoOff;
      return await_verdict(live.ctl, w[0], live.ctl.submit(k, *arms), false);
    }
    if (w.size() > 1) {
      return nlohmann::json{{"ok", false}, {"error", w[0] + " takes no argument"}};
    }
    if (w[0] == "estop")
      return queue_command(live.ctl, w[0], rt::CommandKind::kEstop);
    if (w[0] == "reset")
      return queue_command(live.ctl, w[0], rt::CommandKind::kReset);
    if (w[0] == "status") {
      return status_reply(live);
    }
    return nlohmann::json{
        {"ok", false},
        {"error",
         "unknown command '" + w[0] +
             "' (servo-on, servo-off, move-home, jog, grip, estop, reset, status, sim-io)"}};
  };
}

// Runs until a stop signal, --duration or the end of a replay (once the controller is back
// at rest), printing state changes. Says which of those ended it.
const char* run_until_stop(const Live& live, c3::rt::TelemetryLogger& logger, const Options& opt) {
  using namespace c3;
  const std::int64_t t_start = rt::monotonic_ns();
  rt::State last = rt::State::kServoOff;
  bool source_done = false;
  while (g_signal == 0) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    logger.drain(live.ctl);
    const rt::ControllerStatus st = live.ctl.status();
    publish_status(live, st);
    if (st.state != last) {
      std::printf("c3-teleop: state %s -> %s\n", rt::to_string(last), rt::to_string(st.state));
      last = st.state;
    }
    if (opt.duration_s > 0.0 &&
        static_cast<double>(rt::monotonic_ns() - t_start) * 1e-9 >= opt.duration_s) {
      break;
    }
    // A replay that ended: stop once the controller is back at rest.
    if (live.runtime.ik_source_closed()) {
      source_done = true;
      if (st.state != rt::State::kTeleop && st.state != rt::State::kStopping) {
        break;
      }
    }
  }
  const int sig = g_signal;
  return sig != 0 ? signal_name(sig) : source_done ? "input finished" : "duration reached";
}

// Servo off, then waits (at most shutdown_timeout_s) for every drive to be off. Returns the
// last status seen.
c3::rt::ControllerStatus servo_off_and_wait(const c3::teleop::TeleopConfig& cfg,
                                            c3::rt::Controller& ctl,
                                            c3::rt::TelemetryLogger& logger) {
  using namespace c3;
  (void)ctl.servo_off();
  const std::int64_t deadline =
      rt::monotonic_ns() + static_cast<std::int64_t>(cfg.shutdown_timeout_s * 1e9);
  rt::ControllerStatus st = ctl.status();
  while (rt::monotonic_ns() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    logger.drain(ctl);
    st = ctl.status();
    if (st.state == rt::State::kServoOff || st.state == rt::State::kFault) {
      bool off = true;
      for (auto p : st.power) {
        off = off && (p == hal::PowerState::kOff || p == hal::PowerState::kFault);
      }
      if (off) {
        break;
      }
    }
  }
  return st;
}

// --record DIR: the session's directory, frames file and session.json, before anything
// runs. Null (with the message printed) if it cannot be made.
std::unique_ptr<c3::teleop::SessionRecord> open_record(const c3::teleop::TeleopConfig& cfg,
                                                       const Options& opt) {
  auto record = std::make_unique<c3::teleop::SessionRecord>();
  std::string err;
  const nlohmann::json what = {{"input", opt.input},
                               {"bus", opt.bus},
                               {"canopen_transport", opt.canopen_transport},
                               {"config_file", opt.config_file},
                               {"mode", c3::kin::to_string(cfg.controller.ik.mapping.mode)},
                               {"rt_period_ns", cfg.controller.period_ns}};
  if (!record->open(opt.record_dir, what, opt.effective_config, &err)) {
    std::fprintf(stderr, "c3-teleop: %s\n", err.c_str());
    return nullptr;
  }
  return record;
}

// After the run: the frames file closed, session.json completed. False (printed) on error.
bool finish_record(c3::teleop::SessionRecord& record, const c3::rt::ControllerStatus& st,
                   const c3::rt::Controller& ctl, const c3::comms::InputSource& source,
                   const Options& opt) {
  std::string err;
  if (!record.finish(st, source.status(),
                     {ctl.interpolator(0).plan_limits(), ctl.interpolator(1).plan_limits()},
                     &err)) {
    std::fprintf(stderr, "c3-teleop: %s\n", err.c_str());
    return false;
  }
  std::printf("c3-teleop: session recorded in %s (frames.v6.jsonl.gz, telemetry, session.json)\n",
              opt.record_dir.c_str());
  return true;
}

// ui.enabled: the operator page, beside the control socket and with its handler. A page
// that cannot listen is said loudly and the controller runs on without it: the page is a
// view and a console, the safety functions do not depend on it (ADR 0105).
struct LiveUi {
  std::unique_ptr<c3::teleop::SceneTracker> scene;  // the logger's tap: outlives the logger's use
  std::unique_ptr<c3::teleop::UiServer> server;
};

LiveUi start_ui(const c3::teleop::TeleopConfig& tc, const Live& live,
                c3::rt::TelemetryLogger& logger) {
  const c3::teleop::UiConfig& cfg = tc.ui;
  LiveUi out;
  if (!cfg.enabled) {
    return out;
  }
  out.scene = std::make_unique<c3::teleop::SceneTracker>(tc);
  logger.set_tap(out.scene->tap(logger.tap()));
  c3::teleop::SceneTracker* scene = out.scene.get();
  auto ui = std::make_unique<c3::teleop::UiServer>(
      cfg, control_handler(live),
      c3::teleop::UiServer::Sources{[live] { return status_reply(live); },
                                    [scene] { return scene->scene(); },
                                    c3::teleop::scene_model(tc)});
  if (auto e = ui->start()) {
    std::fprintf(stderr,
                 "c3-teleop: WARNING: no operator page: %s (ui.enabled = false to not ask)\n",
                 e->c_str());
    return out;
  }
  for (const std::string& w : ui->warnings()) {
    std::fprintf(stderr, "c3-teleop: WARNING: %s\n", w.c_str());
  }
  std::printf("c3-teleop: operator page %s (action token %s)\n", ui->url().c_str(),
              ui->token().c_str());
  // The address with the token after '#' (never sent over the wire): the page takes it, acts
  // with it and keeps the operator's place when strangers hold every other (ADR 0109).
  std::printf("c3-teleop: open %s#token=%s\n", ui->url().c_str(), ui->token().c_str());
  if (!ui->loopback()) {
    std::fprintf(stderr,
                 "c3-teleop: WARNING: the operator page listens on %s, reachable from other "
                 "machines: anyone there sees the cell and can press its e-stop; actions need "
                 "the token. Prefer loopback and an ssh tunnel (docs/operator.md)\n",
                 cfg.listen.c_str());
  }
  std::fflush(stdout);
  out.server = std::move(ui);
  return out;
}

// The live controller: control socket, bus, input, RT threads, control channel; runs until
// asked to stop, then a controlled stop. Returns the exit code.
int run_live(c3::teleop::TeleopConfig& cfg, const Options& opt) {
  using namespace c3;
  install_stop_signals();
  // The control socket first: a second controller on the same path refuses to start here,
  // before it opens a bus that the first one is driving.
  const std::string sock =
      opt.control_socket.empty() ? app::default_control_socket() : opt.control_socket;
  app::ControlServer server(sock);
  if (auto e = server.claim()) {
    std::fprintf(stderr, "c3-teleop: control socket: %s\n", e->c_str());
    return kExitStartup;
  }
  std::unique_ptr<teleop::SessionRecord> record;
  if (!opt.record_dir.empty() && !(record = open_record(cfg, opt))) {
    return kExitStartup;
  }
  LiveBus lb;
  if (const int rc = open_bus(cfg, opt, lb); rc != kExitOk) {
    return rc;
  }
  hal::ServoBus& bus = *lb.bus;
  std::unique_ptr<comms::InputSource> source;
  if (const int rc = start_input(cfg, opt, source, record.get()); rc != kExitOk) {
    bus.close();
    return rc;
  }
  const auto not_started = [&] {  // the input and the bus run: both end before the exit
    source->stop();
    bus.close();
    return kExitStartup;
  };
  auto ctl = std::make_unique<rt::Controller>(cfg.controller, bus);
  rt::TelemetryLogger logger;
  LiveDds dds;
  if (!open_telemetry(logger, record ? record->telemetry_csv() : opt.telemetry,
                      record != nullptr) ||
      !start_dds(cfg, logger, dds)) {
    return not_started();
  }
  rt::LiveRuntime runtime(*ctl, source->frames(), cfg.live);
  if (const rt::ExecStatus s = runtime.start(); s != rt::ExecStatus::kOk) {
    std::fprintf(stderr, "c3-teleop: the RT threads did not start: %s\n", rt::to_string(s));
    return not_started();
  }
  Live live{*ctl,   bus,        *source,           runtime, dds.publisher.get(),
            lb.sim, lb.io_node, &cfg.controller.io};
  live.logger = &logger;
  live.record = record.get();
  if (auto e = server.start(control_handler(live))) {
    std::fprintf(stderr, "c3-teleop: control socket: %s\n", e->c_str());
    runtime.stop();
    return not_started();
  }
  std::printf("c3-teleop: running (bus %s, input %s, mode %s); control: c3-ctl --socket %s\n",
              bus.name(), opt.input.c_str(), kin::to_string(cfg.controller.ik.mapping.mode),
              sock.c_str());
  LiveUi ui = start_ui(cfg, live, logger);
  if (opt.servo_on || cfg.servo_on_at_start)
    (void)ctl->servo_on();
  const char* why = run_until_stop(live, logger, opt);
  std::printf("c3-teleop: %s: controlled stop and servo off\n", why);
  const rt::ControllerStatus st = servo_off_and_wait(cfg, *ctl, logger);
  server.stop();
  ui.server.reset();  // the page, like the control socket, takes no more actions
  runtime.stop();
  logger.drain(*ctl);
  logger.close();
  dds.stop();
  source->stop();
  bus.close();
  std::printf("c3-teleop: stopped in %s; %s\n", rt::to_string(st.state),
              teleop::status_summary(st).c_str());
  if (record && !finish_record(*record, st, *ctl, *source, opt)) {
    return kExitStartup;
  }
  // A Fault that an operator reset during the run is not the run's outcome.
  return st.state == rt::State::kFault ? kExitFault : kExitOk;
}

// The command line into `opt`. Returns an exit code when the program should end here
// (--help, a usage error), nothing when it should go on.
std::optional<int> parse_command_line(int argc, char** argv, Options& opt) {
  CLI::App app{"c3-teleop: hard real-time dual-arm teleoperation controller for the Epson C3"};
  // No CLI11 ExistingFile check: a missing or unreadable file is a bad configuration
  // (exit 2, from load_file in main), like every other config error.
  app.add_option("-c,--config", opt.config_file, "TOML configuration file");
  app.add_flag("--print-config", opt.print_config,
               "print every parameter with its current value as TOML, then exit");
  app.add_flag("--print-config-markdown", opt.print_config_md,
               "print the parameter table as Markdown, then exit");
  app.add_option("--bus", opt.bus, "servo bus")->check(CLI::IsMember({"sim", "mock", "canopen"}));
  app.add_option("--canopen-transport", opt.canopen_transport,
                 "with --bus canopen: socketcan (the interfaces of canopen.interfaces) or "
                 "virtual (in-process fake drives)")
      ->check(CLI::IsMember({"socketcan", "virtual"}));
  app.add_flag("--bus-load", opt.bus_load,
               "with --bus canopen: print the bus load of the topology and exit");
  app.add_option("--input", opt.input,
                 "leap[:URL] | replay:FILE | shm:NAME | udp:[ADDR:]PORT | dds:TOPIC");
  app.add_option("--mode", opt.mode, "mirror | direct (overrides mapping.mode)")
      ->check(CLI::IsMember({"mirror", "direct"}));
  app.add_option("--report", opt.report_dir,
                 "simulation report: run --input replay:FILE in simulated time and write "
                 "report.json, report.md and plots into DIR");
  app.add_option("--telemetry", opt.telemetry,
                 "write the RT telemetry CSV to FILE (and FILE-ik.csv, FILE-events.csv)");
  app.add_option("--record", opt.record_dir,
                 "live: keep the session in DIR: every frame the validator saw "
                 "(frames.v6.jsonl.gz, replayable), the telemetry and events, session.json")
      ->excludes("--telemetry");
  app.add_option("--analyse", opt.analyse_dir,
                 "the report of a session recorded with --record DIR: report.json, report.md "
                 "and plots into DIR, the plant figures from the drives' measured feedback "
                 "(config: DIR/config.toml unless --config; a session without it is refused)")
      ->excludes("--record", "--report", "--input", "--telemetry", "--bus-load");
  app.add_option("--control-socket", opt.control_socket, "control socket path (live)");
  app.add_option("--duration", opt.duration_s, "live: stop after this many seconds")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--servo-on", opt.servo_on, "live: servo on at start (else: c3-ctl servo-on)");
  app.add_flag("--no-plots", opt.no_plots, "report: skip the PNG plots");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitUsage;
  }
  return std::nullopt;
}

// --bus-load: the bus load of the CANopen topology. Exit 2 when it is over the limit.
int print_bus_load(const c3::teleop::TeleopConfig& cfg, const Options& opt) {
  if (opt.bus != "canopen") {
    std::fprintf(stderr, "c3-teleop: --bus-load needs --bus canopen\n");
    return kExitUsage;
  }
  const c3::hal::BusLoadReport r = c3::hal::compute_bus_load(cfg.canopen);
  std::printf("%s", c3::hal::format_bus_load(r, cfg.canopen).c_str());
  return r.within_limit ? kExitOk : kExitConfig;
}

// What a written report lacks but stands without (report.html without its 3D view).
void print_warnings(const c3::teleop::SimReportResult& res) {
  for (const std::string& w : res.warnings) {
    std::fprintf(stderr, "c3-teleop: warning: %s\n", w.c_str());
  }
}

// --report DIR: the simulation report of a replayed recording.
int write_sim_report(const c3::teleop::TeleopConfig& cfg, const Options& opt) {
  if (opt.bus != "sim" || opt.input.rfind("replay:", 0) != 0) {
    std::fprintf(stderr, "c3-teleop: --report needs --bus sim and --input replay:FILE\n");
    return kExitUsage;
  }
  c3::teleop::SimReportRequest req;
  req.recording = opt.input.substr(7);
  req.report_dir = opt.report_dir;
  req.telemetry_csv = opt.telemetry;
  req.plot_script = opt.no_plots ? std::string() : default_plot_script();
  std::printf("c3-teleop: simulating %s (mode %s) in simulated time\n", req.recording.c_str(),
              c3::kin::to_string(cfg.controller.ik.mapping.mode));
  const auto res = c3::teleop::run_sim_report(cfg, req);
  print_warnings(res);
  // A report that could not be made (exit 3: recording, directory, memory) or that has
  // nothing in it (6) is an error: stderr. A finished one (0, 4, 5) says where it is on
  // stdout.
  const bool failed = res.exit_code == kExitStartup || res.exit_code == kExitNothingEvaluated;
  std::fprintf(failed ? stderr : stdout, "c3-teleop: %s\n", res.message.c_str());
  return res.exit_code;
}

// --analyse DIR: the report of a recorded live session.
int analyse_session(const c3::teleop::TeleopConfig& cfg, const Options& opt) {
  c3::teleop::AnalyseRequest req;
  req.session_dir = opt.analyse_dir;
  req.config_file = opt.config_file;
  req.plot_script = opt.no_plots ? std::string() : default_plot_script();
  std::printf("c3-teleop: analysing the session in %s\n", req.session_dir.c_str());
  const auto res = c3::teleop::run_session_analysis(cfg, req);
  print_warnings(res);
  const bool failed = res.exit_code == kExitStartup || res.exit_code == kExitNothingEvaluated;
  std::fprintf(failed ? stderr : stdout, "c3-teleop: %s\n", res.message.c_str());
  return res.exit_code;
}

// What the options ask for once the configuration stands: the bus load, the report or the
// live controller.
int run_command(c3::teleop::TeleopConfig& cfg, const Options& opt) {
  if (opt.bus_load) {
    return print_bus_load(cfg, opt);
  }
  if (!opt.analyse_dir.empty()) {
    return analyse_session(cfg, opt);
  }
  if (opt.input.empty()) {
    std::fprintf(stderr, "c3-teleop: --input is required (see --help)\n");
    return kExitUsage;
  }
  if (!opt.report_dir.empty()) {
    if (!opt.record_dir.empty()) {
      std::fprintf(stderr, "c3-teleop: --record is for a live run, not --report\n");
      return kExitUsage;
    }
    return write_sim_report(cfg, opt);
  }
  return run_live(cfg, opt);
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  if (const std::optional<int> rc = parse_command_line(argc, argv, opt)) {
    return *rc;
  }

  auto cfg = std::make_unique<c3::teleop::TeleopConfig>();
  // Offline keys (sim.*, report.*) only where they are read: with simulated drives, the
  // SimBus or the virtual CANopen rig (ADR 0072, 0096). A run on real or mock drives
  // ignores them, so they can never stop it from starting.
  // An analysis reads report.* (and the recorded sim.* keys) like a simulation report.
  const bool simulated_drives = opt.bus == "sim" || !opt.analyse_dir.empty() ||
                                (opt.bus == "canopen" && opt.canopen_transport == "virtual");
  // --analyse: the session's own configuration, or --config; never the defaults (ADR 0108).
  // It is read as a regular file of the folder (no symlink followed), like every other file.
  std::optional<std::string> session_config;
  if (!opt.analyse_dir.empty() && opt.config_file.empty()) {
    std::string err;
    const std::optional<std::string> p = c3::teleop::session_config_file(opt.analyse_dir, &err);
    if (p) {
      session_config = c3::app::read_regular_file(*p, c3::teleop::kMaxConfigBytes, &err);
    }
    if (!session_config) {
      std::fprintf(stderr, "c3-teleop: --analyse: cannot read %s\n", err.c_str());
      return kExitStartup;
    }
    opt.config_file = *p;
  }
  c3::app::ConfigSchema schema = c3::teleop::build_schema(*cfg, simulated_drives);
  if (!opt.config_file.empty()) {
    if (auto e = session_config ? schema.load_string(*session_config, opt.config_file)
                                : schema.load_file(opt.config_file)) {
      std::fprintf(stderr, "c3-teleop: bad configuration: %s\n", e->to_string().c_str());
      return kExitConfig;
    }
    for (const std::string& w : schema.warnings()) {
      std::fprintf(stderr, "c3-teleop: warning: %s\n", w.c_str());
    }
  } else if (auto e = schema.validate()) {
    std::fprintf(stderr, "c3-teleop: bad configuration: %s\n", e->to_string().c_str());
    return kExitConfig;
  }
  if (!opt.mode.empty()) {
    cfg->controller.ik.mapping.mode =
        opt.mode == "mirror" ? c3::kin::MapMode::kMirror : c3::kin::MapMode::kDirect;
  }
  if (const c3::ConfigError e = c3::teleop::finalize(*cfg); !e.ok()) {
    std::fprintf(stderr, "c3-teleop: bad configuration: %s\n", e.message().c_str());
    return kExitConfig;
  }
  if (auto e = c3::teleop::check_bus_grippers(*cfg, opt.bus, schema)) {
    std::fprintf(stderr, "c3-teleop: bad configuration for --bus %s: %s\n", opt.bus.c_str(),
                 e->to_string().c_str());
    return kExitConfig;
  }
  if (auto e = c3::teleop::check_bus_timing(*cfg, opt.bus, schema)) {
    std::fprintf(stderr, "c3-teleop: bad configuration for --bus %s: %s\n", opt.bus.c_str(),
                 e->to_string().c_str());
    return kExitConfig;
  }
  if (opt.print_config) {
    std::printf("# c3-teleop configuration (defaults unless --config changed them)\n%s",
                schema.to_toml().c_str());
    return kExitOk;
  }
  if (opt.print_config_md) {
    std::printf("%s", schema.to_markdown().c_str());
    return kExitOk;
  }
  if (!opt.record_dir.empty()) {
    opt.effective_config = schema.to_toml();
  }
  return run_command(*cfg, opt);
}
