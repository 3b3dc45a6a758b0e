// --input dds:TOPIC: hand poses from any ROS 2 hand tracker, as geometry_msgs/msg/PoseStamped
// on TOPIC/left and TOPIC/right (the operator's left and right hand; TOPIC resolved under
// dds.namespace unless it starts with '/'), through the same FrameValidator as every other
// source (docs/dds.md).
//
// A pose is the palm in the tracker frame dds.input_frame_id, in metres, with Leap's axes
// (x to the operator's right, y up, z toward the operator); its orientation maps the
// hand's axes so that the identity is the Leap rest pose: palm normal = R (0, -1, 0) (palm
// down), direction = R (0, 0, -1) (fingers away from the operator).
//
// Before the validator, each sample is checked here and dropped with a counter when:
//   wrong_frame     header.frame_id is not dds.input_frame_id
//   bad_orientation the quaternion is not finite or not unit (|q| - 1 beyond 1e-3)
//   foreign_writer  a second writer on a hand's topic while the first is alive (the first
//                   keeps the hand until silent for dds.input_writer_timeout_ms)
//   stale           its stamp is not newer than the hand's latest sample that was not
//                   refused (the validator's verdicts decide; a refused stamp is forgotten)
// NaN positions, floods, jumps and everything else are the validator's (counted there).
//
// Frames: samples with one stamp form one frame (HandFrameAssembler below). Host only
// (target c3_dds); the IK task reads the mailbox as for every source.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>

#include "c3/comms/candidate.hpp"
#include "c3/comms/dds_config.hpp"
#include "c3/comms/input_source.hpp"
#include "c3/comms/source_spec.hpp"

namespace c3::comms {

// One hand's pose sample as it came off the wire (ROS units: m, quaternion).
struct HandPoseSample {
  std::size_t hand = 0;       // kin::Hand index: 0 left, 1 right
  std::int64_t stamp_us = 0;  // header.stamp
  Vec3 position_m{};
  RosQuaternion orientation{};
  std::int64_t arrival_ns = 0;  // CLOCK_MONOTONIC
};

// Turns per-hand samples into frames. Pure logic (no DDS, no clock): tests drive it.
//   - A sample whose stamp is newer than the last accepted frame's opens a frame at that
//     stamp (a frame already open at an older stamp is handed on first).
//   - The other hand's sample with the same stamp joins it; once every live hand is in,
//     the frame is ready. A live hand: its latest sample arrived within hand_timeout.
//   - Otherwise the frame is ready pair_wait after it opened; a live hand with no sample
//     of that stamp is carried from its latest sample that was not refused.
//   - A sample not newer than the last accepted frame's stamp only updates its hand
//     (carried); one not newer than its hand's latest sample is stale and dropped.
// Palm velocity: from the hand's last accepted sample to this one, over their stamps.
//
// Refused samples leave no state (ADR 0110): the caller reports the validator's verdict
// on every frame (judged()); only an accepted frame moves the frame clock, only an
// accepted hand becomes its hand's reference (velocity, staleness), and a refused sample
// is never carried into a later frame. A stream that restarted below what the assembler
// holds (a writer's clock stepped back, a far-future stamp accepted after a writer switch)
// is followed again after resync_samples consecutive samples that made no frame: the
// assembler starts afresh (Ready::resync; the caller marks a stream discontinuity, and
// both hands get new tracking ids, so the clutch re-captures).
class HandFrameAssembler {
 public:
  HandFrameAssembler(std::int64_t pair_wait_ns, std::int64_t hand_timeout_ns,
                     std::int32_t resync_samples = 6) noexcept
      : pair_wait_ns_(pair_wait_ns),
        hand_timeout_ns_(hand_timeout_ns),
        resync_samples_(resync_samples < 1 ? 1 : resync_samples) {}

  // What a sample did: the frames it made ready, oldest first (the older open frame it
  // closed, and its own frame if no other live hand is awaited), whether it was dropped as
  // stale, and whether it restarted the assembler (a discontinuity before these frames).
  struct Ready {
    std::array<FrameCandidate, 2> frame{};
    std::size_t count = 0;
    bool stale = false;
    bool resync = false;
  };
  Ready add(const HandPoseSample& s);
  // A frame whose pair wait has ended by now_ns, if any.
  std::optional<FrameCandidate> poll(std::int64_t now_ns);
  // The validator's verdict on c, a frame of this assembler's (matched by its frame id;
  // any other is ignored): accepted and the published frame, whose present hands are the
  // accepted ones. Call it for every frame add() and poll() return, in their order,
  // before the next add().
  void judged(const FrameCandidate& c, bool accepted, const HandFrame& published) noexcept;
  // When poll() should next be called (INT64_MAX: no frame open).
  [[nodiscard]] std::int64_t deadline_ns() const noexcept;
  // A hand's writer changed: the next frames carry a new tracking id for it, and its and
  // the frame's clock start afresh (the caller marks a stream discontinuity).
  void reacquire(std::size_t hand) noexcept;
  [[nodiscard]] std::int64_t frames() const noexcept { return frame_id_; }
  // Consecutive samples that made no frame (stale or behind the frame clock), and how
  // many times that run reached resync_samples.
  [[nodiscard]] std::int32_t behind_run() const noexcept { return behind_run_; }
  [[nodiscard]] std::uint64_t resyncs() const noexcept { return resyncs_; }

 private:
  struct Hand {
    bool seen = false;
    std::int64_t arrival_ns = 0;  // latest sample's arrival, refused or not: liveness
    bool carried = false;         // next may go into a frame (not refused)
    HandPoseSample next{};        // its newest sample that was not refused
    Vec3 velocity_mm_s{};         // of next
    bool has_ref = false;         // ref: its sample in the last frame that accepted it
    HandPoseSample ref{};
    std::int32_t tracking_id = 0;
  };
  // The hands' samples in a frame built but not yet judged (two: add() builds at most two).
  struct Built {
    std::int64_t frame_id = 0;
    std::int64_t stamp_us = 0;
    std::array<bool, 2> used{};
    std::array<HandPoseSample, 2> sample{};
  };
  FrameCandidate build(std::int64_t now_ns);
  void open(const HandPoseSample& s) noexcept;
  void restart() noexcept;
  void new_track(std::size_t hand) noexcept;
  void take(const HandPoseSample& s) noexcept;
  [[nodiscard]] bool live(std::size_t h, std::int64_t now_ns) const noexcept;
  [[nodiscard]] bool complete(std::int64_t now_ns) const noexcept;
  [[nodiscard]] std::int64_t newest_us(std::size_t h) const noexcept;

  std::int64_t pair_wait_ns_;
  std::int64_t hand_timeout_ns_;
  std::int32_t resync_samples_;
  std::array<Hand, 2> hands_{};
  bool open_ = false;
  std::int64_t open_stamp_us_ = 0;
  std::int64_t open_since_ns_ = 0;
  std::array<bool, 2> in_open_{};
  std::int64_t last_frame_stamp_us_ = std::numeric_limits<std::int64_t>::min();  // accepted
  std::int64_t frame_id_ = 0;
  std::int32_t next_tracking_id_ = 1;
  std::array<Built, 2> built_{};
  std::int32_t behind_run_ = 0;
  std::uint64_t resyncs_ = 0;
};

// The sample's palm normal and direction from its orientation (the rule above).
void palm_axes(const RosQuaternion& q, Vec3& normal, Vec3& direction) noexcept;
// Finite and unit within 1e-3.
bool unit_quaternion(const RosQuaternion& q) noexcept;

// Builds the DdsSource of spec (kind kDds): validates the topic and the dds.* keys.
std::unique_ptr<InputSource> make_dds_source(const SourceSpec& spec, const InputConfig& input,
                                             const DdsConfig& dds, std::string* error);

}  // namespace c3::comms
