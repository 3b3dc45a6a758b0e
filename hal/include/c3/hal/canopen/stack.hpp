// CanOpenStack: a CanOpenBus together with the transport it runs on, as one ServoBus that
// owns everything. This is what `c3-teleop --bus canopen` constructs:
//
//   CanOpenConfig cfg = make_default_canopen_config();           // 2 buses, 12 joints
//   auto bus = CanOpenStack::create(cfg, CanTransportKind::kSocketCan);   // can0, can1
//   auto sim = CanOpenStack::create(cfg, CanTransportKind::kVirtual);     // 12 fake drives
//   if (bus->open() != BusStatus::kOk) { puts(bus->master().boot_report().message.c_str()); }
//
// kSocketCan opens the interfaces named in cfg.buses[i].interface. kVirtual builds a
// VirtualCanWorld with one virtual bus per configured bus and one FakeDrive per joint; it
// advances the simulated world to the caller's clock in read_feedback() (the caller's
// first cyclic call fixes the offset between its clock and the world's), so it runs in
// the RT task like any ServoBus, single-threaded and deterministic.
//
// RT safety: as ServoBus (open/close non-RT; the rest RT-safe; the virtual world's stepping
// does not allocate).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "c3/core/config.hpp"
#include "c3/hal/can/socketcan.hpp"
#include "c3/hal/can/virtual_can.hpp"
#include "c3/hal/canopen/canopen_bus.hpp"
#include "c3/hal/canopen/config.hpp"
#include "c3/hal/canopen/fake_drive.hpp"
#include "c3/hal/canopen/fake_io_node.hpp"
#include "c3/hal/servo_bus.hpp"
#include "c3/kin/robot.hpp"

namespace c3::hal {

enum class CanTransportKind : std::uint8_t {
  kSocketCan = 0,  // Linux SocketCAN interfaces (cfg.buses[i].interface)
  kVirtual,        // in-process virtual buses with fake CiA 402 drives
};
const char* to_string(CanTransportKind k) noexcept;
// "socketcan" / "virtual"; false when unknown.
bool parse_transport_kind(std::string_view s, CanTransportKind& out) noexcept;

struct VirtualRigConfig {
  VirtualBusConfig bus;   // the wire model of every virtual bus
  FakeDriveConfig drive;  // template for every drive (node id and start position are set)
  std::array<double, kin::kJoints> initial_q_rad{};  // where each joint stands at start
  // The fake CiA 401 safety I/O node (with CanOpenConfig::io; its node id is set from it).
  FakeIoNodeConfig io;
  // The fake electric grippers (with CanOpenConfig::grippers): FakeDrives in profile
  // position mode once the master configures them; node id set from the config, and they
  // start at the open width.
  FakeDriveConfig gripper;
  // Where each fake gripper's jaws stand at start: open (false) or closed (true: it holds a
  // part from before the controller started).
  std::array<bool, kin::kArms> gripper_start_closed{};
};

class CanOpenStack final : public ServoBus {
 public:
  // nullptr (and *error, if given, says why) when the virtual rig's configuration is
  // invalid; the CANopen configuration itself is checked by open().
  static std::unique_ptr<CanOpenStack> create(const CanOpenConfig& config, CanTransportKind kind,
                                              const VirtualRigConfig& rig = {},
                                              std::string* error = nullptr);
  ~CanOpenStack() override;

  BusStatus open() override;
  void close() override;
  BusStatus read_feedback(std::int64_t now_ns, Feedback& out) noexcept override;
  BusStatus write_setpoints(std::int64_t now_ns, const Setpoints& sp) noexcept override;
  BusStatus request_power(kin::Arm arm, bool on) noexcept override;
  BusStatus quick_stop(kin::Arm arm) noexcept override;
  BusStatus disable_now(kin::Arm arm) noexcept override;
  BusStatus fault_reset() noexcept override;
  [[nodiscard]] std::int32_t exchange_period_ticks() const noexcept override;
  [[nodiscard]] const char* name() const noexcept override;

  CanOpenBus& master() noexcept { return *master_; }
  [[nodiscard]] const CanOpenBus& master() const noexcept { return *master_; }
  // Virtual transport only (nullptr otherwise).
  VirtualCanWorld* world() noexcept { return world_.get(); }
  FakeDrive* drive(std::size_t joint) noexcept;
  // The fake safety I/O node (virtual transport with CanOpenConfig::io; else nullptr).
  FakeIoNode* io_node() noexcept { return io_node_.get(); }
  // Arm a's fake electric gripper (virtual transport with CanOpenConfig::grippers; else
  // nullptr).
  FakeDrive* gripper(std::size_t arm) noexcept {
    return arm < grippers_.size() ? grippers_[arm].get() : nullptr;
  }

 private:
  CanOpenStack() = default;
  [[nodiscard]] std::int64_t to_world(std::int64_t now_ns) noexcept;
  void add_fake_grippers(const CanOpenConfig& config, const VirtualRigConfig& rig);

  CanTransportKind kind_ = CanTransportKind::kSocketCan;
  // Destruction order matters: the master closes through the transport and the ports.
  std::unique_ptr<SocketCanTransport> socketcan_;
  std::unique_ptr<VirtualCanWorld> world_;
  std::vector<std::unique_ptr<VirtualCanPort>> ports_;
  std::vector<std::unique_ptr<FakeDrive>> drives_;
  std::unique_ptr<FakeIoNode> io_node_;
  std::vector<std::unique_ptr<FakeDrive>> grippers_;  // index = arm
  std::unique_ptr<CanOpenBus> master_;
  bool synced_ = false;
  std::int64_t offset_ns_ = 0;  // caller clock - world clock
};

}  // namespace c3::hal
