#include "c3/hal/canopen/bus_load.hpp"

#include <algorithm>
#include <cstdio>
#include <string>

#include "c3/hal/can/can_timing.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

namespace {

FrameClassLoad frame_class(double per_cycle, std::uint32_t bytes, bool fd, std::uint32_t bitrate,
                           std::uint32_t data_bitrate) {
  FrameClassLoad c;
  c.frames_per_cycle = per_cycle;
  c.payload_bytes = bytes;
  const CanFrameBits nominal = can_frame_bits(bytes, fd, fd, false, Stuffing::kNone);
  const CanFrameBits worst = can_frame_bits(bytes, fd, fd, false, Stuffing::kWorstCase);
  c.bits_nominal = nominal.nominal_bits + nominal.data_bits;
  c.bits_worst = worst.nominal_bits + worst.data_bits;
  c.time_worst_us = static_cast<double>(can_frame_time_ns(worst, bitrate, data_bitrate)) / 1000.0;
  return c;
}

double time_us(const FrameClassLoad& c, bool worst, std::uint32_t bitrate,
               std::uint32_t data_bitrate, bool fd) {
  if (worst) {
    return c.time_worst_us;
  }
  const CanFrameBits b = can_frame_bits(c.payload_bytes, fd, fd, false, Stuffing::kNone);
  return static_cast<double>(can_frame_time_ns(b, bitrate, data_bitrate)) / 1000.0;
}

}  // namespace

BusLoadReport compute_bus_load(const CanOpenConfig& config) noexcept {
  BusLoadReport r;
  r.limit = config.bus_load_limit;
  r.within_limit = true;
  const double cycle_us = static_cast<double>(config.timing.sync_period_ns()) / 1000.0;
  for (std::size_t b = 0; b < config.buses.size() && b < hal::kMaxCanBuses; ++b) {
    const CanBusConfig& bc = config.buses[b];
    BusLoad l;
    l.bus = static_cast<std::uint8_t>(b);
    l.bitrate = bc.bitrate;
    l.fd = bc.fd;
    l.data_bitrate = bc.fd ? bc.data_bitrate : 0;
    for (const JointBinding& j : config.joints) {
      if (j.bus == b) {
        ++l.nodes;
      }
    }
    l.cycle_us = cycle_us;
    const double nodes = static_cast<double>(l.nodes);
    const double io_nodes = config.io.enabled && config.io.bus == b ? 1.0 : 0.0;
    double grip_nodes = 0.0;
    for (std::size_t a = 0; a < kin::kArms; ++a) {
      grip_nodes += config.grippers.enabled && config.gripper_bus(a) == b ? 1.0 : 0.0;
    }
    const double hb_per_cycle =
        (nodes + io_nodes + grip_nodes) * cycle_us / (1000.0 * config.timing.drive_heartbeat_ms) +
        (config.timing.master_heartbeat_ms > 0
             ? cycle_us / (1000.0 * config.timing.master_heartbeat_ms)
             : 0.0);
    const std::uint32_t dr = l.data_bitrate;
    // SYNC, NMT, heartbeat and SDO stay classic frames; PDOs use CAN FD when configured.
    l.sync = frame_class(1.0, config.timing.sync_counter ? 1U : 0U, false, bc.bitrate, 0);
    l.rpdo = frame_class(nodes, 6, bc.fd, bc.bitrate, dr);
    l.tpdo = frame_class(nodes, config.torque_feedback ? 8U : 6U, bc.fd, bc.bitrate, dr);
    l.heartbeat = frame_class(hb_per_cycle, 1, false, bc.bitrate, 0);
    l.io = frame_class(2.0 * io_nodes, 1, false, bc.bitrate, 0);
    // Every kGripperPdoEverySyncs SYNCs on average; a command's RPDO1 at once (the peak).
    l.grip = frame_class(2.0 * grip_nodes / kGripperPdoEverySyncs, 6, bc.fd, bc.bitrate, dr);
    const FrameClassLoad* classes[] = {&l.sync, &l.rpdo, &l.tpdo, &l.heartbeat, &l.io, &l.grip};
    const bool fd_of[] = {false, bc.fd, bc.fd, false, false, bc.fd};
    for (std::size_t k = 0; k < 6; ++k) {
      const FrameClassLoad& c = *classes[k];
      l.frames_per_cycle += c.frames_per_cycle;
      l.bits_per_cycle_nominal += c.frames_per_cycle * c.bits_nominal;
      l.bits_per_cycle_worst += c.frames_per_cycle * c.bits_worst;
      l.busy_us_nominal += c.frames_per_cycle * time_us(c, false, bc.bitrate, dr, fd_of[k]);
      l.busy_us_worst += c.frames_per_cycle * c.time_worst_us;
    }
    const double hb_frames_peak =
        nodes + io_nodes + grip_nodes + (config.timing.master_heartbeat_ms > 0 ? 1.0 : 0.0);
    l.peak_cycle_us_worst = l.busy_us_worst +
                            (hb_frames_peak - hb_per_cycle) * l.heartbeat.time_worst_us +
                            (2.0 * grip_nodes - l.grip.frames_per_cycle) * l.grip.time_worst_us;
    l.load_nominal = l.busy_us_nominal / cycle_us;
    l.load_worst = l.busy_us_worst / cycle_us;
    l.peak_cycle_load = l.peak_cycle_us_worst / cycle_us;
    r.max_load_worst = std::max(r.max_load_worst, l.load_worst);
    if (l.load_worst > r.limit || l.peak_cycle_load > 1.0) {
      r.within_limit = false;
    }
    // Cannot fail: one entry per configured bus, at most kMaxCanBuses (the capacity).
    (void)r.buses.push_back(l);
  }
  return r;
}

std::string format_bus_load(const BusLoadReport& report, const CanOpenConfig& config) {
  std::string out;
  char line[256];
  const auto add = [&](const char* s) { out += s; };
  std::snprintf(line, sizeof line,
                "CANopen bus load: SYNC every %d ticks of %lld us = %.0f us (%.1f Hz), "
                "limit %.0f %% (worst-case stuffing)\n",
                config.timing.sync_period_ticks,
                static_cast<long long>(config.timing.rt_period_ns / 1000),
                static_cast<double>(config.timing.sync_period_ns()) / 1000.0,
                1e9 / static_cast<double>(config.timing.sync_period_ns()), 100.0 * report.limit);
  add(line);
  for (const BusLoad& l : report.buses) {
    const char* iface = l.bus < config.buses.size() ? config.buses[l.bus].interface.c_str() : "?";
    if (l.fd) {
      std::snprintf(line, sizeof line, "bus %u (%s): CAN FD %u kbit/s / data %u kbit/s, %u nodes\n",
                    static_cast<unsigned>(l.bus), iface, l.bitrate / 1000U, l.data_bitrate / 1000U,
                    l.nodes);
    } else {
      std::snprintf(line, sizeof line, "bus %u (%s): classic CAN %u kbit/s, %u nodes\n",
                    static_cast<unsigned>(l.bus), iface, l.bitrate / 1000U, l.nodes);
    }
    add(line);
    add("  frame       per cycle  bytes  bits/frame none/worst  us/frame worst\n");
    const struct {
      const char* name;
      const FrameClassLoad* c;
    } rows[] = {{"SYNC", &l.sync},           {"RPDO1", &l.rpdo},  {"TPDO1", &l.tpdo},
                {"heartbeat", &l.heartbeat}, {"I/O PDOs", &l.io}, {"grip PDOs", &l.grip}};
    for (const auto& row : rows) {
      if ((row.c == &l.io || row.c == &l.grip) && row.c->frames_per_cycle == 0.0) {
        continue;  // no safety I/O node / no gripper on this bus
      }
      std::snprintf(line, sizeof line, "  %-10s %10.2f %6u %10u / %-10u %10.1f\n", row.name,
                    row.c->frames_per_cycle, row.c->payload_bytes, row.c->bits_nominal,
                    row.c->bits_worst, row.c->time_worst_us);
      add(line);
    }
    std::snprintf(line, sizeof line,
                  "  total      %10.2f frames, %.0f / %.0f bits per cycle, %.1f / %.1f us busy\n",
                  l.frames_per_cycle, l.bits_per_cycle_nominal, l.bits_per_cycle_worst,
                  l.busy_us_nominal, l.busy_us_worst);
    add(line);
    std::snprintf(line, sizeof line,
                  "  load       %.1f %% no stuffing, %.1f %% worst case; peak cycle (all "
                  "heartbeats at once) %.1f %%\n",
                  100.0 * l.load_nominal, 100.0 * l.load_worst, 100.0 * l.peak_cycle_load);
    add(line);
  }
  std::snprintf(line, sizeof line, "verdict: %s (highest worst-case load %.1f %%, limit %.0f %%)\n",
                report.within_limit ? "OK" : "REFUSED", 100.0 * report.max_load_worst,
                100.0 * report.limit);
  add(line);
  return out;
}

}  // namespace c3::hal
