// c3-teleop's configuration: every module's config struct in one place, with the TOML
// keys that set them (build_schema) and the cross-module fix-ups (finalize).
//
// Host code, start-up only. Defaults are the modules' own initialisers; the TOML file
// (--config) overrides any subset; `c3-teleop --print-config` prints all of it.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "c3/app/config_schema.hpp"
#include "c3/comms/source_spec.hpp"
#include "c3/hal/canopen/config.hpp"
#include "c3/hal/sim_bus.hpp"
#include "c3/rt/controller.hpp"
#include "c3/rt/live_runtime.hpp"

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
  [[nodiscard]] std::string validate() const;
};

struct TeleopConfig {
  rt::ControllerConfig controller = rt::default_controller_config();
  rt::LiveConfig live{};
  hal::SimBusConfig sim{};
  double sim_transport_delay_s = 0.0005;  // applied to every joint of the SimBus
  hal::CanOpenConfig canopen = hal::make_default_canopen_config();
  std::vector<std::string> canopen_interfaces{"can0", "can1"};
  std::string canopen_log;  // candump log path; empty: none
  comms::InputConfig input{};
  ReportConfig report{};
  bool servo_on_at_start = false;   // live: servo on as soon as the bus is up
  double shutdown_timeout_s = 3.0;  // live: controlled stop + servo off must finish in this
};

// Binds every key to `c`. The schema holds pointers into `c`: keep `c` alive and in place.
app::ConfigSchema build_schema(TeleopConfig& c);

// After loading: derive what depends on several keys (one cell for kin and the
// supervisor, the RT period everywhere it is needed, the SimBus start pose). Returns a
// reason on failure. Idempotent; the schema runs it as its last validator, so a loaded
// file has passed it already.
std::optional<std::string> finalize(TeleopConfig& c);

// The timing the chosen bus (--bus sim|mock|canopen) needs to agree with the rest: the
// feedback timeout must exceed the longest interval between two feedback samples (canopen:
// the SYNC period rt.period_us x canopen.sync_period_ticks, plus a late TPDO; sim: the
// exchange period). Otherwise every servo-on faults. The error names the key and the line
// of the file loaded into `schema`. Call after finalize().
std::optional<app::ConfigError> check_bus_timing(const TeleopConfig& c, std::string_view bus,
                                                 const app::ConfigSchema& schema);

}  // namespace c3::teleop
