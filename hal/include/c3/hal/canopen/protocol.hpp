// CANopen (CiA 301) and CiA 402 drive profile: identifiers, object indices, and encoding
// and decoding of the frames the master and the fake drive exchange. Pure functions.
//
// Objects, COB-IDs, the power state machine and SDO command bytes follow CANOPEN.md and
// docs/canopen.md. Only expedited SDO (<= 4 bytes) is implemented on both sides; a server
// answering with a segmented transfer is reported as kUnsupported by the client.
//
// RT safety: all functions are noexcept, allocation-free and usable on the RT path.
// Errors: decoders return FrameStatus; a frame that does not decode changes nothing.
#pragma once

#include <cstddef>
#include <cstdint>

#include "c3/core/result.hpp"
#include "c3/hal/can/can_frame.hpp"

namespace c3::hal::co {

// --- COB-IDs (node id 1..127) --------------------------------------------------------------
inline constexpr std::uint32_t kCobNmt = 0x000;
inline constexpr std::uint32_t kCobSync = 0x080;
inline constexpr std::uint32_t kCobEmcy = 0x080;                            // + node id
inline constexpr std::uint32_t kCobTpdo[4] = {0x180, 0x280, 0x380, 0x480};  // + node id
inline constexpr std::uint32_t kCobRpdo[4] = {0x200, 0x300, 0x400, 0x500};  // + node id
inline constexpr std::uint32_t kCobSdoTx = 0x580;       // server -> client (response), + node id
inline constexpr std::uint32_t kCobSdoRx = 0x600;       // client -> server (request), + node id
inline constexpr std::uint32_t kCobHeartbeat = 0x700;   // + node id
inline constexpr std::uint32_t kCobInvalid = 1U << 31;  // PDO/EMCY COB-ID bit 31: not valid

inline constexpr std::uint8_t kMinNodeId = 1;
inline constexpr std::uint8_t kMaxNodeId = 127;
constexpr bool valid_node_id(unsigned id) noexcept {
  return id >= kMinNodeId && id <= kMaxNodeId;
}

// --- Object dictionary indices -------------------------------------------------------------
inline constexpr std::uint16_t kObjDeviceType = 0x1000;         // U32; CiA 402: low 16 bits 402
inline constexpr std::uint16_t kObjErrorRegister = 0x1001;      // U8
inline constexpr std::uint16_t kObjSyncCobId = 0x1005;          // U32
inline constexpr std::uint16_t kObjCyclePeriod = 0x1006;        // U32, us
inline constexpr std::uint16_t kObjConsumerHeartbeat = 0x1016;  // sub1..: U32 (node<<16 | ms)
inline constexpr std::uint16_t kObjProducerHeartbeat = 0x1017;  // U16, ms
inline constexpr std::uint16_t kObjSyncOverflow = 0x1019;       // U8
inline constexpr std::uint16_t kObjRpdoComm = 0x1400;           // + n; sub1 COB-ID, sub2 type
inline constexpr std::uint16_t kObjRpdoMap = 0x1600;            // + n
inline constexpr std::uint16_t kObjTpdoComm = 0x1800;           // + n
inline constexpr std::uint16_t kObjTpdoMap = 0x1A00;            // + n
inline constexpr std::uint16_t kObjFaultInject = 0x2F00;        // fake drive only: U16 error code
inline constexpr std::uint16_t kObjErrorCode = 0x603F;          // U16, last error code
inline constexpr std::uint16_t kObjControlword = 0x6040;        // U16
inline constexpr std::uint16_t kObjStatusword = 0x6041;         // U16
inline constexpr std::uint16_t kObjModesOfOperation = 0x6060;   // I8
inline constexpr std::uint16_t kObjModesOfOperationDisplay = 0x6061;  // I8
inline constexpr std::uint16_t kObjPositionActual = 0x6064;           // I32, counts
inline constexpr std::uint16_t kObjFollowingErrorWindow = 0x6065;     // U32, counts
inline constexpr std::uint16_t kObjFollowingErrorTimeout = 0x6066;    // U16, ms
inline constexpr std::uint16_t kObjVelocityActual = 0x606C;           // I32, counts/s
inline constexpr std::uint16_t kObjTorqueActual = 0x6077;             // I16, per mille rated
inline constexpr std::uint16_t kObjTargetPosition = 0x607A;           // I32, counts
inline constexpr std::uint16_t kObjQuickStopOptionCode = 0x605A;      // I16
inline constexpr std::uint16_t kObjQuickStopDecel = 0x6085;           // U32, counts/s^2
inline constexpr std::uint16_t kObjInterpolationPeriod = 0x60C2;      // sub1 U8 value, sub2 I8 exp
// Profile position (an electric gripper, ADR 0103).
inline constexpr std::uint16_t kObjMaxTorque = 0x6072;            // U16, per mille of rated
inline constexpr std::uint16_t kObjProfileVelocity = 0x6081;      // U32, counts/s
inline constexpr std::uint16_t kObjProfileAcceleration = 0x6083;  // U32, counts/s^2
inline constexpr std::uint16_t kObjProfileDeceleration = 0x6084;  // U32, counts/s^2

inline constexpr std::int8_t kModeCsp = 8;  // cyclic synchronous position
inline constexpr std::int8_t kModeProfilePosition = 1;
inline constexpr std::uint32_t kDeviceProfile402 = 402;
// CiA 401 generic I/O (the cell's safety I/O node).
inline constexpr std::uint32_t kDeviceProfile401 = 401;
inline constexpr std::uint16_t kObjDigitalInputs = 0x6000;     // sub1: U8, inputs 1..8
inline constexpr std::uint16_t kObjDigitalOutputs = 0x6200;    // sub1: U8, outputs 1..8
inline constexpr std::uint16_t kObjOutputErrorMode = 0x6206;   // sub1: U8, 1 = to error value
inline constexpr std::uint16_t kObjOutputErrorValue = 0x6207;  // sub1: U8, outputs on error

// PDO mapping entry 0xIIIISSLL (index, subindex, length in bits).
constexpr std::uint32_t pdo_map_entry(std::uint16_t index, std::uint8_t sub,
                                      std::uint8_t bits) noexcept {
  return (static_cast<std::uint32_t>(index) << 16U) | (static_cast<std::uint32_t>(sub) << 8U) |
         bits;
}

// --- NMT and heartbeat ---------------------------------------------------------------------
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};

enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};
const char* to_string(NmtState s) noexcept;

enum class [[nodiscard]] FrameStatus : std::uint8_t{
    kOk = 0,
    kWrongId,     // not the identifier this decoder is for
    kBadLength,   // payload length does not match the service
    kBadCommand,  // unknown command specifier / NMT command / state value
};
const char* to_string(FrameStatus s) noexcept;

CanFrame make_nmt(NmtCommand cmd, std::uint8_t node /* 0 = all nodes */) noexcept;
struct NmtMessage {
  NmtCommand command = NmtCommand::kStart;
  std::uint8_t node = 0;
};
Result<NmtMessage, FrameStatus> decode_nmt(const CanFrame& f) noexcept;

CanFrame make_heartbeat(std::uint8_t node, NmtState state) noexcept;
// The node id is the COB-ID - 0x700.
Result<NmtState, FrameStatus> decode_heartbeat(const CanFrame& f) noexcept;

// SYNC: no data, or one counter byte (1..overflow) when the counter is enabled (0x1019 > 1).
CanFrame make_sync(bool with_counter, std::uint8_t counter) noexcept;

// --- EMCY ----------------------------------------------------------------------------------
struct Emergency {
  std::uint16_t error_code = 0;  // 0x0000: error reset / no error
  std::uint8_t error_register = 0;
  std::uint8_t vendor[5]{};
};
CanFrame make_emcy(std::uint8_t node, const Emergency& e) noexcept;
Result<Emergency, FrameStatus> decode_emcy(const CanFrame& f) noexcept;

// Error codes the fake drive emits and the docs name (CiA 301 / 402 classes).
inline constexpr std::uint16_t kEmcyNoError = 0x0000;
inline constexpr std::uint16_t kEmcyGeneric = 0x1000;
inline constexpr std::uint16_t kEmcyOverCurrent = 0x2310;
inline constexpr std::uint16_t kEmcyDcLinkOverVoltage = 0x3210;
inline constexpr std::uint16_t kEmcyOverTemperature = 0x4310;
inline constexpr std::uint16_t kEmcyHeartbeatError = 0x8130;  // life guard / heartbeat
inline constexpr std::uint16_t kEmcyFollowingError = 0x8611;

// --- SDO (expedited) -----------------------------------------------------------------------
enum class SdoKind : std::uint8_t {
  kUploadRequest = 0,  // client: read index:sub
  kDownloadRequest,    // client: write index:sub = value (1, 2 or 4 bytes)
  kUploadResponse,     // server: value of index:sub
  kDownloadResponse,   // server: write done
  kAbort,              // either side: abort_code
  kSegmented,          // a non-expedited transfer (not supported)
};

struct SdoMessage {
  SdoKind kind = SdoKind::kUploadRequest;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint8_t size = 0;    // data bytes 1..4 when known, 0 when not indicated
  std::uint32_t value = 0;  // little-endian data (download request / upload response)
  std::uint32_t abort_code = 0;
};

CanFrame make_sdo_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept;
// size: 1, 2 or 4 bytes (3 is legal in CANopen too).
CanFrame make_sdo_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                   std::uint32_t value, std::uint8_t size) noexcept;
CanFrame make_sdo_upload_response(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                  std::uint32_t value, std::uint8_t size) noexcept;
CanFrame make_sdo_download_response(std::uint8_t node, std::uint16_t index,
                                    std::uint8_t sub) noexcept;
// from_server: true for an abort sent by the drive (COB 0x580 + id).
CanFrame make_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                        std::uint32_t code, bool from_server) noexcept;

// Decodes a request (from_server = false, COB 0x600 + id) or a response (true, 0x580 + id).
// The node id is not checked (the caller filters by COB-ID).
Result<SdoMessage, FrameStatus> decode_sdo(const CanFrame& f, bool from_server) noexcept;

// Abort codes (CiA 301).
inline constexpr std::uint32_t kSdoAbortToggle = 0x05030000;
inline constexpr std::uint32_t kSdoAbortTimeout = 0x05040000;
inline constexpr std::uint32_t kSdoAbortCommand = 0x05040001;
inline constexpr std::uint32_t kSdoAbortUnsupportedAccess = 0x06010000;
inline constexpr std::uint32_t kSdoAbortWriteOnly = 0x06010001;
inline constexpr std::uint32_t kSdoAbortReadOnly = 0x06010002;
inline constexpr std::uint32_t kSdoAbortNoObject = 0x06020000;
inline constexpr std::uint32_t kSdoAbortNotMappable = 0x06040041;
inline constexpr std::uint32_t kSdoAbortMappingLength = 0x06040042;
inline constexpr std::uint32_t kSdoAbortLength = 0x06070010;
inline constexpr std::uint32_t kSdoAbortNoSubindex = 0x06090011;
inline constexpr std::uint32_t kSdoAbortValueRange = 0x06090030;
inline constexpr std::uint32_t kSdoAbortGeneral = 0x08000000;
inline constexpr std::uint32_t kSdoAbortDeviceState = 0x08000022;
const char* sdo_abort_text(std::uint32_t code) noexcept;

// --- CiA 402 power state machine -----------------------------------------------------------
enum class Cia402State : std::uint8_t {
  kNotReadyToSwitchOn = 0,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  // a statusword pattern outside the table
};
const char* to_string(Cia402State s) noexcept;
Cia402State decode_statusword(std::uint16_t sw) noexcept;

// Statusword bits.
inline constexpr std::uint16_t kSwReadyToSwitchOn = 1U << 0;
inline constexpr std::uint16_t kSwSwitchedOn = 1U << 1;
inline constexpr std::uint16_t kSwOperationEnabled = 1U << 2;
inline constexpr std::uint16_t kSwFault = 1U << 3;
inline constexpr std::uint16_t kSwVoltageEnabled = 1U << 4;
inline constexpr std::uint16_t kSwQuickStop = 1U << 5;  // 0 = quick stop active
inline constexpr std::uint16_t kSwSwitchOnDisabled = 1U << 6;
inline constexpr std::uint16_t kSwWarning = 1U << 7;
inline constexpr std::uint16_t kSwRemote = 1U << 9;
inline constexpr std::uint16_t kSwTargetReached = 1U << 10;
inline constexpr std::uint16_t kSwInternalLimit = 1U << 11;
inline constexpr std::uint16_t kSwCspFollowing = 1U << 12;       // CSP: drive follows target
inline constexpr std::uint16_t kSwCspFollowingError = 1U << 13;  // CSP: following error
inline constexpr std::uint16_t kSwPpSetPointAck = 1U << 12;  // profile position: set-point taken

// The statusword a drive in state s reports (state bits only; for the fake drive).
std::uint16_t statusword_for(Cia402State s) noexcept;

// Controlword commands.
inline constexpr std::uint16_t kCwShutdown = 0x0006;
inline constexpr std::uint16_t kCwSwitchOn = 0x0007;
inline constexpr std::uint16_t kCwDisableOperation = 0x0007;
inline constexpr std::uint16_t kCwEnableOperation = 0x000F;
inline constexpr std::uint16_t kCwDisableVoltage = 0x0000;
inline constexpr std::uint16_t kCwQuickStop = 0x0002;
inline constexpr std::uint16_t kCwFaultReset = 0x0080;  // acts on the rising edge of bit 7
// Profile position: a rising edge of bit 4 hands the drive 0x607A; bit 5 makes it act at once.
inline constexpr std::uint16_t kCwPpNewSetPoint = 1U << 4;
inline constexpr std::uint16_t kCwPpChangeImmediately = 1U << 5;

enum class Cia402Command : std::uint8_t {
  kNone = 0,  // no transition (or a pattern the state does not accept)
  kShutdown,
  kSwitchOn,
  kEnableOperation,
  kDisableOperation,
  kDisableVoltage,
  kQuickStop,
  kFaultReset,
};
// The command a controlword encodes (CiA 402 table; bit 7 edge detection is the caller's).
Cia402Command decode_controlword(std::uint16_t cw) noexcept;

// --- Cyclic PDOs of this master ------------------------------------------------------------
// RPDO1: controlword (U16) + target position (I32), 6 bytes.
inline constexpr std::uint8_t kRpdo1Len = 6;
CanFrame make_rpdo_csp(std::uint32_t cob_id, std::uint16_t controlword, std::int32_t target_counts,
                       bool fd) noexcept;
struct CspCommand {
  std::uint16_t controlword = 0;
  std::int32_t target_counts = 0;
};
Result<CspCommand, FrameStatus> decode_rpdo_csp(const CanFrame& f) noexcept;

// TPDO1: statusword (U16) + position actual (I32) [+ torque actual (I16)], 6 or 8 bytes.
struct CspFeedback {
  std::uint16_t statusword = 0;
  std::int32_t position_counts = 0;
  std::int16_t torque_permille = 0;
  bool has_torque = false;
};
CanFrame make_tpdo_csp(std::uint32_t cob_id, const CspFeedback& fb, bool fd) noexcept;
// with_torque: the configured mapping (8 bytes) or not (6 bytes); other lengths fail.
Result<CspFeedback, FrameStatus> decode_tpdo_csp(const CanFrame& f, bool with_torque) noexcept;

// --- 0x60C2 interpolation time period: T = value * 10^exponent s --------------------------
struct InterpolationPeriod {
  std::uint8_t value = 0;
  std::int8_t exponent = 0;
};
// The exact representation of period_ns with value <= 255 and exponent -6..-1 (largest
// exponent that fits), or FrameStatus::kBadLength when none exists (e.g. 2.5 ms -> 25, -4).
Result<InterpolationPeriod, FrameStatus> encode_interpolation_period(
    std::int64_t period_ns) noexcept;
// ns of a value/exponent pair; 0 for exponents outside -9..0.
std::int64_t interpolation_period_ns(InterpolationPeriod p) noexcept;

}  // namespace c3::hal::co
