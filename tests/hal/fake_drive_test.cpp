// The fake CiA 402 drive on its own: NMT, SDO server with abort codes, PDO remapping by
// SDO, the power state machine, CSP following, quick stop and fault injection.
#include "c3/hal/canopen/fake_drive.hpp"

#include <cmath>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "c3/hal/can/virtual_can.hpp"
#include "c3/hal/canopen/protocol.hpp"

namespace c3::hal {
namespace {

using co::Cia402State;

struct DriveBench {
  VirtualCanWorld world{1, VirtualBusConfig{}, 100'000};
  std::unique_ptr<VirtualCanPort> drive_port;
  std::unique_ptr<VirtualCanPort> client;
  std::unique_ptr<FakeDrive> drive;
  std::vector<CanRxFrame> heard;  // everything the client received

  explicit DriveBench(FakeDriveConfig c = {}) {
    c.node_id = 5;
    drive_port = world.bus(0).attach(FakeDrive::default_rx_filter(5, 127));
    client = world.bus(0).attach({});
    drive = std::make_unique<FakeDrive>(c, *drive_port);
    world.add_participant(drive.get());
    world.advance_to(50'000'000);  // boot
    collect();
  }

  void collect() {
    CanRxFrame buf[64];
    for (;;) {
      const CanIoResult r = client->receive(buf, 64);
      heard.insert(heard.end(), buf, buf + r.count);
      if (r.count < 64) {
        return;
      }
    }
  }

  void send(const CanFrame& f) { ASSERT_EQ(client->send(&f, 1).count, 1U); }

  void run_ms(double ms) {
    world.advance_to(world.now() + static_cast<std::int64_t>(ms * 1e6));
    collect();
  }

  // One SDO exchange; the decoded response from the drive.
  co::SdoMessage sdo(const CanFrame& req) {
    heard.clear();
    send(req);
    run_ms(1.0);
    for (const CanRxFrame& r : heard) {
      if (r.frame.id == 0x585) {
        const auto m = co::decode_sdo(r.frame, true);
        EXPECT_TRUE(m.ok());
        return m.value();
      }
    }
    ADD_FAILURE() << "no SDO response";
    return {};
  }
  co::SdoMessage write(std::uint16_t i, std::uint8_t s, std::uint32_t v, std::uint8_t n) {
    return sdo(co::make_sdo_download_request(5, i, s, v, n));
  }
  co::SdoMessage read(std::uint16_t i, std::uint8_t s) {
    return sdo(co::make_sdo_upload_request(5, i, s));
  }
  void expect_written(std::uint16_t i, std::uint8_t s, std::uint32_t v, std::uint8_t n) {
    const co::SdoMessage m = write(i, s, v, n);
    EXPECT_EQ(m.kind, co::SdoKind::kDownloadResponse)
        << std::hex << i << ":" << int(s) << " abort 0x" << m.abort_code;
  }
  std::uint32_t abort_of(const co::SdoMessage& m) {
    EXPECT_EQ(m.kind, co::SdoKind::kAbort);
    return m.abort_code;
  }

  std::optional<CanRxFrame> last(std::uint32_t id) const {
    for (auto it = heard.rbegin(); it != heard.rend(); ++it) {
      if (it->frame.id == id) {
        return *it;
      }
    }
    return std::nullopt;
  }

  void sync() {
    send(co::make_sync(false, 0));
    run_ms(1.0);
  }
};

TEST(FakeDrive, ConfigValidation) {
  FakeDriveConfig c;
  EXPECT_TRUE(c.validate().ok());
  c.node_id = 0;
  EXPECT_EQ(c.validate().message(), "node_id: must be 1..127");
  c = FakeDriveConfig{};
  c.lag_time_constant_s = 0.0;
  EXPECT_EQ(c.validate().message(), "lag_time_constant_s: must be in (0, 10] s");
  VirtualBusConfig v;
  EXPECT_TRUE(v.validate().ok());
  v.port_tx_capacity = 0;
  EXPECT_EQ(v.validate().message(), "port_tx_capacity: must be 1..65536 frames");
}

TEST(FakeDrive, BootsWithABootUpMessage) {
  DriveBench b;
  EXPECT_TRUE(b.drive->booted());
  ASSERT_TRUE(b.last(0x705).has_value());
  EXPECT_EQ(b.last(0x705)->frame.data[0], 0x00);
  EXPECT_EQ(b.drive->nmt_state(), co::NmtState::kPreOperational);
  EXPECT_EQ(b.drive->state(), Cia402State::kSwitchOnDisabled);
}

TEST(FakeDrive, SdoServerReadsWritesAndAborts) {
  DriveBench b;
  const co::SdoMessage dt = b.read(0x1000, 0);
  EXPECT_EQ(dt.kind, co::SdoKind::kUploadResponse);
  EXPECT_EQ(dt.value, 0x00020192U);
  EXPECT_EQ(dt.size, 4);
  EXPECT_EQ(b.abort_of(b.read(0x2345, 0)), co::kSdoAbortNoObject);
  EXPECT_EQ(b.abort_of(b.read(0x1000, 1)), co::kSdoAbortNoSubindex);
  EXPECT_EQ(b.abort_of(b.write(0x6041, 0, 0, 2)), co::kSdoAbortReadOnly);
  EXPECT_EQ(b.abort_of(b.read(0x2F00, 0)), co::kSdoAbortWriteOnly);
  EXPECT_EQ(b.abort_of(b.write(0x1017, 0, 20, 4)), co::kSdoAbortLength);
  EXPECT_EQ(b.abort_of(b.write(0x6060, 0, 3, 1)), co::kSdoAbortValueRange);  // PV: not offered
  b.expect_written(0x1017, 0, 20, 2);
  EXPECT_EQ(b.drive->heartbeat_period_ms(), 20);
  b.expect_written(0x6060, 0, 8, 1);
  b.run_ms(1);
  EXPECT_EQ(b.read(0x6061, 0).value, 8U);
  b.expect_written(0x60C2, 1, 25, 1);
  b.expect_written(0x60C2, 2, static_cast<std::uint8_t>(-4), 1);
  EXPECT_EQ(b.drive->interpolation_period_ns(), 2'500'000);
  // A segmented request is refused with "command specifier not valid".
  CanFrame seg = co::make_sdo_download_request(5, 0x1008, 0, 0, 4);
  seg.data[0] = 0x21;
  EXPECT_EQ(b.abort_of(b.sdo(seg)), co::kSdoAbortCommand);
}

TEST(FakeDrive, HeartbeatProducerFollows0x1017) {
  DriveBench b;
  b.expect_written(0x1017, 0, 10, 2);
  b.heard.clear();
  b.run_ms(100.5);
  int beats = 0;
  for (const CanRxFrame& r : b.heard) {
    beats += r.frame.id == 0x705 ? 1 : 0;
  }
  EXPECT_EQ(beats, 10);
}

TEST(FakeDrive, PdoRemapRulesAndSyncTransmission) {
  DriveBench b;
  // Mapping may change only while the PDO is invalid and sub0 = 0.
  EXPECT_EQ(b.abort_of(b.write(0x1A00, 1, 0x60640020, 4)), co::kSdoAbortDeviceState);
  b.expect_written(0x1800, 1, 0x80000185, 4);
  EXPECT_EQ(b.abort_of(b.write(0x1A00, 1, 0x60640020, 4)), co::kSdoAbortDeviceState);  // sub0 != 0
  b.expect_written(0x1A00, 0, 0, 1);
  EXPECT_EQ(b.abort_of(b.write(0x1A00, 1, 0x60400010, 4)),
            co::kSdoAbortNotMappable);  // an RPDO object
  EXPECT_EQ(b.abort_of(b.write(0x1A00, 1, 0x60640010, 4)),
            co::kSdoAbortNotMappable);  // wrong length
  b.expect_written(0x1A00, 1, 0x60410010, 4);
  b.expect_written(0x1A00, 2, 0x60640020, 4);
  b.expect_written(0x1A00, 3, 0x60770010, 4);
  b.expect_written(0x1A00, 0, 3, 1);
  b.expect_written(0x1800, 2, 1, 1);
  EXPECT_EQ(b.abort_of(b.write(0x1800, 2, 245, 1)), co::kSdoAbortValueRange);
  b.expect_written(0x1800, 1, 0x185, 4);
  // While valid, the COB-ID may not change.
  EXPECT_EQ(b.abort_of(b.write(0x1800, 1, 0x186, 4)), co::kSdoAbortValueRange);
  // No TPDO in pre-operational; after NMT start one per SYNC, 8 bytes.
  b.heard.clear();
  b.sync();
  EXPECT_FALSE(b.last(0x185).has_value());
  b.send(co::make_nmt(co::NmtCommand::kStart, 5));
  b.run_ms(1);
  b.heard.clear();
  b.sync();
  b.sync();
  int tpdos = 0;
  for (const CanRxFrame& r : b.heard) {
    tpdos += r.frame.id == 0x185 ? 1 : 0;
  }
  EXPECT_EQ(tpdos, 2);
  ASSERT_TRUE(b.last(0x185).has_value());
  EXPECT_EQ(b.last(0x185)->frame.len, 8);
  const auto fb = co::decode_tpdo_csp(b.last(0x185)->frame, true);
  ASSERT_TRUE(fb.ok());
  EXPECT_EQ(co::decode_statusword(fb.value().statusword), Cia402State::kSwitchOnDisabled);
}

// Maps RPDO1 = controlword + target, TPDO1 = statusword + position, CSP, 2.5 ms, started.
void setup_csp(DriveBench& b) {
  b.expect_written(0x6060, 0, 8, 1);
  b.expect_written(0x60C2, 1, 25, 1);
  b.expect_written(0x60C2, 2, static_cast<std::uint8_t>(-4), 1);
  b.expect_written(0x1400, 1, 0x80000205, 4);
  b.expect_written(0x1400, 2, 1, 1);
  b.expect_written(0x1600, 0, 0, 1);
  b.expect_written(0x1600, 1, 0x60400010, 4);
  b.expect_written(0x1600, 2, 0x607A0020, 4);
  b.expect_written(0x1600, 0, 2, 1);
  b.expect_written(0x1400, 1, 0x205, 4);
  b.expect_written(0x1800, 1, 0x80000185, 4);
  b.expect_written(0x1800, 2, 1, 1);
  b.expect_written(0x1A00, 0, 0, 1);
  b.expect_written(0x1A00, 1, 0x60410010, 4);
  b.expect_written(0x1A00, 2, 0x60640020, 4);
  b.expect_written(0x1A00, 0, 2, 1);
  b.expect_written(0x1800, 1, 0x185, 4);
  b.send(co::make_nmt(co::NmtCommand::kStart, 5));
  b.run_ms(1);
}

// One SYNC cycle of a master: SYNC, then the RPDO (acted on at the next SYNC).
void cycle(DriveBench& b, std::uint16_t cw, std::int32_t target) {
  b.send(co::make_sync(false, 0));
  b.send(co::make_rpdo_csp(0x205, cw, target, false));
  b.run_ms(2.5);
}

TEST(FakeDrive, PowerStateMachineAndCspFollowing) {
  FakeDriveConfig c;
  c.initial_position_counts = 1000;
  DriveBench b(c);
  setup_csp(b);
  cycle(b, co::kCwShutdown, 1000);
  cycle(b, co::kCwSwitchOn, 1000);
  EXPECT_EQ(b.drive->state(), Cia402State::kReadyToSwitchOn);
  cycle(b, co::kCwEnableOperation, 1000);
  EXPECT_EQ(b.drive->state(), Cia402State::kSwitchedOn);
  cycle(b, co::kCwEnableOperation, 1000);
  EXPECT_EQ(b.drive->state(), Cia402State::kOperationEnabled);
  EXPECT_NEAR(b.drive->position_counts(), 1000.0, 1e-9);
  // A ramp: the drive follows with a small lag.
  std::int32_t target = 1000;
  for (int k = 0; k < 400; ++k) {
    target += 2000;  // 800 000 counts/s
    cycle(b, co::kCwEnableOperation, target);
  }
  const double lag = static_cast<double>(target) - b.drive->position_counts();
  EXPECT_GT(lag, 0.0);
  EXPECT_LT(lag, 2000.0 * 6);  // within a few cycles of the newest target
  // Statusword in operation: CSP "following" bit, and TPDO carries the position.
  const auto fb = co::decode_tpdo_csp(b.last(0x185)->frame, false);
  ASSERT_TRUE(fb.ok());
  EXPECT_EQ(co::decode_statusword(fb.value().statusword), Cia402State::kOperationEnabled);
  EXPECT_NE(fb.value().statusword & co::kSwCspFollowing, 0);
  EXPECT_NEAR(fb.value().position_counts, b.drive->position_counts(), 2000.0 * 2);
  // Disable operation: stops and holds.
  cycle(b, co::kCwDisableOperation, target);
  cycle(b, co::kCwDisableOperation, target);
  EXPECT_EQ(b.drive->state(), Cia402State::kSwitchedOn);
  const double held = b.drive->position_counts();
  cycle(b, co::kCwShutdown, target + 100000);
  cycle(b, co::kCwShutdown, target + 100000);
  EXPECT_EQ(b.drive->state(), Cia402State::kReadyToSwitchOn);
  EXPECT_DOUBLE_EQ(b.drive->position_counts(), held);
}

// --- profile position (an electric gripper, ADR 0103) ----------------------------------

// The PDOs of setup_csp, in profile position mode with a profile of 100 000 counts/s and
// 1e6 counts/s^2, enabled at 80 000 counts (an 80 mm open gripper at 1 count/um).
void setup_pp(DriveBench& b) {
  setup_csp(b);
  b.send(co::make_nmt(co::NmtCommand::kEnterPreOperational, 5));
  b.run_ms(1);
  b.expect_written(0x6060, 0, 1, 1);
  b.expect_written(0x6081, 0, 100'000, 4);
  b.expect_written(0x6083, 0, 1'000'000, 4);
  b.expect_written(0x6084, 0, 1'000'000, 4);
  b.expect_written(0x6072, 0, 300, 2);
  b.send(co::make_nmt(co::NmtCommand::kStart, 5));
  b.run_ms(1);
  for (const std::uint16_t cw :
       {co::kCwShutdown, co::kCwSwitchOn, co::kCwEnableOperation, co::kCwEnableOperation}) {
    cycle(b, cw, 80'000);
  }
  ASSERT_EQ(b.drive->state(), Cia402State::kOperationEnabled);
  ASSERT_EQ(b.drive->mode_display(), co::kModeProfilePosition);
}

std::uint16_t tpdo_statusword(const DriveBench& b) {
  const auto fb = co::decode_tpdo_csp(b.last(0x185)->frame, false);
  EXPECT_TRUE(fb.ok());
  return fb.ok() ? fb.value().statusword : 0;
}

constexpr std::uint16_t kCwPpGo =
    co::kCwEnableOperation | co::kCwPpNewSetPoint | co::kCwPpChangeImmediately;
constexpr std::uint16_t kCwPpHold = co::kCwEnableOperation | co::kCwPpChangeImmediately;

TEST(FakeDrive, ProfilePositionHandshakeAndTargetReached) {
  FakeDriveConfig c;
  c.initial_position_counts = 80'000;
  DriveBench b(c);
  setup_pp(b);
  EXPECT_EQ(b.read(0x6072, 0).value, 300U);
  // A target without bit 4 is no set-point: nothing moves.
  cycle(b, kCwPpHold, 10'000);
  cycle(b, kCwPpHold, 10'000);
  EXPECT_DOUBLE_EQ(b.drive->position_counts(), 80'000.0);
  EXPECT_NE(tpdo_statusword(b) & co::kSwTargetReached, 0) << "standing at its old target";
  // Bit 4 rises with the target: taken and acknowledged (bit 12) at the SYNC that applies it,
  // and the TPDO1 of the next SYNC shows it (a TPDO samples the drive at its SYNC).
  cycle(b, kCwPpGo, 10'000);
  cycle(b, kCwPpGo, 10'000);
  EXPECT_TRUE(b.drive->set_point_acknowledged());
  EXPECT_EQ(b.drive->counters().set_points, 1U);
  cycle(b, kCwPpGo, 10'000);
  EXPECT_NE(tpdo_statusword(b) & co::kSwPpSetPointAck, 0);
  EXPECT_EQ(tpdo_statusword(b) & co::kSwTargetReached, 0) << "under way";
  // Bit 4 held high is not a second set-point; lowered, the acknowledge drops.
  cycle(b, kCwPpGo, 50'000);
  cycle(b, kCwPpGo, 50'000);
  EXPECT_EQ(b.drive->counters().set_points, 1U);
  EXPECT_DOUBLE_EQ(b.drive->profile_target_counts(), 10'000.0);
  cycle(b, kCwPpHold, 50'000);
  cycle(b, kCwPpHold, 50'000);
  EXPECT_FALSE(b.drive->set_point_acknowledged());
  // At most the profile velocity: 70 000 counts at 100 000 counts/s take at least 0.7 s.
  const double at = b.drive->position_counts();
  cycle(b, kCwPpHold, 50'000);
  const double step = at - b.drive->position_counts();
  EXPECT_GT(step, 0.0);
  EXPECT_LE(step, 100'000.0 * 0.0025 + 1.0);
  for (int k = 0; k < 400 && b.drive->position_counts() > 10'000.0; ++k) {
    cycle(b, kCwPpHold, 50'000);
  }
  cycle(b, kCwPpHold, 50'000);
  EXPECT_DOUBLE_EQ(b.drive->position_counts(), 10'000.0);
  EXPECT_NE(tpdo_statusword(b) & co::kSwTargetReached, 0);
  // A new set-point (bit 4 rising again) to the open width.
  cycle(b, kCwPpGo, 80'000);
  cycle(b, kCwPpGo, 80'000);
  EXPECT_EQ(b.drive->counters().set_points, 2U);
  EXPECT_DOUBLE_EQ(b.drive->profile_target_counts(), 80'000.0);
}

TEST(FakeDrive, APartStopsAClosingProfileAtTheForceLimit) {
  FakeDriveConfig c;
  c.initial_position_counts = 80'000;
  DriveBench b(c);
  setup_pp(b);
  b.drive->set_part(true, 30'000);
  cycle(b, kCwPpGo, 10'000);
  cycle(b, kCwPpGo, 10'000);
  for (int k = 0; k < 400; ++k) {
    cycle(b, kCwPpHold, 10'000);
  }
  EXPECT_DOUBLE_EQ(b.drive->position_counts(), 30'000.0) << "the jaws stop on the part";
  EXPECT_TRUE(b.drive->part_blocks());
  const std::uint16_t sw = tpdo_statusword(b);
  EXPECT_EQ(sw & co::kSwTargetReached, 0);
  EXPECT_NE(sw & co::kSwInternalLimit, 0);
  EXPECT_EQ(static_cast<std::int16_t>(b.read(0x6077, 0).value), 300) << "torque at 0x6072";
  // Opening is free; the part no longer blocks once the jaws move away.
  cycle(b, kCwPpGo, 80'000);
  cycle(b, kCwPpGo, 80'000);
  for (int k = 0; k < 400; ++k) {
    cycle(b, kCwPpHold, 80'000);
  }
  EXPECT_DOUBLE_EQ(b.drive->position_counts(), 80'000.0);
  EXPECT_FALSE(b.drive->part_blocks());
  // Refusals: a mode the drive does not offer, a zero acceleration, an absurd torque.
  b.send(co::make_nmt(co::NmtCommand::kEnterPreOperational, 5));
  b.run_ms(1);
  EXPECT_EQ(b.abort_of(b.write(0x6083, 0, 0, 4)), co::kSdoAbortValueRange);
  EXPECT_EQ(b.abort_of(b.write(0x6072, 0, 5000, 2)), co::kSdoAbortValueRange);
}

TEST(FakeDrive, QuickStopRampsDownThenDisables) {
  DriveBench b;
  setup_csp(b);
  for (const std::uint16_t cw :
       {co::kCwShutdown, co::kCwSwitchOn, co::kCwEnableOperation, co::kCwEnableOperation}) {
    cycle(b, cw, 0);
  }
  ASSERT_EQ(b.drive->state(), Cia402State::kOperationEnabled);
  std::int32_t target = 0;
  for (int k = 0; k < 100; ++k) {
    target += 20000;
    cycle(b, co::kCwEnableOperation, target);
  }
  cycle(b, co::kCwQuickStop, target);
  cycle(b, co::kCwQuickStop, target);
  EXPECT_EQ(b.drive->state(), Cia402State::kQuickStopActive);
  for (int k = 0; k < 40 && b.drive->state() == Cia402State::kQuickStopActive; ++k) {
    cycle(b, co::kCwQuickStop, target);
  }
  EXPECT_EQ(b.drive->state(), Cia402State::kSwitchOnDisabled);
}

// 0x605A: 0 = disable at once, 2 = ramp then switch on disabled by itself, 6 = ramp and
// stay in quick stop active until 0x0000. The ramp is 0x6085: the travel from the
// velocity at the quick stop v is v^2 / (2 a).
TEST(FakeDrive, QuickStopOptionCodesAndTheRamp) {
  for (const std::int16_t option : {0, 2, 6}) {
    SCOPED_TRACE(option);
    DriveBench b;
    setup_csp(b);
    EXPECT_EQ(b.read(0x605A, 0).value, 2U) << "the default option code";
    EXPECT_EQ(b.abort_of(b.write(0x605A, 0, 3, 2)), co::kSdoAbortValueRange);
    b.expect_written(0x605A, 0, static_cast<std::uint16_t>(option), 2);
    b.expect_written(0x6085, 0, 100'000'000, 4);  // 1e8 counts/s^2
    for (const std::uint16_t cw :
         {co::kCwShutdown, co::kCwSwitchOn, co::kCwEnableOperation, co::kCwEnableOperation}) {
      cycle(b, cw, 0);
    }
    ASSERT_EQ(b.drive->state(), Cia402State::kOperationEnabled);
    std::int32_t target = 0;
    for (int k = 0; k < 200; ++k) {
      target += 10000;  // 4e6 counts/s
      cycle(b, co::kCwEnableOperation, target);
    }
    // A synchronous RPDO acts at the next SYNC: the quick stop sent in this cycle takes
    // effect with the SYNC after it, while the drive moves at 4e6 counts/s.
    cycle(b, co::kCwQuickStop, target);
    ASSERT_EQ(b.drive->state(), Cia402State::kOperationEnabled);
    b.send(co::make_sync(false, 0));
    b.run_ms(0.1);
    const double p0 = b.drive->position_counts();
    if (option == 0) {
      EXPECT_EQ(b.drive->state(), Cia402State::kSwitchOnDisabled);
      b.run_ms(20);
      EXPECT_DOUBLE_EQ(b.drive->position_counts(), p0) << "disabled: the brake holds";
      continue;
    }
    ASSERT_EQ(b.drive->state(), Cia402State::kQuickStopActive);
    EXPECT_EQ(b.drive->statusword() & 0x6F, 0x07) << "quick stop active: bit 5 = 0, bit 6 = 0";
    EXPECT_EQ(b.drive->statusword() & co::kSwTargetReached, 0) << "still ramping";
    for (int k = 0; k < 40; ++k) {  // 100 ms: the ramp takes 40 ms
      cycle(b, co::kCwQuickStop, target);
    }
    const double travel = b.drive->position_counts() - p0;
    const double v = 4e6;
    EXPECT_NEAR(travel, v * v / (2.0 * 1e8), 0.05 * v * v / (2.0 * 1e8)) << "the 0x6085 ramp";
    if (option == 2) {
      EXPECT_EQ(b.drive->state(), Cia402State::kSwitchOnDisabled);
      continue;
    }
    EXPECT_EQ(b.drive->state(), Cia402State::kQuickStopActive) << "option 6 stays";
    EXPECT_NE(b.drive->statusword() & co::kSwTargetReached, 0) << "standing still";
    const double held = b.drive->position_counts();
    cycle(b, co::kCwShutdown, target);  // not a transition out of quick stop active
    cycle(b, co::kCwShutdown, target);
    EXPECT_EQ(b.drive->state(), Cia402State::kQuickStopActive);
    cycle(b, co::kCwDisableVoltage, target);
    cycle(b, co::kCwDisableVoltage, target);
    EXPECT_EQ(b.drive->state(), Cia402State::kSwitchOnDisabled);
    EXPECT_DOUBLE_EQ(b.drive->position_counts(), held);
  }
}

TEST(FakeDrive, InjectedFaultSendsEmcyAndNeedsAResetEdge) {
  DriveBench b;
  setup_csp(b);
  b.heard.clear();
  b.expect_written(0x2F00, 0, co::kEmcyOverCurrent, 2);
  b.run_ms(2);
  ASSERT_TRUE(b.last(0x085).has_value());
  const auto e = co::decode_emcy(b.last(0x085)->frame);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e.value().error_code, co::kEmcyOverCurrent);
  EXPECT_EQ(b.drive->state(), Cia402State::kFault);
  EXPECT_EQ(b.read(0x603F, 0).value, co::kEmcyOverCurrent);
  cycle(b, co::kCwFaultReset, 0);  // pending until the SYNC ...
  EXPECT_EQ(b.drive->state(), Cia402State::kFault);
  cycle(b, co::kCwFaultReset, 0);  // ... then the rising edge resets
  EXPECT_EQ(b.drive->state(), Cia402State::kSwitchOnDisabled);
  const auto reset = co::decode_emcy(b.last(0x085)->frame);
  EXPECT_EQ(reset.value().error_code, co::kEmcyNoError);
  cycle(b, co::kCwFaultReset, 0);
  EXPECT_EQ(b.drive->state(), Cia402State::kSwitchOnDisabled) << "no edge, no transition";
}

TEST(FakeDrive, ConsumerHeartbeatTripsWhenTheMasterFallsSilent) {
  DriveBench b;
  setup_csp(b);
  b.expect_written(0x1016, 1, (127U << 16U) | 50U, 4);
  for (const std::uint16_t cw :
       {co::kCwShutdown, co::kCwSwitchOn, co::kCwEnableOperation, co::kCwEnableOperation}) {
    b.send(co::make_heartbeat(127, co::NmtState::kOperational));
    cycle(b, cw, 0);
  }
  ASSERT_EQ(b.drive->state(), Cia402State::kOperationEnabled);
  b.heard.clear();
  b.run_ms(60);  // no master heartbeat for 60 ms > 50 ms
  EXPECT_EQ(b.drive->state(), Cia402State::kFault);
  ASSERT_TRUE(b.last(0x085).has_value());
  EXPECT_EQ(co::decode_emcy(b.last(0x085)->frame).value().error_code, co::kEmcyHeartbeatError);
}

TEST(FakeDrive, ResetCommunicationRestoresDefaultsAndBootsAgain) {
  DriveBench b;
  b.expect_written(0x1017, 0, 10, 2);
  b.expect_written(0x6060, 0, 8, 1);
  b.heard.clear();
  b.send(co::make_nmt(co::NmtCommand::kResetCommunication, 0));
  b.run_ms(5);
  ASSERT_TRUE(b.last(0x705).has_value());
  EXPECT_EQ(b.last(0x705)->frame.data[0], 0x00);
  EXPECT_EQ(b.read(0x1017, 0).value, 0U);  // communication object: back to default
  EXPECT_EQ(b.read(0x6060, 0).value, 8U);  // application object: kept
  b.send(co::make_nmt(co::NmtCommand::kResetNode, 5));
  b.run_ms(30);
  EXPECT_EQ(b.read(0x6060, 0).value, 0U);
  // NMT for another node is ignored.
  b.send(co::make_nmt(co::NmtCommand::kStart, 6));
  b.run_ms(1);
  EXPECT_EQ(b.drive->nmt_state(), co::NmtState::kPreOperational);
}

}  // namespace
}  // namespace c3::hal
