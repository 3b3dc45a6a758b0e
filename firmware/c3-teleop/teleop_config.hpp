// c3-teleop's configuration: every module's config struct in one place, the composition of
// their parameter tables into one schema (build_schema) and the cross-module fix-ups
// (finalize).
//
// Host code, start-up only. Defaults are the modules' own initialisers; the TOML file
// (--config) overrides any subset; `c3-teleop --print-config` prints all of it.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "c3/app/config_schema.hpp"
#include "c3/comms/dds_config.hpp"
#include "c3/comms/source_spec.hpp"
#include "c3/core/config_error.hpp"
#include "c3/core/params.hpp"
#include "c3/hal/canopen/config.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/live_runtime.hpp"

#include "ui_server.hpp"

namespace c3::teleop {

// The simulation report's own parameters (docs/operator.md).
struct ReportConfig {
  double start_delay_s = 0.3;  // simulated time between servo on and the first frame
  double tail_s = 1.0;         // simulated time after the last frame (stop, servo off)
  // Refuse a recording that needs more simulated time than this (start delay, frames, tail):
  // every tick keeps a telemetry row in memory (about 0.65 kB at 100 us: 6.5 MB/s).
  double max_simulated_s = 300.0;
  double latency_tolerance_mm = 0.5;  // "reached" distance for the latency measure
  double latency_window_s = 0.3;      // latency search horizon after each frame
  int tick_csv_decimation = 10;       // ticks_<arm>.csv keeps every N-th tick (1 kHz)
  // x-axis frequency response (seed Fig. 5.15): synthetic hand moving sinusoidally along
  // the tracker's x, one frequency at a time.
  bool sweep = true;
  double sweep_amplitude_mm = 5.0;  // hand amplitude (maps 1:1 with the default boxes)
  double sweep_omega_min_rad_s = 2.0;
  double sweep_omega_max_rad_s = 250.0;
  int sweep_points = 20;                  // log-spaced
  double sweep_frame_interval_s = 0.009;  // the recordings' median tracker interval
  double sweep_settle_s = 0.3;            // per frequency, before measuring
  double sweep_measure_s = 0.6;           // per frequency, at least 3 periods are used
  // The ranges of kReportParams, then the sweep's frequencies (min < max < Nyquist).
  [[nodiscard]] ConfigError validate() const;
};

// The report's parameters: offline, like all of report.* (ADR 0072).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kReportParams{
    params::number<&ReportConfig::start_delay_s>("report.start_delay_ms", "ms", params::closed(100.0, 10000.0), "simulated time from servo on to the first frame").scaled(params::kMs).offline(),
    params::number<&ReportConfig::tail_s>("report.tail_ms", "ms", params::closed(0.0, 60000.0), "simulated time after the last frame").scaled(params::kMs).offline(),
    params::number<&ReportConfig::max_simulated_s>("report.max_simulated_ms", "ms", params::closed(1000.0, 3600000.0), "refuse a recording that needs more simulated time (each RT tick keeps a telemetry row in memory, about 6.5 MB per simulated second at 0.1 ms)").scaled(params::kMs).offline(),
    params::number<&ReportConfig::latency_tolerance_mm>("report.latency_tolerance_mm", "mm", params::closed(0.001, 100.0), "latency: the commanded TCP has reached a frame's pose within this").offline(),
    params::number<&ReportConfig::latency_window_s>("report.latency_window_ms", "ms", params::closed(10.0, 10000.0), "latency: search horizon after each frame").scaled(params::kMs).offline(),
    params::integer<&ReportConfig::tick_csv_decimation>("report.tick_csv_decimation", "ticks", params::closed(1, 100000), "ticks_<arm>.csv keeps every N-th tick").offline(),
    params::flag<&ReportConfig::sweep>("report.sweep", "run the x-axis sine sweep (bandwidth)").offline(),
    params::number<&ReportConfig::sweep_amplitude_mm>("report.sweep_amplitude_mm", "mm", params::closed(0.1, 100.0), "sine sweep: hand amplitude along the tracker's x").offline(),
    params::number<&ReportConfig::sweep_omega_min_rad_s>("report.sweep_omega_min_rad_s", "rad/s", params::closed(0.01, 1e4), "sine sweep: lowest frequency").offline(),
    params::number<&ReportConfig::sweep_omega_max_rad_s>("report.sweep_omega_max_rad_s", "rad/s", params::closed(0.01, 1e4), "sine sweep: highest frequency").offline(),
    params::integer<&ReportConfig::sweep_points>("report.sweep_points", "", params::closed(2, 200), "sine sweep: frequencies").offline(),
    params::number<&ReportConfig::sweep_frame_interval_s>("report.sweep_frame_interval_ms", "ms", params::closed(1.0, 100.0), "sine sweep: synthetic tracker frame interval").scaled(params::kMs).offline(),
    params::number<&ReportConfig::sweep_settle_s>("report.sweep_settle_ms", "ms", params::closed(0.0, 10000.0), "sine sweep: settling time per frequency").scaled(params::kMs).offline(),
    params::number<&ReportConfig::sweep_measure_s>("report.sweep_measure_ms", "ms", params::closed(50.0, 60000.0), "sine sweep: measuring time per frequency (at least 3 periods)").scaled(params::kMs).offline(),
};
// clang-format on

struct TeleopConfig {
  rt::ControllerConfig controller = rt::default_controller_config();
  rt::LiveConfig live{};
  hal::SimBusConfig sim{};
  double sim_transport_delay_s = 0.0005;           // applied to every joint of the SimBus
  std::string sim_drive_interpolation = "linear";  // parsed into sim.interpolation
  hal::CanOpenConfig canopen = hal::make_default_canopen_config();
  std::vector<std::string> canopen_interfaces{"can0", "can1"};
  std::string canopen_log;  // candump log path; empty: none
  comms::InputConfig input{};
  comms::DdsConfig dds{};  // ROS 2 over DDS: the state publisher and the dds: input
  ReportConfig report{};
  UiConfig ui{};  // the operator page (ui_server.hpp)
  // Where the simulated arms stand at start (SimBus, the virtual CANopen rig): rad.
  std::array<rt::JointVec, kin::kArms> sim_start_q{kin::default_teleop_home(),
                                                   kin::default_teleop_home()};
  bool servo_on_at_start = false;   // live: servo on as soon as the bus is up
  double shutdown_timeout_s = 3.0;  // live: controlled stop + servo off must finish in this
};

namespace detail {
// Arm `Arm`'s simulated start pose (sim.start_left_deg / sim.start_right_deg).
template <std::size_t Arm>
constexpr params::Param<TeleopConfig> sim_start(std::string_view key, std::string_view doc) {
  return params::numbers_at<TeleopConfig>(
             key, "deg", params::closed(-360.0, 360.0), doc, kin::kJointsPerArm,
             [](const TeleopConfig& c, std::size_t i) { return c.sim_start_q[Arm][i]; },
             [](TeleopConfig& c, std::size_t i, double x) { c.sim_start_q[Arm][i] = x; })
      .scaled(params::kDeg);
}
}  // namespace detail

// The program's own parameters (and those of module fields it sets in finalize()).
// One parameter per line: a table (ADR 0085).
// clang-format off
inline constexpr std::array kTeleopParams{
    params::number<&TeleopConfig::sim_transport_delay_s>("sim.transport_delay_ms", "ms", params::closed(0.0, 100.0), "per joint: setpoint to drive transport delay").scaled(params::kMs).offline(),
    params::text<&TeleopConfig::sim_drive_interpolation>("sim.drive_interpolation", "how the simulated drives interpolate between the targets of two SYNCs: linear (CiA 402 CSP) or cubic (Hermite with the setpoint velocities)").offline(),
    detail::sim_start<0>("sim.start_left_deg", "where the simulated left arm stands at start, J1..J6 (SimBus and the virtual CANopen rig; default: the home pose)").offline(),
    detail::sim_start<1>("sim.start_right_deg", "where the simulated right arm stands at start, J1..J6").offline(),
    params::texts<&TeleopConfig::canopen_interfaces>("canopen.interfaces", "SocketCAN interface per bus (default: can0 = left arm, can1 = right arm)"),
    params::text<&TeleopConfig::canopen_log>("canopen.log", "candump -L log of every frame (empty: none); canplayer replays it"),
    params::flag<&TeleopConfig::servo_on_at_start>("teleop.servo_on_at_start", "live: servo on as soon as the bus is up (else wait for c3-ctl servo-on)"),
    params::number<&TeleopConfig::shutdown_timeout_s>("teleop.shutdown_timeout_ms", "ms", params::closed(100.0, 60000.0), "SIGINT/SIGTERM: controlled stop and servo off must finish within this").scaled(params::kMs),
};
// clang-format on

// Binds every key to `c`. The schema holds pointers into `c`: keep `c` alive and in place.
// `offline`: whether the offline keys (sim.*, report.*) are applied and validated: true for
// simulated drives (--bus sim: the SimBus and the report read them; the virtual CANopen
// rig reads sim.start_*), false for a run on real or mock drives.
app::ConfigSchema build_schema(TeleopConfig& c, bool offline = true);

// After loading: derive what depends on several keys (one cell for kin and the
// supervisor, the RT period everywhere it is needed, the one exchange period and the one
// confidence threshold for every reader, the SimBus start pose), then validate the
// controller and the CANopen master. Idempotent; the schema runs it as a validator, so a
// loaded file has passed it already.
[[nodiscard]] ConfigError finalize(TeleopConfig& c);

// The timing the chosen bus (--bus sim|mock|canopen) needs to agree with the rest: the
// feedback timeout must exceed the longest interval between two feedback samples (canopen:
// the SYNC period rt.period_ms x bus.exchange_period_ticks, plus a late TPDO; sim: the
// exchange period). Otherwise every servo-on faults. The error names the key and the line
// of the file loaded into `schema`. Call after finalize().
std::optional<ConfigError> check_bus_timing(const TeleopConfig& c, std::string_view bus,
                                            const app::ConfigSchema& schema);

// The grippers the chosen bus must realise: an electric gripper (gripper.kind) is a drive
// on the CANopen bus, which --bus canopen drives and --bus sim simulates; --bus mock has
// none, so a controller would command jaws that exist nowhere. Call after finalize().
std::optional<ConfigError> check_bus_grippers(const TeleopConfig& c, std::string_view bus,
                                              const app::ConfigSchema& schema);

}  // namespace c3::teleop
