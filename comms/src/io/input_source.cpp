#include "c3/comms/input_source.hpp"

#include <pthread.h>

#include <sstream>
#include <utility>

#include "c3/core/config.hpp"

namespace c3::comms {

const char* to_string(SourceState s) noexcept {
  switch (s) {
    case SourceState::kIdle: return "idle";
    case SourceState::kConnecting: return "connecting";
    case SourceState::kStreaming: return "streaming";
    case SourceState::kStalled: return "stalled";
    case SourceState::kBackoff: return "backoff";
    case SourceState::kFinished: return "finished";
    case SourceState::kStopped: return "stopped";
    case SourceState::kFailed: return "failed";
  }
  return "unknown";
}

std::string format_status(const SourceStatus& s) {
  std::ostringstream o;
  o << "input.spec " << s.spec << "\n";
  o << "input.state " << to_string(s.state) << "\n";
  if (!s.last_error.empty()) {
    o << "input.last_error " << s.last_error << "\n";
  }
  if (s.protocol_version != 0) {
    o << "input.protocol_version " << s.protocol_version << "\n";
  }
  if (!s.service_version.empty()) {
    o << "input.service_version " << s.service_version << "\n";
  }
  o << "input.messages " << s.messages << "\n";
  o << "input.frames_in " << s.frames_in << "\n";
  o << "input.published " << s.published << "\n";
  o << "input.connects " << s.connects << "\n";
  o << "input.disconnects " << s.disconnects << "\n";
  o << "input.stalls " << s.stalls << "\n";
  o << "input.loops " << s.loops << "\n";
  if (s.shm_rejected != 0) {
    o << "input.shm_rejected " << s.shm_rejected << "\n";
  }
  o << "input.last_frame_ns " << s.last_frame_ns << "\n";
  o << "input.refused_streak " << s.refused_streak << "\n";
  o << "input.starved " << (s.starved ? 1 : 0) << "\n";
  o << "input.starvations " << s.starvations << "\n";
  for (std::size_t i = 1; i < kParseStatusCount; ++i) {
    if (s.parse_errors[i] != 0) {
      o << "input.parse_error." << to_string(static_cast<ParseStatus>(i)) << " "
        << s.parse_errors[i] << "\n";
    }
  }
  for (std::size_t i = 0; i < kDatagramStatusCount; ++i) {
    if (s.datagrams[i] != 0) {
      o << "input.udp." << to_string(static_cast<DatagramStatus>(i)) << " " << s.datagrams[i]
        << "\n";
    }
  }
  if (s.udp_resyncs != 0) {
    o << "input.udp_resyncs " << s.udp_resyncs << "\n";
  }
  for (const auto& [name, n] : {std::pair{"wrong_frame", s.dds.wrong_frame},
                                {"bad_orientation", s.dds.bad_orientation},
                                {"foreign_writer", s.dds.foreign_writer},
                                {"stale", s.dds.stale},
                                {"writer_switches", s.dds.writer_switches},
                                {"refused", s.dds.refused},
                                {"resyncs", s.dds.resyncs}}) {
    if (n != 0) {
      o << "input.dds." << name << " " << n << "\n";
    }
  }
  const ValidatorCounters& v = s.validation;
  o << "input.validation.frames_accepted " << v.frames_accepted << "\n";
  o << "input.validation.frames_rejected " << v.frames_rejected << "\n";
  o << "input.validation.hands_accepted " << v.hands_accepted << "\n";
  o << "input.validation.hands_rejected " << v.hands_rejected << "\n";
  o << "input.validation.acquisitions " << v.acquisitions << "\n";
  o << "input.validation.gaps " << v.gaps << "\n";
  o << "input.validation.resyncs " << v.resyncs << "\n";
  o << "input.validation.rate_hz " << v.rate_hz << "\n";
  for (std::size_t i = 1; i < kRejectReasonCount; ++i) {
    if (v.by_reason[i] != 0) {
      o << "input.validation.rejected." << to_string(static_cast<RejectReason>(i)) << " "
        << v.by_reason[i] << "\n";
    }
  }
  return o.str();
}

InputSource::InputSource(std::string spec, const ValidatorConfig& validation)
    : validator_(validation) {
  status_.spec = std::move(spec);
}

InputSource::~InputSource() {
  // Derived classes call stop() in their destructors (run() uses their members); this
  // is the last line of defence for one that forgot.
  stop();
}

bool InputSource::start(std::string* error) {
  if (running_.load()) {
    return true;
  }
  if (const ConfigError bad = validator_.config().validate(); !bad.ok()) {
    if (error != nullptr) {
      *error = bad.message();
    }
    set_error(bad.message());
    set_state(SourceState::kFailed);
    return false;
  }
  std::string why;
  if (!prepare(&why)) {
    set_error(why);
    set_state(SourceState::kFailed);
    if (error != nullptr) {
      *error = why;
    }
    return false;
  }
  mailbox_.reopen();
  running_.store(true);
  thread_ = std::jthread([this](std::stop_token st) {
    // Name from the task table; scheduling stays SCHED_OTHER (cfg::kInputTask).
    pthread_setname_np(pthread_self(), std::string(cfg::kInputTask.name).c_str());
    run(std::move(st));
    mailbox_.close();
  });
  return true;
}

void InputSource::stop() noexcept {
  if (thread_.joinable()) {
    thread_.request_stop();
    thread_.join();
  }
  if (running_.exchange(false)) {
    mailbox_.close();
    update([](SourceStatus& s) {
      if (s.state != SourceState::kFailed) {
        s.state = SourceState::kStopped;
      }
    });
  }
}

SourceStatus InputSource::status() const {
  std::lock_guard<std::mutex> lock(status_mu_);
  SourceStatus s = status_;
  s.validation = validator_.counters();
  s.published = mailbox_.published();
  return s;
}

bool InputSource::submit(const FrameCandidate& c, std::int64_t host_time_ns) {
  HandFrame f;
  return submit(c, host_time_ns, f).accepted;
}

Verdict InputSource::submit(const FrameCandidate& c, std::int64_t host_time_ns, HandFrame& f) {
  note_input(host_time_ns);
  const Verdict v = validator_.validate(c, host_time_ns, f);
  if (candidate_observer_) {
    candidate_observer_(c, host_time_ns, v);
  }
  update([&](SourceStatus& s) {
    ++s.frames_in;
    if (!v.accepted) {
      ++s.refused_streak;
      return;
    }
    s.last_frame_ns = host_time_ns;
    s.refused_streak = 0;
    if (s.starved) {
      s.starved = false;
      if (s.state == SourceState::kStalled) {
        s.state = SourceState::kStreaming;
      }
    }
  });
  if (!v.accepted) {
    return v;
  }
  starving_since_ns_ = 0;
  mailbox_.publish(f);
  if (observer_) {
    observer_(f);
  }
  return v;
}

void InputSource::note_input(std::int64_t now_ns) noexcept {
  last_input_ns_ = now_ns;
  if (starving_since_ns_ == 0) {
    starving_since_ns_ = now_ns;
  }
}

void InputSource::check_starved(std::int64_t now_ns, std::int64_t stall_ns) {
  // Only while input keeps coming: a silent source is the source's own stall.
  if (starving_since_ns_ == 0 || now_ns - last_input_ns_ > stall_ns ||
      now_ns - starving_since_ns_ <= stall_ns) {
    return;
  }
  update([](SourceStatus& s) {
    if (!s.starved) {
      s.starved = true;
      ++s.starvations;
      s.state = SourceState::kStalled;
    }
  });
}

void InputSource::set_state(SourceState st) {
  update([&](SourceStatus& s) {
    // A starved source stays stalled until a frame is accepted (submit() ends it), however
    // often its input arrives.
    s.state = st == SourceState::kStreaming && s.starved ? SourceState::kStalled : st;
  });
}

void InputSource::set_error(std::string message) {
  update([&](SourceStatus& s) { s.last_error = std::move(message); });
}

void InputSource::count_parse_error(ParseStatus p) {
  update([&](SourceStatus& s) { ++s.parse_errors[static_cast<std::size_t>(p)]; });
}

}  // namespace c3::comms
