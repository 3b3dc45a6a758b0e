// c3-canopen-check: the CANopen master against real (or fake) CiA 402 drives on SocketCAN.
//
//   c3-canopen-check --iface can0,can1                  # boot, servo on, move, servo off
//   c3-canopen-check --iface vcan0,vcan1 --inject-fake-fault --log run.log
//   c3-canopen-check --iface can0,can1 --bus-load       # print the load, touch nothing
//
// Steps, each printed as "check: <step>: ok|FAIL ...": bus load, optionally a self-test of
// the SocketCAN channel (--socketcan-selftest), boot (open), servo on of
// both arms, a sine of --amplitude-rad about the start position on every joint for
// --seconds, optionally a fault injected into a fake drive (SDO 0x2F00; refused unless
// 0x1018:01 shows the fake drive's vendor id) with its detection time and a fault reset,
// servo off, close. The last line is "RESULT PASS" or "RESULT FAIL: <reason>"; the exit
// status is 0 on pass, 1 on fail, 2 on bad arguments.
//
// --relaxed widens the timing supervision (TPDO deadline = the whole cycle, 10 missed
// cycles, 0.5 s heartbeat timeout) for machines without real-time behaviour, such as a
// TCG-emulated VM; timings there mean nothing, the protocol is what is checked.
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <CLI/CLI.hpp>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "c3/hal/can/socketcan.hpp"
#include "c3/hal/canopen/bus_load.hpp"
#include "c3/hal/canopen/canopen_bus.hpp"
#include "c3/hal/canopen/protocol.hpp"
#include "c3/hal/sizes.hpp"
#include "c3/kin/robot.hpp"

namespace {

using namespace c3::hal;
namespace cfg = c3::cfg;
namespace kin = c3::kin;
namespace hal = c3::hal;

constexpr std::uint32_t kFakeVendorId = 0x000000C3;  // FakeDrive's 0x1018:01

struct Loop {
  CanOpenBus& bus;
  std::int64_t period_ns;
  std::int64_t next = 0;
  std::uint64_t ticks = 0;
  std::uint64_t late = 0;  // slips: ticks that started more than a period late (skipped)
  Feedback fb{};
  Setpoints sp{};
  BusStatus last_read = BusStatus::kOk;
  BusStatus last_write = BusStatus::kOk;

  void tick() {
    if (next == 0) {
      next = monotonic_now_ns();
    }
    next += period_ns;
    timespec ts{static_cast<time_t>(next / 1'000'000'000), static_cast<long>(next % 1'000'000'000)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::int64_t now = monotonic_now_ns();
    if (now - next > period_ns) {
      // Slipped by more than a tick: skip the missed ticks instead of replaying them in a
      // burst (that would send SYNCs back to back), and count the slip.
      ++late;
      next = now;
    }
    last_read = bus.read_feedback(now, fb);
    last_write = bus.write_setpoints(now, sp);
    ++ticks;
  }
  // Ticks until pred(), or -1 after max_ticks.
  long until(const std::function<bool()>& pred, long max_ticks,
             const std::function<void()>& each = {}) {
    for (long i = 1; i <= max_ticks; ++i) {
      if (each) {
        each();
      }
      tick();
      if (pred()) {
        return i;
      }
    }
    return -1;
  }
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, sep)) {
    if (!item.empty()) {
      out.push_back(item);
    }
  }
  return out;
}

int fail(const std::string& why) {
  std::printf("RESULT FAIL: %s\n", why.c_str());
  std::fflush(stdout);
  return 1;
}

std::string faults_text(std::uint32_t f) {
  static const char* const kNames[] = {
      "drive",         "emergency",  "heartbeat_lost", "feedback_missing", "following_error",
      "bus_off",       "tx_overrun", "rx_overflow",    "bus_error",        "feedback_frozen",
      "power_timeout", "protocol",   "warning"};
  std::string s;
  for (unsigned b = 0; b < 13; ++b) {
    if ((f & (1U << b)) != 0) {
      s += (s.empty() ? "" : ",");
      s += kNames[b];
    }
  }
  return s.empty() ? "none" : s;
}

// One expedited SDO on a raw channel, without blocking the RT loop: the request goes out
// now; the loop's per-tick hook looks for the answer.
struct RawSdo {
  SocketCanChannel ch;
  std::uint8_t node;
  bool answered = false;
  co::SdoMessage answer{};

  RawSdo(const std::string& iface, std::uint8_t n) : ch(iface, options(n)), node(n) {}
  static ChannelOptions options(std::uint8_t n) {
    ChannelOptions o;
    (void)o.ids.push_back(co::kCobSdoTx + n);  // fits: the first id of an empty list
    return o;
  }
  bool send(const CanFrame& f) {
    answered = false;
    return ch.send(&f, 1).count == 1;
  }
  void poll() {
    CanRxFrame rx[8];
    const CanIoResult r = ch.receive(rx, 8);
    for (std::size_t i = 0; i < r.count; ++i) {
      const auto m = co::decode_sdo(rx[i].frame, true);
      if (m.ok()) {
        answer = m.value();
        answered = true;
      }
    }
  }
};

// The SocketCAN channel against the real kernel, on ids no CANopen node uses (0x7E1..3):
// exact-id filters, batched sends (more than one sendmmsg batch), receive timestamps, and
// the SO_RXQ_OVFL drop count of a socket with a tiny receive buffer. The kernel stamps a
// received frame with the drops that happened before it was queued, so the drops of a
// burst show on the first frame after it.
constexpr std::uint32_t kSelftestFirstId = 0x7E1;
constexpr std::uint32_t kSelftestLastId = 0x7E3;
constexpr std::size_t kSelftestFrames = 120;
constexpr std::size_t kSelftestFiltered = 80;  // the frames on 0x7E1 and 0x7E3
// Every push_back into a filter list below (at most these ids) fits: a (void) there
// discards a result that is always true.
static_assert(kMaxChannelFilters >= kSelftestLastId - kSelftestFirstId + 1);

// The three sockets of the self-test: a sender, one filtered to 0x7E1 and 0x7E3, and one
// with a tiny receive buffer on the test's ids only.
struct SelftestSockets {
  static ChannelOptions filtered() {
    ChannelOptions o;
    (void)o.ids.push_back(kSelftestFirstId);  // fits: see the static_assert
    (void)o.ids.push_back(kSelftestLastId);
    return o;
  }
  static ChannelOptions tiny() {
    ChannelOptions o;
    o.rx_buffer_bytes = 1;  // the kernel raises it to its minimum: a few frames
    // Only the test's own ids: the fake drives may be booting on the same bus, and a
    // boot-up frame in this socket would break the kept + dropped count.
    for (std::uint32_t id = kSelftestFirstId; id <= kSelftestLastId; ++id) {
      (void)o.ids.push_back(id);  // fits: see the static_assert
    }
    return o;
  }
  explicit SelftestSockets(const std::string& iface)
      : tx(iface, ChannelOptions{}), rx(iface, filtered()), small(iface, tiny()) {}
  bool ok(std::string& why) const {
    for (const SocketCanChannel* ch : {&tx, &rx, &small}) {
      if (ch->status() != CanStatus::kOk) {
        why = ch->error_text();
        return false;
      }
    }
    return true;
  }
  SocketCanChannel tx;
  SocketCanChannel rx;
  SocketCanChannel small;
};

std::vector<CanFrame> selftest_frames() {
  std::vector<CanFrame> frames(kSelftestFrames);
  for (std::size_t i = 0; i < kSelftestFrames; ++i) {
    frames[i].id = kSelftestFirstId + static_cast<std::uint32_t>(i % 3);
    frames[i].len = 2;
    frames[i].data[0] = static_cast<std::uint8_t>(i);
  }
  return frames;
}

// The filtered socket got exactly the 0x7E1 and 0x7E3 frames, in order, each stamped
// inside the send call [t0, t1].
bool check_filtered(SocketCanChannel& rx, std::int64_t t0, std::int64_t t1, std::string& why) {
  std::vector<CanRxFrame> got(2 * kSelftestFrames);
  std::size_t n = 0;
  for (int tries = 0; tries < 100 && n < kSelftestFiltered; ++tries) {
    n += rx.receive(got.data() + n, got.size() - n).count;
    if (n < kSelftestFiltered) {
      rx.wait_readable(10'000'000);
    }
  }
  if (n != kSelftestFiltered) {
    why = "filtered socket received " + std::to_string(n) + " frames, expected 80";
    return false;
  }
  for (std::size_t i = 0; i < n; ++i) {
    const CanRxFrame& f = got[i];
    const std::size_t want = (i / 2) * 3 + (i % 2 == 0 ? 0 : 2);  // 0x7E1, 0x7E3 in order
    if (f.frame.id == 0x7E2 || f.frame.data[0] != static_cast<std::uint8_t>(want)) {
      why = "filtered socket: unexpected frame " + std::to_string(f.frame.id) + " at " +
            std::to_string(i);
      return false;
    }
    // SO_TIMESTAMPNS (realtime) converted to monotonic: inside the send call, give or take
    // the clock conversion and an emulated machine's slowness.
    if (f.timestamp_ns < t0 - 50'000'000 || f.timestamp_ns > t1 + 50'000'000) {
      why = "receive timestamp " + std::to_string(f.timestamp_ns - t0) + " ns after the send";
      return false;
    }
  }
  return true;
}

// The tiny-buffer socket: what it kept of the burst, plus one probe frame sent after it
// (which carries the burst's drop count), against SO_RXQ_OVFL. Prints the self-test line.
bool check_overflow_count(SelftestSockets& s, const std::string& iface, const CanFrame& probe,
                          std::string& why) {
  std::vector<CanRxFrame> got(2 * kSelftestFrames);
  std::size_t k = 0;
  for (;;) {
    const CanIoResult r = s.small.receive(got.data(), got.size());
    k += r.count;
    if (r.count == 0) {
      break;
    }
  }
  // Unchecked: a probe that did not go out is missing from the kept + dropped sum below.
  (void)s.tx.send(&probe, 1);
  s.small.wait_readable(100'000'000);
  k += s.small.receive(got.data(), got.size()).count;
  const std::uint64_t dropped = s.small.rx_dropped();
  std::printf(
      "check: socketcan self-test on %s: %zu frames in %zu-frame batches, filters "
      "passed 80/120, timestamps within the send, tiny-buffer socket kept %zu and "
      "SO_RXQ_OVFL reported %llu dropped\n",
      iface.c_str(), kSelftestFrames, static_cast<std::size_t>(hal::kCanTxBatch), k,
      static_cast<unsigned long long>(dropped));
  if (dropped == 0 || k + dropped != kSelftestFrames + 1) {
    why = "SO_RXQ_OVFL: kept " + std::to_string(k) + " + dropped " + std::to_string(dropped) +
          " != " + std::to_string(kSelftestFrames + 1);
    return false;
  }
  return true;
}

bool socketcan_selftest(const std::string& iface, std::string& why) {
  SelftestSockets s(iface);
  if (!s.ok(why)) {
    return false;
  }
  const std::vector<CanFrame> frames = selftest_frames();
  const std::int64_t t0 = monotonic_now_ns();
  const CanIoResult sent = s.tx.send(frames.data(), kSelftestFrames);
  const std::int64_t t1 = monotonic_now_ns();
  if (sent.count != kSelftestFrames) {
    why = "sent " + std::to_string(sent.count) + " of " + std::to_string(kSelftestFrames) + " (" +
          to_string(sent.status) + ")";
    return false;
  }
  return check_filtered(s.rx, t0, t1, why) && check_overflow_count(s, iface, frames[0], why);
}

struct Options {
  std::string ifaces = "can0,can1";
  int nodes_per_bus = 6;
  std::string log_path;
  int tick_us = 100;
  int sync_ticks = hal::kBusExchangeTicks;
  double seconds = 2.0;
  double amplitude = 0.05;
  bool inject = false;
  bool relaxed = false;
  bool bus_load_only = false;
  bool fd = false;
  bool rt = false;
  bool selftest = false;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("--iface", o.ifaces, "SocketCAN interfaces, one bus each, comma separated")
      ->capture_default_str();
  app.add_option("--nodes-per-bus", o.nodes_per_bus, "joints per bus (node ids 1..n)")
      ->check(CLI::Range(1, 12))
      ->capture_default_str();
  app.add_option("--log", o.log_path, "candump -L log of every frame");
  app.add_option("--tick-us", o.tick_us, "RT tick")
      ->check(CLI::Range(20, 10000))
      ->capture_default_str();
  app.add_option("--sync-ticks", o.sync_ticks, "SYNC period in ticks")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  app.add_option("--seconds", o.seconds, "duration of the motion")->capture_default_str();
  app.add_option("--amplitude-rad", o.amplitude, "sine amplitude per joint")->capture_default_str();
  app.add_flag("--inject-fake-fault", o.inject, "fault a fake drive (0x2F00) and reset it");
  app.add_flag("--relaxed", o.relaxed, "wide timing supervision (emulated machines)");
  app.add_flag("--bus-load", o.bus_load_only, "print the bus load of the topology and exit");
  app.add_flag("--fd", o.fd, "CAN FD PDOs");
  app.add_flag("--rt", o.rt, "SCHED_FIFO 90 and mlockall (needs the privilege)");
  app.add_flag("--socketcan-selftest", o.selftest,
               "first test the SocketCAN channel itself (filters, batches, timestamps, "
               "overflow count) on ids 0x7E1..0x7E3 of the first interface");
}

// The topology (buses, node ids), timing and supervision from the options; false (with the
// reason on stderr) when they do not make a valid configuration.
bool make_config(const Options& o, const std::vector<std::string>& names, CanOpenConfig& c) {
  c = make_default_canopen_config();
  const auto per_bus = static_cast<std::size_t>(o.nodes_per_bus);
  const std::size_t need = (kin::kJoints + per_bus - 1) / per_bus;
  if (names.size() < need || names.size() > hal::kMaxCanBuses) {
    std::fprintf(stderr, "c3-canopen-check: %zu joints at %d per bus need %zu interfaces\n",
                 kin::kJoints, o.nodes_per_bus, need);
    return false;
  }
  c.buses.clear();
  for (std::size_t b = 0; b < need; ++b) {
    CanBusConfig bc;
    bc.interface = names[b];
    bc.fd = o.fd;
    c.buses.push_back(bc);
  }
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    c.joints[j].bus = static_cast<std::uint8_t>(j / per_bus);
    c.joints[j].node_id = static_cast<std::uint8_t>(j % per_bus + 1);
  }
  c.timing.rt_period_ns = static_cast<std::int64_t>(o.tick_us) * 1000;
  c.timing.sync_period_ticks = o.sync_ticks;
  c.log.path = o.log_path;
  if (o.relaxed) {
    c.timing.tpdo_deadline_fraction = 1.0;
    c.timing.tpdo_miss_limit = 10;
    c.timing.heartbeat_timeout_ms = 500;
    c.timing.drive_master_timeout_ms = 1000;
    c.power.step_timeout_ns = 2'000'000'000;
    c.monitor.frozen_cycles = 0;
    c.boot.sdo_timeout_ns = 500'000'000;
  }
  const c3::ConfigError ce = c.validate();
  if (!ce.ok()) {
    std::fprintf(stderr, "c3-canopen-check: %s\n", ce.message().c_str());
    return false;
  }
  return true;
}

void try_realtime() {
  sched_param p{};
  p.sched_priority = cfg::kRtTask.priority;
  if (sched_setscheduler(0, SCHED_FIFO, &p) != 0 || mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    std::printf("check: rt: FAIL (%s); continuing without\n", std::strerror(errno));
  }
}

// What the steps of a run share. The steps below return the reason of a failure, which
// main() turns into the RESULT line; each prints its own "check:" line.
struct Run {
  const Options& opt;
  const std::vector<std::string>& names;
  const CanOpenConfig& c;
  CanOpenBus& bus;
  Loop& loop;
  long per_s;                              // RT ticks per second
  std::array<double, kin::kJoints> q0{};   // where the joints were at servo on
  std::array<double, kin::kJoints> cmd{};  // the last motion command

  [[nodiscard]] bool both_on() const {
    return loop.fb.power[0] == PowerState::kOn && loop.fb.power[1] == PowerState::kOn;
  }
};
using StepResult = std::optional<std::string>;  // nullopt: ok

// The request statuses below are unchecked on purpose: the verdict is the power state
// each step waits for, and a refused request fails that wait with its own reason.
StepResult servo_on(Run& r) {
  r.loop.tick();
  r.loop.sp.q_rad = r.loop.fb.q_rad;
  r.loop.sp.active = {true, true};
  r.q0 = r.loop.fb.q_rad;
  (void)r.bus.request_power(kin::Arm::kLeft, true);
  (void)r.bus.request_power(kin::Arm::kRight, true);
  const long on_ticks = r.loop.until([&] { return r.both_on(); }, 3 * r.per_s);
  std::printf("check: servo on: %s after %ld ticks, faults %s\n", on_ticks > 0 ? "ok" : "FAIL",
              on_ticks, faults_text(r.loop.fb.faults).c_str());
  if (on_ticks < 0) {
    return "servo on did not complete";
  }
  return std::nullopt;
}

// A sine about q0 on every joint; the drives must follow within the amplitude (after
// 0.3 s of settling). Then back to q0, slowly.
StepResult csp_motion(Run& r) {
  Loop& loop = r.loop;
  const double amplitude = r.opt.amplitude;
  double worst = 0.0;
  const long motion_ticks = static_cast<long>(r.opt.seconds * static_cast<double>(r.per_s));
  const double dt = static_cast<double>(r.c.timing.rt_period_ns) * 1e-9;
  for (long k = 0; k < motion_ticks; ++k) {
    const double t = static_cast<double>(k) * dt;
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      r.cmd[j] = r.q0[j] + amplitude * std::sin(2.0 * std::numbers::pi * 0.5 * t);
      loop.sp.q_rad[j] = r.cmd[j];
    }
    loop.tick();
    if (loop.fb.faults != 0) {
      return "fault during motion: " + faults_text(loop.fb.faults);
    }
    if (t > 0.3) {
      for (std::size_t j = 0; j < kin::kJoints; ++j) {
        worst = std::max(worst, std::abs(r.cmd[j] - loop.fb.q_rad[j]));
      }
    }
  }
  std::printf("check: csp motion: %s, %.1f s, max |command - feedback| %.5f rad\n",
              worst < amplitude ? "ok" : "FAIL", r.opt.seconds, worst);
  if (worst >= amplitude) {
    return "the drives did not follow";
  }
  const double half_s = static_cast<double>(r.per_s) / 2.0;
  for (long k = 0; k < r.per_s / 2; ++k) {
    for (std::size_t j = 0; j < kin::kJoints; ++j) {
      loop.sp.q_rad[j] = r.cmd[j] + (r.q0[j] - r.cmd[j]) * static_cast<double>(k) / half_s;
    }
    loop.tick();
  }
  loop.sp.q_rad = r.q0;
  return std::nullopt;
}

// Only a c3 fake drive (0x1018:01) takes the fault: on a real drive 0x2F00 may mean
// anything. The sends are unchecked: a lost request shows as no answer, or no fault, below.
StepResult inject_fault(Run& r, RawSdo& sdo, std::size_t j) {
  Loop& loop = r.loop;
  if (sdo.ch.status() != CanStatus::kOk) {
    return "raw SDO channel: " + sdo.ch.error_text();
  }
  (void)sdo.send(co::make_sdo_upload_request(sdo.node, 0x1018, 1));
  // The tick count is not needed: sdo.answered is the verdict.
  (void)loop.until([&] { return sdo.answered; }, r.per_s, [&] { sdo.poll(); });
  if (!sdo.answered || sdo.answer.kind != co::SdoKind::kUploadResponse ||
      sdo.answer.value != kFakeVendorId) {
    return "refusing to inject a fault: node is not a c3 fake drive (0x1018:01)";
  }
  (void)sdo.send(
      co::make_sdo_download_request(sdo.node, co::kObjFaultInject, 0, co::kEmcyOverCurrent, 2));
  const long seen = loop.until(
      [&] {
        return (loop.fb.joint_faults[j] & (kFaultDrive | kFaultEmergency)) != 0 &&
               loop.fb.power[0] == PowerState::kFault;
      },
      r.per_s, [&] { sdo.poll(); });
  std::printf("check: injected drive fault: %s after %ld ticks, faults %s, left %s right %s\n",
              seen > 0 ? "detected" : "FAIL", seen, faults_text(loop.fb.faults).c_str(),
              to_string(loop.fb.power[0]), to_string(loop.fb.power[1]));
  if (seen < 0) {
    return "the injected fault was not detected";
  }
  if (loop.fb.power[1] != PowerState::kOn) {
    return "the right arm stopped for a left-arm fault";
  }
  return std::nullopt;
}

// After the injected fault: let the left arm's quick stop complete, reset, servo on again.
// The reset's and the request's statuses are unchecked: the waits below are the verdict.
StepResult reset_after_fault(Run& r) {
  Loop& loop = r.loop;
  (void)loop.until([] { return false; }, r.per_s / 5);  // a fixed wait: never true
  (void)r.bus.fault_reset();
  const long reset = loop.until(
      [&] { return loop.fb.faults == 0 && loop.fb.power[0] == PowerState::kOff; }, 2 * r.per_s);
  std::printf("check: fault reset: %s after %ld ticks\n", reset > 0 ? "ok" : "FAIL", reset);
  if (reset < 0) {
    return "fault reset did not clear: " + faults_text(loop.fb.faults);
  }
  loop.sp.q_rad = loop.fb.q_rad;
  (void)r.bus.request_power(kin::Arm::kLeft, true);
  const long again = loop.until([&] { return r.both_on(); }, 3 * r.per_s);
  std::printf("check: servo on after reset: %s after %ld ticks\n", again > 0 ? "ok" : "FAIL",
              again);
  if (again < 0) {
    return "servo on after the reset did not complete";
  }
  return std::nullopt;
}

StepResult fault_injection(Run& r) {
  const std::size_t j = 2;  // left arm, node 3 on the first bus
  RawSdo sdo(r.names[0], r.c.joints[j].node_id);
  if (StepResult e = inject_fault(r, sdo, j)) {
    return e;
  }
  return reset_after_fault(r);
}

StepResult servo_off(Run& r) {
  Loop& loop = r.loop;
  (void)r.bus.request_power(kin::Arm::kLeft, false);  // unchecked: see servo_on()
  (void)r.bus.request_power(kin::Arm::kRight, false);
  const long off = loop.until(
      [&] { return loop.fb.power[0] == PowerState::kOff && loop.fb.power[1] == PowerState::kOff; },
      3 * r.per_s);
  std::printf("check: servo off: %s after %ld ticks\n", off > 0 ? "ok" : "FAIL", off);
  if (off < 0) {
    return "servo off did not complete";
  }
  return std::nullopt;
}

void print_node_diagnostics(const CanOpenDiagnostics& d) {
  for (std::size_t j = 0; j < kin::kJoints; ++j) {
    const CanOpenNodeDiag& n = d.nodes[j];
    std::printf(
        "node: joint %2zu bus %u id %3u %-20s tpdo %llu late %llu missed %llu emcy %llu "
        "malformed %llu faults %s\n",
        j, n.bus, n.node_id, co::to_string(n.state),
        static_cast<unsigned long long>(n.tpdo_received),
        static_cast<unsigned long long>(n.tpdo_late),
        static_cast<unsigned long long>(n.tpdo_missed),
        static_cast<unsigned long long>(n.emcy_received),
        static_cast<unsigned long long>(n.malformed), faults_text(n.faults).c_str());
  }
}

void print_bus_diagnostics(const CanOpenDiagnostics& d, const std::vector<std::string>& names) {
  for (std::size_t b = 0; b < d.buses.size(); ++b) {
    const CanOpenBusDiag& x = d.buses[b];
    std::printf(
        "bus: %zu %s syncs %llu sent %llu received %llu tx_overruns %llu rx_dropped %llu "
        "error_frames %llu unexpected %llu\n",
        b, names[b].c_str(), static_cast<unsigned long long>(x.syncs_sent),
        static_cast<unsigned long long>(x.frames_sent),
        static_cast<unsigned long long>(x.frames_received),
        static_cast<unsigned long long>(x.tx_overruns),
        static_cast<unsigned long long>(x.rx_dropped),
        static_cast<unsigned long long>(x.error_frames),
        static_cast<unsigned long long>(x.unexpected));
  }
}

// Closes the bus, then prints what it counted and the RT loop's own figures.
void close_and_report(Run& r) {
  CanOpenDiagnostics d;
  r.bus.diagnostics(d);
  r.bus.close();
  print_node_diagnostics(d);
  print_bus_diagnostics(d, r.names);
  std::printf("check: rt loop: %llu ticks, %llu started more than one period late\n",
              static_cast<unsigned long long>(r.loop.ticks),
              static_cast<unsigned long long>(r.loop.late));
  if (!r.opt.log_path.empty()) {
    std::printf("check: candump log: %s (%llu frames, %llu dropped)\n", r.opt.log_path.c_str(),
                static_cast<unsigned long long>(d.log_written),
                static_cast<unsigned long long>(d.log_dropped));
  }
}

// Boot, then the steps in order; the first failure ends the run.
int run_check(const Options& o, const std::vector<std::string>& names, const CanOpenConfig& c) {
  SocketCanTransport transport(names);
  CanOpenBus bus(c, transport);
  const BusStatus open = bus.open();
  std::printf("check: boot: %s (%s) %s\n", open == BusStatus::kOk ? "ok" : "FAIL", to_string(open),
              bus.boot_report().message.c_str());
  if (open != BusStatus::kOk) {
    return fail(std::string("boot: ") + bus.boot_report().message);
  }
  std::fflush(stdout);
  Loop loop{bus, c.timing.rt_period_ns};
  Run r{o, names, c, bus, loop, 1'000'000'000L / c.timing.rt_period_ns};
  if (StepResult e = servo_on(r)) {
    return fail(*e);
  }
  if (StepResult e = csp_motion(r)) {
    return fail(*e);
  }
  if (o.inject) {
    if (StepResult e = fault_injection(r)) {
      return fail(*e);
    }
  }
  if (StepResult e = servo_off(r)) {
    return fail(*e);
  }
  close_and_report(r);
  std::printf("RESULT PASS\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"CANopen CiA 402 master check on SocketCAN"};
  Options o;
  add_options(app, o);
  CLI11_PARSE(app, argc, argv);

  const std::vector<std::string> names = split(o.ifaces, ',');
  CanOpenConfig c;
  if (!make_config(o, names, c)) {
    return 2;
  }
  const BusLoadReport load = compute_bus_load(c);
  std::printf("%s", format_bus_load(load, c).c_str());
  if (o.bus_load_only) {
    return load.within_limit ? 0 : 1;
  }
  std::printf("check: bus load: %s\n", load.within_limit ? "ok" : "FAIL");
  if (!load.within_limit) {
    return fail("bus load above the limit");
  }
  if (o.rt) {
    try_realtime();
  }
  if (o.selftest) {
    std::string why;
    if (!socketcan_selftest(names[0], why)) {
      std::printf("check: socketcan self-test: FAIL %s\n", why.c_str());
      return fail("socketcan self-test: " + why);
    }
  }
  return run_check(o, names, c);
}
