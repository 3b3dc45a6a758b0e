// CANopen / CiA 402 frame encoding and decoding.
#include "c3/hal/canopen/protocol.hpp"

#include <gtest/gtest.h>

namespace c3::hal::co {
namespace {

TEST(Protocol, Nmt) {
  const CanFrame f = make_nmt(NmtCommand::kResetCommunication, 0);
  EXPECT_EQ(f.id, 0x000U);
  ASSERT_EQ(f.len, 2);
  EXPECT_EQ(f.data[0], 0x82);
  EXPECT_EQ(f.data[1], 0x00);
  const auto m = decode_nmt(make_nmt(NmtCommand::kStart, 5));
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m.value().command, NmtCommand::kStart);
  EXPECT_EQ(m.value().node, 5);
  CanFrame bad = f;
  bad.data[0] = 0x33;
  EXPECT_EQ(decode_nmt(bad).error(), FrameStatus::kBadCommand);
  bad.len = 1;
  EXPECT_EQ(decode_nmt(bad).error(), FrameStatus::kBadLength);
}

TEST(Protocol, HeartbeatAndSync) {
  const CanFrame hb = make_heartbeat(3, NmtState::kOperational);
  EXPECT_EQ(hb.id, 0x703U);
  EXPECT_EQ(hb.len, 1);
  EXPECT_EQ(hb.data[0], 0x05);
  EXPECT_EQ(decode_heartbeat(hb).value(), NmtState::kOperational);
  EXPECT_EQ(decode_heartbeat(make_heartbeat(1, NmtState::kBootUp)).value(), NmtState::kBootUp);
  CanFrame bad = hb;
  bad.data[0] = 0x42;
  EXPECT_EQ(decode_heartbeat(bad).error(), FrameStatus::kBadCommand);
  bad.id = 0x700;
  EXPECT_EQ(decode_heartbeat(bad).error(), FrameStatus::kWrongId);
  EXPECT_EQ(make_sync(false, 0).len, 0);
  const CanFrame s = make_sync(true, 17);
  EXPECT_EQ(s.id, 0x080U);
  EXPECT_EQ(s.len, 1);
  EXPECT_EQ(s.data[0], 17);
}

TEST(Protocol, Emergency) {
  Emergency e;
  e.error_code = kEmcyOverCurrent;
  e.error_register = 0x03;
  const CanFrame f = make_emcy(7, e);
  EXPECT_EQ(f.id, 0x087U);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x10);
  EXPECT_EQ(f.data[1], 0x23);
  const auto d = decode_emcy(f);
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d.value().error_code, kEmcyOverCurrent);
  EXPECT_EQ(d.value().error_register, 0x03);
  CanFrame shortf = f;
  shortf.len = 3;
  EXPECT_EQ(decode_emcy(shortf).error(), FrameStatus::kBadLength);
  CanFrame sync = make_sync(false, 0);
  EXPECT_EQ(decode_emcy(sync).error(), FrameStatus::kWrongId);
}

TEST(Protocol, SdoExpeditedBytesMatchCiA301) {
  const CanFrame up = make_sdo_upload_request(2, 0x6061, 0);
  EXPECT_EQ(up.id, 0x602U);
  EXPECT_EQ(up.data[0], 0x40);
  EXPECT_EQ(up.data[1], 0x61);
  EXPECT_EQ(up.data[2], 0x60);
  EXPECT_EQ(up.data[3], 0x00);
  EXPECT_EQ(make_sdo_download_request(2, 0x6060, 0, 8, 1).data[0], 0x2F);
  EXPECT_EQ(make_sdo_download_request(2, 0x1017, 0, 20, 2).data[0], 0x2B);
  EXPECT_EQ(make_sdo_download_request(2, 0x1400, 1, 0x202, 4).data[0], 0x23);
  EXPECT_EQ(make_sdo_upload_response(2, 0x1000, 0, 0x20192, 4).data[0], 0x43);
  EXPECT_EQ(make_sdo_upload_response(2, 0x6041, 0, 0x237, 2).data[0], 0x4B);
  EXPECT_EQ(make_sdo_upload_response(2, 0x6061, 0, 8, 1).data[0], 0x4F);
  EXPECT_EQ(make_sdo_download_response(2, 0x6060, 0).data[0], 0x60);
  const CanFrame ab = make_sdo_abort(2, 0x1234, 5, kSdoAbortNoObject, true);
  EXPECT_EQ(ab.id, 0x582U);
  EXPECT_EQ(ab.data[0], 0x80);
  EXPECT_EQ(get_u32(&ab.data[4]), kSdoAbortNoObject);
}

TEST(Protocol, SdoDecodeRoundTrips) {
  auto req = decode_sdo(make_sdo_download_request(9, 0x60C2, 2, 0xFC, 1), false);
  ASSERT_TRUE(req.ok());
  EXPECT_EQ(req.value().kind, SdoKind::kDownloadRequest);
  EXPECT_EQ(req.value().index, 0x60C2);
  EXPECT_EQ(req.value().sub, 2);
  EXPECT_EQ(req.value().size, 1);
  EXPECT_EQ(req.value().value, 0xFCU);
  // A 1-byte value keeps only its byte even if the sender left junk in the rest.
  CanFrame junk = make_sdo_download_request(9, 0x6060, 0, 8, 1);
  junk.data[5] = 0xEE;
  EXPECT_EQ(decode_sdo(junk, false).value().value, 8U);

  auto resp = decode_sdo(make_sdo_upload_response(9, 0x6064, 0, 0xFFFFFFF6U, 4), true);
  ASSERT_TRUE(resp.ok());
  EXPECT_EQ(resp.value().kind, SdoKind::kUploadResponse);
  EXPECT_EQ(static_cast<std::int32_t>(resp.value().value), -10);
  EXPECT_EQ(decode_sdo(make_sdo_download_response(9, 1, 2), true).value().kind,
            SdoKind::kDownloadResponse);
  const auto ab = decode_sdo(make_sdo_abort(9, 0x2000, 0, kSdoAbortNoObject, true), true);
  EXPECT_EQ(ab.value().kind, SdoKind::kAbort);
  EXPECT_EQ(ab.value().abort_code, kSdoAbortNoObject);
  EXPECT_EQ(decode_sdo(make_sdo_upload_request(9, 1, 0), false).value().kind,
            SdoKind::kUploadRequest);
  // Segmented initiate (0x41) is recognised as such.
  CanFrame seg = make_sdo_upload_response(9, 0x1008, 0, 20, 4);
  seg.data[0] = 0x41;
  EXPECT_EQ(decode_sdo(seg, true).value().kind, SdoKind::kSegmented);
  // Wrong direction, length and command fail.
  EXPECT_EQ(decode_sdo(make_sdo_upload_request(9, 1, 0), true).error(), FrameStatus::kWrongId);
  CanFrame shortf = make_sdo_upload_request(9, 1, 0);
  shortf.len = 4;
  EXPECT_EQ(decode_sdo(shortf, false).error(), FrameStatus::kBadLength);
  CanFrame badcmd = make_sdo_upload_request(9, 1, 0);
  badcmd.data[0] = 0xE0;
  EXPECT_EQ(decode_sdo(badcmd, false).error(), FrameStatus::kBadCommand);
  EXPECT_STREQ(sdo_abort_text(kSdoAbortNoObject), "object does not exist in the object dictionary");
}

TEST(Protocol, StatuswordTable) {
  EXPECT_EQ(decode_statusword(0x0000), Cia402State::kNotReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0250), Cia402State::kSwitchOnDisabled);
  EXPECT_EQ(decode_statusword(0x0231), Cia402State::kReadyToSwitchOn);
  EXPECT_EQ(decode_statusword(0x0233), Cia402State::kSwitchedOn);
  EXPECT_EQ(decode_statusword(0x1237), Cia402State::kOperationEnabled);
  EXPECT_EQ(decode_statusword(0x0217), Cia402State::kQuickStopActive);
  EXPECT_EQ(decode_statusword(0x021F), Cia402State::kFaultReactionActive);
  EXPECT_EQ(decode_statusword(0x0208), Cia402State::kFault);
  EXPECT_EQ(decode_statusword(0x0248), Cia402State::kUnknown);  // fault + switch on disabled
  for (const Cia402State s :
       {Cia402State::kNotReadyToSwitchOn, Cia402State::kSwitchOnDisabled,
        Cia402State::kReadyToSwitchOn, Cia402State::kSwitchedOn, Cia402State::kOperationEnabled,
        Cia402State::kQuickStopActive, Cia402State::kFaultReactionActive, Cia402State::kFault}) {
    EXPECT_EQ(decode_statusword(statusword_for(s)), s) << to_string(s);
    // Bits outside the state mask (warning, remote, CSP bits) do not change the state.
    EXPECT_EQ(decode_statusword(static_cast<std::uint16_t>(statusword_for(s) | 0x3680)), s)
        << to_string(s);
  }
}

TEST(Protocol, ControlwordCommands) {
  EXPECT_EQ(decode_controlword(kCwShutdown), Cia402Command::kShutdown);
  EXPECT_EQ(decode_controlword(kCwSwitchOn), Cia402Command::kSwitchOn);
  EXPECT_EQ(decode_controlword(kCwEnableOperation), Cia402Command::kEnableOperation);
  EXPECT_EQ(decode_controlword(kCwDisableVoltage), Cia402Command::kDisableVoltage);
  EXPECT_EQ(decode_controlword(kCwQuickStop), Cia402Command::kQuickStop);
  EXPECT_EQ(decode_controlword(kCwFaultReset), Cia402Command::kFaultReset);
  EXPECT_EQ(decode_controlword(0x000B), Cia402Command::kQuickStop);  // bit 2 low: quick stop
}

TEST(Protocol, CspPdos) {
  const CanFrame r = make_rpdo_csp(0x201, kCwEnableOperation, -123456, false);
  EXPECT_EQ(r.len, 6);
  EXPECT_EQ(r.flags, 0);
  const auto rd = decode_rpdo_csp(r);
  ASSERT_TRUE(rd.ok());
  EXPECT_EQ(rd.value().controlword, kCwEnableOperation);
  EXPECT_EQ(rd.value().target_counts, -123456);
  EXPECT_TRUE(make_rpdo_csp(0x201, 0, 0, true).is_fd());

  CspFeedback fb{0x1237, 987654321, -250, true};
  const CanFrame t = make_tpdo_csp(0x181, fb, false);
  EXPECT_EQ(t.len, 8);
  const auto td = decode_tpdo_csp(t, true);
  ASSERT_TRUE(td.ok());
  EXPECT_EQ(td.value().statusword, 0x1237);
  EXPECT_EQ(td.value().position_counts, 987654321);
  EXPECT_EQ(td.value().torque_permille, -250);
  EXPECT_EQ(decode_tpdo_csp(t, false).error(), FrameStatus::kBadLength);
  fb.has_torque = false;
  EXPECT_EQ(make_tpdo_csp(0x181, fb, false).len, 6);
}

TEST(Protocol, InterpolationPeriod) {
  const auto p = encode_interpolation_period(2'500'000);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p.value().value, 25);
  EXPECT_EQ(p.value().exponent, -4);
  EXPECT_EQ(interpolation_period_ns(p.value()), 2'500'000);
  EXPECT_EQ(encode_interpolation_period(1'000'000).value().value, 1);
  EXPECT_EQ(encode_interpolation_period(1'000'000).value().exponent, -3);
  EXPECT_EQ(encode_interpolation_period(400'000).value().value, 4);
  EXPECT_EQ(encode_interpolation_period(400'000).value().exponent, -4);
  EXPECT_EQ(encode_interpolation_period(250'000).value().value, 25);
  EXPECT_EQ(encode_interpolation_period(250'000).value().exponent, -5);
  EXPECT_FALSE(encode_interpolation_period(3'333'333).ok());
  EXPECT_FALSE(encode_interpolation_period(0).ok());
  EXPECT_EQ(interpolation_period_ns(InterpolationPeriod{1, 2}), 0);
}

TEST(Protocol, PdoMapEntry) {
  EXPECT_EQ(pdo_map_entry(0x607A, 0, 32), 0x607A0020U);
  EXPECT_EQ(pdo_map_entry(0x6040, 0, 16), 0x60400010U);
}

}  // namespace
}  // namespace c3::hal::co
