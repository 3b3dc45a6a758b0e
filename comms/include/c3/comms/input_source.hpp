// InputSource: a hand-frame source running on its own non-RT thread ("c3-input"), which
// parses, validates (FrameValidator) and publishes into an in-process FrameMailbox. The
// IK task reads that mailbox through frames() (a FrameSource); a status command reads
// status() (a copy, safe from any thread).
//
// Host only (target c3_comms_io). start()/stop() are for the program's set-up and
// shut-down; nothing here runs on an RT thread except the mailbox reads.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>

#include "c3/comms/leap_json.hpp"
#include "c3/comms/mailbox.hpp"
#include "c3/comms/udp.hpp"
#include "c3/comms/validator.hpp"

namespace c3::comms {

enum class SourceState : std::uint8_t {
  kIdle = 0,    // not started
  kConnecting,  // opening the connection / file / socket
  kStreaming,   // frames arriving
  kStalled,     // connected, but no frame for longer than the stall timeout
  kBackoff,     // disconnected, waiting before the next attempt
  kFinished,    // a replay reached its end (no loop)
  kStopped,     // stop() was called
  kFailed,      // cannot run (bad file, bad key...): see last_error
};

const char* to_string(SourceState s) noexcept;

// --input dds: samples dropped before validation (dds_source.hpp), by reason.
struct DdsInputCounters {
  std::uint64_t wrong_frame = 0;
  std::uint64_t bad_orientation = 0;
  std::uint64_t foreign_writer = 0;
  std::uint64_t stale = 0;
  std::uint64_t writer_switches = 0;  // a silent writer replaced by another one
  std::uint64_t refused = 0;          // samples the validator refused (their frame or their hand)
  std::uint64_t resyncs = 0;          // assembler restarts: resync_samples samples made no frame
};

struct SourceStatus {
  std::string spec;  // what was asked for, e.g. "replay:data/three-claps.v6.jsonl.gz"
  SourceState state = SourceState::kIdle;
  std::string last_error;       // most recent error message (empty if none)
  std::string service_version;  // Leap: from the handshake
  std::int64_t protocol_version = 0;
  std::uint64_t messages = 0;   // messages/lines/datagrams received
  std::uint64_t frames_in = 0;  // parsed frames handed to the validator
  std::uint64_t published = 0;  // frames published to the mailbox
  std::uint64_t connects = 0;   // successful connections (Leap) / file opens (replay)
  std::uint64_t disconnects = 0;
  std::uint64_t stalls = 0;        // times the stream went quiet beyond the stall timeout
  std::uint64_t loops = 0;         // replay loops completed
  std::uint64_t shm_rejected = 0;  // shm frames failing the field check before validation
  std::int64_t last_frame_ns = 0;  // CLOCK_MONOTONIC of the last published frame
  // Every source (ADR 0110): frames refused since the last accepted one, and whether input
  // has kept arriving with no frame accepted for longer than the stall timeout (a source
  // that refuses everything is visible, not "streaming"); starvations counts the onsets.
  std::uint64_t refused_streak = 0;
  bool starved = false;
  std::uint64_t starvations = 0;
  ParseCounters parse_errors{};
  std::array<std::uint64_t, kDatagramStatusCount> datagrams{};  // UDP, by status
  std::uint64_t udp_resyncs = 0;  // UDP: the replay window followed a restarted sequence
  DdsInputCounters dds{};         // DDS
  ValidatorCounters validation{};
};

// "key value" lines, one per counter (non-zero reason counters only), for `status`.
std::string format_status(const SourceStatus& s);

class InputSource {
 public:
  using FrameObserver = std::function<void(const HandFrame&)>;
  // Every candidate the validator judged, with its verdict (--record). Input thread.
  using CandidateObserver =
      std::function<void(const FrameCandidate&, std::int64_t host_time_ns, const Verdict&)>;

  InputSource(std::string spec, const ValidatorConfig& validation);
  virtual ~InputSource();
  InputSource(const InputSource&) = delete;
  InputSource& operator=(const InputSource&) = delete;

  // Starts the input thread. False (with a message) if the source cannot start at all.
  bool start(std::string* error = nullptr);
  // Stops and joins the thread; the mailbox is closed. Idempotent.
  void stop() noexcept;

  // The IK task's FrameSource.
  FrameSource& frames() noexcept { return mailbox_; }
  FrameMailbox& mailbox() noexcept { return mailbox_; }
  [[nodiscard]] SourceStatus status() const;

  // Called on the input thread with every published frame (logging, a bridge's output,
  // tests). Set before start().
  void set_observer(FrameObserver observer) { observer_ = std::move(observer); }
  // Called on the input thread with every candidate and the validator's verdict on it,
  // before it is published (recording a session). Set before start().
  void set_candidate_observer(CandidateObserver observer) {
    candidate_observer_ = std::move(observer);
  }

 protected:
  // The thread body; returns when st is stopped or the source is done.
  virtual void run(std::stop_token st) = 0;
  // Checks that must pass before the thread starts (open files, keys, sockets).
  virtual bool prepare(std::string* /*error*/) { return true; }

  // Validates c and publishes it if accepted; host_time_ns: CLOCK_MONOTONIC of receipt.
  bool submit(const FrameCandidate& c, std::int64_t host_time_ns);
  // The same, with the verdict and the published frame (valid when accepted), for a source
  // that keeps state per sample and must commit it only from accepted ones (ADR 0110).
  Verdict submit(const FrameCandidate& c, std::int64_t host_time_ns, HandFrame& published);
  // Input that may make frames arrived (a sample, a datagram, a message that passed the
  // source's own checks): see SourceStatus::starved.
  // submit() counts as input by itself.
  void note_input(std::int64_t now_ns) noexcept;
  // Called from the source's loop: input keeps arriving but no frame was accepted for
  // longer than stall_ns (since the last accepted frame, or the first input after it).
  void check_starved(std::int64_t now_ns, std::int64_t stall_ns);
  [[nodiscard]] const ValidatorConfig& validator_config() const noexcept {
    return validator_.config();
  }
  // The stream restarted (new connection): see FrameValidator::mark_discontinuity().
  void stream_reset() noexcept { validator_.mark_discontinuity(); }

  template <class F>
  void update(F&& f) {
    std::lock_guard<std::mutex> lock(status_mu_);
    f(status_);
  }
  void set_state(SourceState s);
  void set_error(std::string message);
  void count_parse_error(ParseStatus s);

 private:
  FrameMailbox mailbox_;
  FrameValidator validator_;
  FrameObserver observer_;
  CandidateObserver candidate_observer_;
  mutable std::mutex status_mu_;  // guards status_ (input thread vs status readers; non-RT)
  SourceStatus status_;
  std::jthread thread_;
  std::atomic<bool> running_{false};
  // Input thread only (submit, note_input, check_starved).
  std::int64_t last_input_ns_ = 0;
  std::int64_t starving_since_ns_ = 0;  // first input after the last accepted frame (0: none)
};

}  // namespace c3::comms
