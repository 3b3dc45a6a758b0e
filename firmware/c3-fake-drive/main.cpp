// c3-fake-drive: one or more fake CiA 402 drives (hal/.../fake_drive.hpp) on a SocketCAN
// interface, one raw socket per node, stepped in a poll() loop on CLOCK_MONOTONIC.
//
//   c3-fake-drive --iface vcan0 --nodes 1-6
//   c3-fake-drive --iface can1 --nodes 1,2,3 --fd --seconds 60
//   c3-fake-drive --iface vcan0 --nodes 1-6 --io-node 20 --io-inputs-file /tmp/io
//   c3-fake-drive --iface vcan0 --nodes 1-6 --gripper-node 7
//
// --gripper-node adds a fake electric gripper (ADR 0103): a FakeDrive like the others,
// which the master puts in profile position mode, standing at --gripper-start-counts (the
// open width in counts: 80 mm at 1000 counts/mm by default).
//
// --io-node adds a fake CiA 401 safety I/O node (hal/.../fake_io_node.hpp); its input byte
// starts at --io-inputs and, with --io-inputs-file, is read from that file (a number, 0..255)
// every 10 ms, so a test can press its buttons from another process.
//
// Runs until SIGINT/SIGTERM (or --seconds), then prints each drive's counters. The drives
// answer SDO, NMT, SYNC and RPDOs like the real ones the master configures; an SDO write of
// an error code to 0x2F00 makes a drive fault (EMCY + Fault state), for fault tests.
#include <poll.h>
#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cstdio>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "c3/hal/can/socketcan.hpp"
#include "c3/hal/canopen/config.hpp"
#include "c3/hal/canopen/fake_drive.hpp"
#include "c3/hal/canopen/fake_io_node.hpp"

namespace {

std::atomic<bool> g_stop{false};

void on_signal(int) {
  g_stop.store(true);
}

// "1-6", "1,3,5", "2-3,7"
bool parse_nodes(const std::string& s, std::vector<std::uint8_t>& out, std::string& err) {
  std::size_t p = 0;
  while (p < s.size()) {
    const std::size_t comma = s.find(',', p);
    const std::string item =
        s.substr(p, comma == std::string::npos ? std::string::npos : comma - p);
    p = comma == std::string::npos ? s.size() : comma + 1;
    const std::size_t dash = item.find('-');
    try {
      const int a = std::stoi(item.substr(0, dash));
      const int b = dash == std::string::npos ? a : std::stoi(item.substr(dash + 1));
      if (a < 1 || b > 127 || a > b) {
        err = "node range '" + item + "' outside 1..127";
        return false;
      }
      for (int n = a; n <= b; ++n) {
        out.push_back(static_cast<std::uint8_t>(n));
      }
    } catch (const std::exception&) {
      err = "cannot read node list item '" + item + "'";
      return false;
    }
  }
  return !out.empty();
}

struct Options {
  std::string iface = "vcan0";
  std::string nodes_arg = "1-6";
  int master_id = 127;
  bool fd = false;
  double lag_ms = 4.0;
  double boot_ms = 20.0;
  double seconds = 0.0;
  double start_counts = 0.0;
  std::vector<double> start_deg;
  double max_deg_s = 0.0;
  int io_node = 0;       // 0: none
  int gripper_node = 0;  // 0: none
  int gripper_start_counts = 80'000;
  int io_inputs = 0x17;
  std::string io_inputs_file;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("--iface", o.iface, "SocketCAN interface")->capture_default_str();
  app.add_option("--nodes", o.nodes_arg, "node ids: 1-6, 1,2,5, ...")->capture_default_str();
  app.add_option("--master-id", o.master_id, "node id of the master's heartbeat")
      ->check(CLI::Range(1, 127))
      ->capture_default_str();
  app.add_flag("--fd", o.fd, "CAN FD frames (the interface must have MTU 72)");
  app.add_option("--lag-ms", o.lag_ms, "CSP following lag time constant")->capture_default_str();
  app.add_option("--boot-ms", o.boot_ms, "power-on to boot-up time")->capture_default_str();
  app.add_option("--start-counts-per-node", o.start_counts,
                 "initial position of node n: n x this many counts")
      ->capture_default_str();
  app.add_option("--start-deg", o.start_deg,
                 "initial joint angle of each node, in --nodes order (deg, the master's "
                 "default scaling: 17-bit encoder, gear 100, no offset); overrides "
                 "--start-counts-per-node")
      ->delimiter(',');
  app.add_option("--max-deg-s", o.max_deg_s,
                 "speed limit of the following model (deg/s at the default scaling; "
                 "0: the drive's default, about 550 deg/s)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--seconds", o.seconds, "stop after this long (0: until SIGINT/SIGTERM)")
      ->capture_default_str();
  app.add_option("--gripper-node", o.gripper_node,
                 "node id of a fake electric gripper (CiA 402, profile position; 0: none)")
      ->check(CLI::Range(0, 127))
      ->capture_default_str();
  app.add_option("--gripper-start-counts", o.gripper_start_counts,
                 "the gripper's initial position: its open width in counts")
      ->capture_default_str();
  app.add_option("--io-node", o.io_node,
                 "also a fake CiA 401 safety I/O node with this id (0: none)")
      ->check(CLI::Range(0, 127))
      ->capture_default_str();
  app.add_option("--io-inputs", o.io_inputs,
                 "its input byte at start (0x17: e-stop released, enabling held, door "
                 "closed with the default safety_io bits)")
      ->check(CLI::Range(0, 255))
      ->capture_default_str();
  app.add_option("--io-inputs-file", o.io_inputs_file,
                 "read the input byte from this file every 10 ms (absent: unchanged)");
}

// The input byte in `path` (decimal or 0x hex); false when absent or not a byte.
bool read_inputs_file(const std::string& path, std::uint8_t& out) {
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (f == nullptr) {
    return false;
  }
  int v = -1;
  const int n = std::fscanf(f, "%i", &v);
  std::fclose(f);
  if (n != 1 || v < 0 || v > 255) {
    return false;
  }
  out = static_cast<std::uint8_t>(v);
  return true;
}

// The drive model of node `id`, the index-th of --nodes; false (with the reason on
// stderr) when the options do not make a valid drive.
bool drive_config(const Options& o, std::uint8_t id, std::size_t index,
                  c3::hal::FakeDriveConfig& dc) {
  const c3::hal::JointScaling scaling{};  // the master's default
  dc.node_id = id;
  dc.fd = o.fd;
  dc.lag_time_constant_s = o.lag_ms * 1e-3;
  dc.boot_delay_ns = static_cast<std::int64_t>(o.boot_ms * 1e6);
  dc.initial_position_counts = static_cast<std::int32_t>(o.start_counts * id);
  if (!o.start_deg.empty()) {
    std::int32_t counts = 0;
    const double q = o.start_deg[index] * std::numbers::pi / 180.0;
    if (!c3::hal::joint_to_counts(scaling, q, counts)) {
      std::fprintf(stderr, "c3-fake-drive: --start-deg %g is out of the drive's range\n",
                   o.start_deg[index]);
      return false;
    }
    dc.initial_position_counts = counts;
  }
  if (o.max_deg_s > 0.0) {
    dc.max_velocity_counts_s = o.max_deg_s * std::numbers::pi / 180.0 * scaling.counts_per_rad();
  }
  if (const c3::ConfigError why = dc.validate(); !why.ok()) {
    std::fprintf(stderr, "c3-fake-drive: %s\n", why.message().c_str());
    return false;
  }
  return true;
}

// One raw socket and one drive per node, and the poll set over the sockets.
struct Drives {
  std::vector<std::unique_ptr<c3::hal::SocketCanChannel>> channels;
  std::vector<std::unique_ptr<c3::hal::FakeDrive>> drives;
  std::unique_ptr<c3::hal::FakeIoNode> io;  // --io-node
  std::vector<pollfd> fds;
};

// The --io-node socket and node; 0 or 1 (the socket did not open).
int open_io_node(const Options& o, Drives& d) {
  const auto id = static_cast<std::uint8_t>(o.io_node);
  c3::hal::ChannelOptions co =
      c3::hal::FakeIoNode::default_rx_filter(id, static_cast<std::uint8_t>(o.master_id));
  co.fd = o.fd;
  auto ch = std::make_unique<c3::hal::SocketCanChannel>(o.iface, co);
  if (ch->status() != c3::hal::CanStatus::kOk) {
    std::fprintf(stderr, "c3-fake-drive: I/O node %u: %s\n", id, ch->error_text().c_str());
    return 1;
  }
  c3::hal::FakeIoNodeConfig ic;
  ic.node_id = id;
  ic.boot_delay_ns = static_cast<std::int64_t>(o.boot_ms * 1e6);
  ic.initial_inputs = static_cast<std::uint8_t>(o.io_inputs);
  d.fds.push_back(pollfd{ch->fd(), POLLIN, 0});
  d.io = std::make_unique<c3::hal::FakeIoNode>(ic, *ch);
  d.channels.push_back(std::move(ch));
  return 0;
}

// 0, or the exit code (1 a socket did not open, 2 a bad drive option) after printing why.
int open_drives(const Options& o, std::vector<std::uint8_t> ids, Drives& d) {
  if (o.gripper_node > 0) {
    for (const std::uint8_t id : ids) {
      if (id == o.gripper_node) {
        std::fprintf(stderr, "c3-fake-drive: --gripper-node %d is in --nodes\n", o.gripper_node);
        return 2;
      }
    }
    ids.push_back(static_cast<std::uint8_t>(o.gripper_node));  // a drive too, the last one
  }
  for (const std::uint8_t id : ids) {
    c3::hal::ChannelOptions co =
        c3::hal::FakeDrive::default_rx_filter(id, static_cast<std::uint8_t>(o.master_id));
    co.fd = o.fd;
    auto ch = std::make_unique<c3::hal::SocketCanChannel>(o.iface, co);
    if (ch->status() != c3::hal::CanStatus::kOk) {
      std::fprintf(stderr, "c3-fake-drive: node %u: %s\n", id, ch->error_text().c_str());
      return 1;
    }
    c3::hal::FakeDriveConfig dc;
    const bool gripper = o.gripper_node > 0 && d.drives.size() + 1 == ids.size();
    if (!drive_config(o, id, gripper ? 0 : d.drives.size(), dc)) {
      return 2;
    }
    if (gripper) {
      dc.initial_position_counts = o.gripper_start_counts;
    }
    d.fds.push_back(pollfd{ch->fd(), POLLIN, 0});
    d.drives.push_back(std::make_unique<c3::hal::FakeDrive>(dc, *ch));
    d.channels.push_back(std::move(ch));
  }
  return o.io_node > 0 ? open_io_node(o, d) : 0;
}

// Steps every drive on each frame, or every millisecond for heartbeats and motion, until
// a signal or --seconds.
void run_drives(Drives& d, const Options& o) {
  const double seconds = o.seconds;
  const std::int64_t t0 = c3::hal::monotonic_now_ns();
  std::int64_t next_read = t0;
  const std::int64_t end =
      seconds > 0.0 ? t0 + static_cast<std::int64_t>(seconds * 1e9) : INT64_MAX;
  while (!g_stop.load()) {
    // Unchecked: poll() only paces the loop. A signal (EINTR) is seen in g_stop next; what
    // arrived is read by the drives' own non-blocking receives whatever poll() returned.
    (void)::poll(d.fds.data(), d.fds.size(), 1);
    const std::int64_t now = c3::hal::monotonic_now_ns();
    for (auto& drive : d.drives) {
      drive->step(now);
    }
    if (d.io) {
      std::uint8_t bits = 0;
      if (!o.io_inputs_file.empty() && now >= next_read) {
        next_read = now + 10'000'000;
        if (read_inputs_file(o.io_inputs_file, bits)) {
          d.io->set_inputs(bits);
        }
      }
      d.io->step(now);
    }
    if (now >= end) {
      break;
    }
  }
}

void print_counters(const Drives& d) {
  for (const auto& drive : d.drives) {
    const auto& c = drive->counters();
    std::printf(
        "node %3u: %-22s nmt %-15s pos %12.0f syncs %llu rpdos %llu tpdos %llu sdo %llu "
        "(aborts %llu) emcy %llu tx_fail %llu\n",
        drive->node_id(), c3::hal::co::to_string(drive->state()),
        c3::hal::co::to_string(drive->nmt_state()), drive->position_counts(),
        static_cast<unsigned long long>(c.syncs), static_cast<unsigned long long>(c.rpdos),
        static_cast<unsigned long long>(c.tpdos), static_cast<unsigned long long>(c.sdo_requests),
        static_cast<unsigned long long>(c.sdo_aborts), static_cast<unsigned long long>(c.emcy),
        static_cast<unsigned long long>(c.tx_failures));
  }
  if (d.io) {
    const auto& c = d.io->counters();
    std::printf(
        "I/O node %3u: nmt %-15s inputs 0x%02X outputs 0x%02X syncs %llu tpdos %llu "
        "rpdos %llu sdo %llu (aborts %llu) emcy %llu\n",
        d.io->node_id(), c3::hal::co::to_string(d.io->nmt_state()), d.io->inputs(), d.io->outputs(),
        static_cast<unsigned long long>(c.syncs), static_cast<unsigned long long>(c.tpdos),
        static_cast<unsigned long long>(c.rpdos), static_cast<unsigned long long>(c.sdo_requests),
        static_cast<unsigned long long>(c.sdo_aborts), static_cast<unsigned long long>(c.emcy));
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Fake CiA 402 servo drives on a SocketCAN interface"};
  Options o;
  add_options(app, o);
  CLI11_PARSE(app, argc, argv);

  std::vector<std::uint8_t> ids;
  std::string err;
  if (!parse_nodes(o.nodes_arg, ids, err)) {
    std::fprintf(stderr, "c3-fake-drive: --nodes: %s\n", err.c_str());
    return 2;
  }
  if (!o.start_deg.empty() && o.start_deg.size() != ids.size()) {
    std::fprintf(stderr, "c3-fake-drive: --start-deg needs one angle per node (%zu)\n", ids.size());
    return 2;
  }
  Drives d;
  if (const int code = open_drives(o, ids, d); code != 0) {
    return code;
  }
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  std::printf("c3-fake-drive: %zu node(s) on %s (%s)\n", d.drives.size(), o.iface.c_str(),
              o.nodes_arg.c_str());
  std::fflush(stdout);
  run_drives(d, o);
  print_counters(d);
  return 0;
}
