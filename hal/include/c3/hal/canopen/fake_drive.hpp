// A fake CiA 402 servo drive: the counterpart the master is tested against, on the virtual
// bus (unit tests, benchmark, virtual rig) and on a SocketCAN interface (c3-fake-drive).
//
// It implements:
//  - NMT slave (boot-up, pre-operational, operational, stopped, reset node / reset comm),
//    heartbeat producer (0x1017) and consumer (0x1016:01, for the master's heartbeat);
//  - an SDO server, expedited transfers, with CiA 301 abort codes (unknown object or
//    sub-index, read-only, write-only, length, value range, device state);
//  - four RPDOs and four TPDOs whose communication (0x1400/0x1800) and mapping
//    (0x1600/0x1A00) are set by SDO writes (remap only while the PDO is invalid), acted on
//    at SYNC for synchronous transmission types;
//  - the CiA 402 power state machine driven by the controlword, CSP mode (0x6060 = 8,
//    shown in 0x6061), the interpolation period 0x60C2;
//  - CSP following: each SYNC the newest target becomes the end of a linear segment over
//    one interpolation period; the actual position follows that demand through a first
//    order lag (time constant) with a velocity limit; following error (0x6065/0x6066) sets
//    statusword bit 13 (and faults with EMCY 0x8611 if configured);
//  - quick stop (controlword 0x0002 in operation enabled) per 0x605A: 0 = disable at once
//    (switch on disabled, the brake holds); 2 = decelerate on the 0x6085 ramp, then switch
//    on disabled by itself; 6 = decelerate on the 0x6085 ramp and stay in quick stop active
//    (statusword bit 10 "target reached" once at standstill) until 0x0000 (-> switch on
//    disabled) or 0x000F (-> operation enabled, at standstill only). Other codes are
//    refused with an SDO abort (value range);
//  - profile position mode (0x6060 = 1; an electric gripper, ADR 0103): a rising edge of
//    controlword bit 4 (new set-point) takes 0x607A as the target and sets statusword bit
//    12 (set-point acknowledge) until bit 4 falls; the set-point always acts at once (as
//    with bit 5, change immediately, which the master sends). The axis moves toward it at
//    the profile velocity 0x6081 with the acceleration 0x6083 and deceleration 0x6084, and
//    statusword bit 10 (target reached) is set when it stands there. set_part() puts a
//    part between the jaws: a motion toward lower counts (closing) stops at it, the torque
//    actual reads the limit 0x6072 (force limited), bit 11 (internal limit) is set and bit
//    10 is not (the target was not reached);
//  - fault injection: inject_fault() (or an SDO write of the error code to 0x2F00) runs
//    the fault reaction, sends EMCY and enters Fault; warning, forced following error,
//    frozen position, muted TPDOs, muted heartbeat and a silent (dead) node.
//
// Object dictionary subset: 0x1000, 0x1001, 0x1005, 0x1006, 0x1016, 0x1017, 0x1018,
// 0x1019, 0x1400-0x1403, 0x1600-0x1603, 0x1800-0x1803, 0x1A00-0x1A03, 0x2F00, 0x603F,
// 0x6040, 0x6041, 0x605A, 0x6060, 0x6061, 0x6064, 0x6065, 0x6066, 0x606C, 0x6072, 0x6077, 0x607A,
// 0x6081, 0x6083, 0x6084, 0x6085, 0x60C2 (docs/canopen.md lists types and access).
//
// RT safety: step() does not allocate and does not block (it only uses the channel's
// non-blocking send/receive). Threading: one thread steps a drive.
// Units: positions in counts, velocities in counts/s, time in ns.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "c3/core/config_error.hpp"
#include "c3/core/fixed_vector.hpp"
#include "c3/hal/can/can_channel.hpp"
#include "c3/hal/can/virtual_can.hpp"
#include "c3/hal/canopen/protocol.hpp"

namespace c3::hal {

struct FakeDriveConfig {
  std::uint8_t node_id = 1;
  std::int64_t boot_delay_ns = 20'000'000;       // power-on / reset node -> boot-up message
  std::int64_t reset_comm_delay_ns = 2'000'000;  // reset communication -> boot-up message
  std::int32_t initial_position_counts = 0;
  double lag_time_constant_s = 0.004;    // actual follows the interpolated demand with this lag
  double max_velocity_counts_s = 2.0e7;  // about 1.5 joint rev/s at the default scaling
  double quick_stop_decel_counts_s2 = 2.0e8;  // 0x6085 default
  std::int16_t quick_stop_option_code = 2;    // 0x605A default: 0, 2 or 6 (see above)
  double torque_permille_per_count = 0.02;    // torque actual = this * (demand - actual)
  std::uint32_t following_error_window_counts = 200'000;  // 0x6065 default
  std::uint16_t following_error_timeout_ms = 10;          // 0x6066 default
  bool following_error_faults = false;     // CSP following error: also fault (EMCY 0x8611)
  std::uint32_t device_type = 0x00020192;  // CiA 402, servo drive
  bool fd = false;                         // send TPDOs as CAN FD frames with BRS

  // nullptr when valid, else "key: reason".
  // Not from a config file (a test rig): the key is the field's name.
  [[nodiscard]] ConfigError validate() const noexcept;
};

struct FakeDriveCounters {
  std::uint64_t syncs = 0;
  std::uint64_t rpdos = 0;        // RPDOs accepted
  std::uint64_t rpdo_errors = 0;  // RPDOs with a length shorter than their mapping
  std::uint64_t tpdos = 0;
  std::uint64_t sdo_requests = 0;
  std::uint64_t sdo_aborts = 0;
  std::uint64_t emcy = 0;
  std::uint64_t heartbeats = 0;
  std::uint64_t tx_failures = 0;  // frames the channel would not queue
  std::uint64_t set_points = 0;   // profile position set-points acknowledged
};

class FakeDrive final : public SimParticipant {
 public:
  // The channel must outlive the drive. The drive boots on its first step().
  FakeDrive(const FakeDriveConfig& config, CanChannel& channel) noexcept;

  // Processes received frames, advances the motion model to now_ns, sends what is due.
  void step(std::int64_t now_ns) noexcept override;

  // --- fault injection ---------------------------------------------------------------------
  void inject_fault(std::uint16_t error_code) noexcept;  // fault reaction -> Fault + EMCY
  void set_warning(bool on) noexcept { warning_ = on; }
  void force_following_error(bool on) noexcept { forced_following_error_ = on; }
  void set_position_frozen(bool on) noexcept;  // reports a constant position
  void set_tpdo_muted(bool on) noexcept { tpdo_muted_ = on; }
  void set_heartbeat_muted(bool on) noexcept { heartbeat_muted_ = on; }
  void set_silent(bool on) noexcept { silent_ = on; }  // sends nothing at all (dead node)
  void power_cycle() noexcept;  // as if switched off and on: reset node, boot again
  void emit_emcy(std::uint16_t code) noexcept { send_emcy(code); }  // EMCY, no state change
  void set_ignore_controlword(bool on) noexcept { ignore_controlword_ = on; }  // stuck drive
  // Profile position: a part whose surface is at position_counts (its width, on a
  // gripper) stops a closing motion there (present false: no part).
  void set_part(bool present, std::int32_t position_counts) noexcept {
    part_present_ = present;
    part_counts_ = static_cast<double>(position_counts);
  }

  // --- observation ---------------------------------------------------------------------------
  [[nodiscard]] std::uint8_t node_id() const noexcept { return cfg_.node_id; }
  [[nodiscard]] co::Cia402State state() const noexcept { return state_; }
  [[nodiscard]] co::NmtState nmt_state() const noexcept { return nmt_; }
  [[nodiscard]] bool booted() const noexcept { return booted_; }
  [[nodiscard]] double position_counts() const noexcept { return pos_; }
  [[nodiscard]] std::int32_t target_counts() const noexcept { return target_; }
  [[nodiscard]] std::uint16_t controlword() const noexcept { return controlword_; }
  [[nodiscard]] std::uint16_t statusword() const noexcept;
  [[nodiscard]] std::int8_t mode_display() const noexcept { return mode_display_; }
  [[nodiscard]] std::uint16_t heartbeat_period_ms() const noexcept { return heartbeat_ms_; }
  [[nodiscard]] std::int64_t interpolation_period_ns() const noexcept;
  [[nodiscard]] const FakeDriveCounters& counters() const noexcept { return counters_; }
  // Profile position
  [[nodiscard]] double profile_target_counts() const noexcept { return pp_target_; }
  [[nodiscard]] bool set_point_acknowledged() const noexcept { return pp_ack_; }
  [[nodiscard]] bool part_blocks() const noexcept { return pp_blocked_; }
  [[nodiscard]] std::uint32_t profile_velocity() const noexcept { return profile_velocity_; }
  [[nodiscard]] std::uint32_t profile_acceleration() const noexcept { return profile_accel_; }
  [[nodiscard]] std::uint32_t profile_deceleration() const noexcept { return profile_decel_; }
  [[nodiscard]] std::uint16_t max_torque_permille() const noexcept { return max_torque_; }

  // The COB-IDs this drive listens to with the default PDO COB-IDs, for exact receive
  // filters: NMT, SYNC, RPDO1..4, SDO request, and the master's heartbeat.
  static ChannelOptions default_rx_filter(std::uint8_t node_id, std::uint8_t master_node_id);

 private:
  static constexpr std::size_t kPdos = 4;
  static constexpr std::size_t kMapEntries = 8;

  struct Pdo {
    std::uint32_t cob_id = 0;
    std::uint8_t transmission_type = 0;
    std::uint8_t count = 0;
    std::array<std::uint32_t, kMapEntries> map{};
    // RPDO: data received, waiting for the next SYNC (synchronous types)
    bool pending = false;
    CanFrame pending_frame{};
    std::uint8_t sync_countdown = 0;  // TPDO types 2..240: every nth SYNC
  };

  enum class ValueType : std::uint8_t { kNone, kU8, kI8, kU16, kI16, kU32, kI32 };

  void reset_application() noexcept;    // reset node: every object to its default
  void reset_communication() noexcept;  // 0x1000-0x1FFF to defaults
  void handle(const CanRxFrame& rx, std::int64_t now_ns) noexcept;
  void handle_nmt(const CanFrame& f, std::int64_t now_ns) noexcept;
  void handle_sdo(const CanFrame& f) noexcept;
  void handle_sync(std::int64_t now_ns) noexcept;
  void apply_rpdo(const Pdo& p, const CanFrame& f) noexcept;
  void send_tpdo(std::size_t n) noexcept;
  void apply_controlword(std::uint16_t cw) noexcept;
  void command_powered_off(co::Cia402Command c) noexcept;
  void command_moving(co::Cia402Command c) noexcept;
  void hold_here() noexcept;    // stop where the axis stands (brake)
  void clear_fault() noexcept;  // fault reset: to switch on disabled, error cleared
  void advance_motion(std::int64_t now_ns) noexcept;
  void advance_profile(double dt) noexcept;  // profile position: toward pp_target_
  void update_set_point() noexcept;          // profile position: the bit 4 / bit 12 handshake
  [[nodiscard]] bool profile_mode() const noexcept {
    return state_ == co::Cia402State::kOperationEnabled &&
           mode_display_ == co::kModeProfilePosition;
  }
  void send(const CanFrame& f) noexcept;
  void send_emcy(std::uint16_t code) noexcept;

  // Object dictionary access: abort code or 0.
  std::uint32_t read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                            std::uint8_t& size) const noexcept;
  std::uint32_t write_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                             std::uint8_t size) noexcept;
  // Which PDO object an index addresses (0x1400.., 0x1600.., 0x1800.., 0x1A00..).
  struct PdoObject {
    std::size_t n = 0;     // PDO number - 1
    bool rpdo = false;     // RPDO (else TPDO)
    bool mapping = false;  // mapping object (else communication object)
  };
  static bool pdo_object(std::uint16_t index, PdoObject& o) noexcept;
  static std::uint32_t read_pdo_comm(const Pdo& p, std::uint8_t sub, std::uint32_t& value,
                                     std::uint8_t& size) noexcept;
  static std::uint32_t read_pdo_map(const Pdo& p, std::uint8_t sub, std::uint32_t& value,
                                    std::uint8_t& size) noexcept;
  std::uint32_t read_identity(std::uint8_t sub, std::uint32_t& value,
                              std::uint8_t& size) const noexcept;
  std::uint32_t read_comm_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                 std::uint8_t& size) const noexcept;
  std::uint32_t read_drive_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                  std::uint8_t& size) const noexcept;
  std::uint32_t write_pdo_comm(Pdo& p, bool rpdo, std::uint8_t sub, std::uint32_t value) noexcept;
  std::uint32_t write_pdo_map(Pdo& p, bool rpdo, std::uint8_t sub, std::uint32_t value) noexcept;
  std::uint32_t write_comm_object(std::uint16_t index, std::uint8_t sub,
                                  std::uint32_t value) noexcept;
  std::uint32_t write_mode_object(std::uint16_t index, std::uint8_t sub,
                                  std::uint32_t value) noexcept;
  std::uint32_t write_drive_object(std::uint16_t index, std::uint8_t sub,
                                   std::uint32_t value) noexcept;
  std::uint32_t read_profile_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                    std::uint8_t& size) const noexcept;
  std::uint32_t write_profile_object(std::uint16_t index, std::uint32_t value) noexcept;
  [[nodiscard]] ValueType mappable_type(std::uint32_t entry, bool rpdo) const noexcept;
  std::uint32_t check_mapping(const Pdo& p, std::uint8_t count, bool rpdo) const noexcept;

  FakeDriveConfig cfg_;
  CanChannel* ch_;
  std::array<CanRxFrame, 64> rx_{};

  // NMT / timing
  bool started_ = false;  // first step() seen
  bool booted_ = false;
  std::int64_t boot_at_ns_ = 0;
  co::NmtState nmt_ = co::NmtState::kBootUp;
  std::int64_t last_ns_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
  std::int64_t last_sync_ns_ = 0;

  // communication objects
  std::uint32_t sync_cob_ = co::kCobSync;
  std::uint32_t cycle_period_us_ = 0;
  std::uint32_t consumer_heartbeat_ = 0;  // 0x1016:01 (node << 16 | ms)
  std::uint16_t heartbeat_ms_ = 0;
  std::uint8_t sync_overflow_ = 0;
  std::array<Pdo, kPdos> rpdo_{};
  std::array<Pdo, kPdos> tpdo_{};
  std::int64_t master_heartbeat_ns_ = -1;  // last master heartbeat (consumer), -1 none yet
  bool consumer_tripped_ = false;

  // drive objects
  co::Cia402State state_ = co::Cia402State::kNotReadyToSwitchOn;
  std::uint16_t controlword_ = 0;
  std::int8_t mode_ = 0;
  std::int8_t mode_display_ = 0;
  std::int32_t target_ = 0;
  std::uint32_t fe_window_ = 0;
  std::uint16_t fe_timeout_ms_ = 0;
  std::uint32_t qs_decel_ = 0;
  std::int16_t qs_option_ = 2;
  std::uint8_t ip_value_ = 1;
  std::int8_t ip_exponent_ = -3;
  std::uint16_t error_code_ = 0;
  std::uint8_t error_register_ = 0;

  // motion
  double pos_ = 0.0;
  double vel_ = 0.0;
  double demand_ = 0.0;
  double seg_start_ = 0.0;
  double seg_end_ = 0.0;
  std::int64_t seg_t0_ns_ = 0;
  std::int64_t fe_since_ns_ = -1;
  bool following_error_ = false;
  std::int64_t fault_reaction_until_ns_ = 0;
  double frozen_pos_ = 0.0;

  // profile position
  double pp_target_ = 0.0;
  bool pp_ack_ = false;
  bool pp_prev_new_set_point_ = false;
  bool pp_blocked_ = false;
  bool part_present_ = false;
  double part_counts_ = 0.0;
  std::uint32_t profile_velocity_ = 100'000;
  std::uint32_t profile_accel_ = 1'000'000;
  std::uint32_t profile_decel_ = 1'000'000;
  std::uint16_t max_torque_ = 1000;

  // injection
  bool warning_ = false;
  bool forced_following_error_ = false;
  bool frozen_ = false;
  bool tpdo_muted_ = false;
  bool heartbeat_muted_ = false;
  bool silent_ = false;
  bool ignore_controlword_ = false;

  FakeDriveCounters counters_;
};

}  // namespace c3::hal
