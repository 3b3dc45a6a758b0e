#include "c3/comms/dds_source.hpp"

#include <pthread.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "dds_entities.hpp"
#include "ros2_messages.h"

namespace c3::comms {

namespace {

constexpr double kUnitQuaternionTolerance = 1e-3;
constexpr std::int32_t kReaderDepth = 32;  // samples kept per hand topic until taken

Vec3 rotate(const RosQuaternion& q, const Vec3& v) noexcept {
  // v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z): q is unit (checked before).
  const Vec3 u{q.x, q.y, q.z};
  auto cross = [](const Vec3& a, const Vec3& b) {
    return Vec3{a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
  };
  const Vec3 t = 2.0 * cross(u, v);
  return v + q.w * t + cross(u, t);
}

}  // namespace

bool unit_quaternion(const RosQuaternion& q) noexcept {
  const double n2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
  return std::isfinite(n2) && std::abs(std::sqrt(n2) - 1.0) <= kUnitQuaternionTolerance;
}

void palm_axes(const RosQuaternion& q, Vec3& normal, Vec3& direction) noexcept {
  const double n = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
  const RosQuaternion u{q.x / n, q.y / n, q.z / n, q.w / n};
  normal = rotate(u, Vec3{0.0, -1.0, 0.0});
  direction = rotate(u, Vec3{0.0, 0.0, -1.0});
}

// --- HandFrameAssembler ---------------------------------------------------------------

bool HandFrameAssembler::live(std::size_t h, std::int64_t now_ns) const noexcept {
  return hands_[h].seen && now_ns - hands_[h].arrival_ns <= hand_timeout_ns_;
}

bool HandFrameAssembler::complete(std::int64_t now_ns) const noexcept {
  for (std::size_t h = 0; h < hands_.size(); ++h) {
    if (!in_open_[h] && live(h, now_ns)) {
      return false;
    }
  }
  return true;
}

// The stamp a hand's next sample must be newer than: its newest sample not refused.
std::int64_t HandFrameAssembler::newest_us(std::size_t h) const noexcept {
  const Hand& hd = hands_[h];
  std::int64_t t = std::numeric_limits<std::int64_t>::min();
  if (hd.has_ref) {
    t = hd.ref.stamp_us;
  }
  if (hd.carried && hd.next.stamp_us > t) {
    t = hd.next.stamp_us;
  }
  return t;
}

void HandFrameAssembler::open(const HandPoseSample& s) noexcept {
  open_ = true;
  open_stamp_us_ = s.stamp_us;
  open_since_ns_ = s.arrival_ns;
  in_open_ = {};
  in_open_[s.hand] = true;
}

// Everything kept from earlier samples goes: the frame clock, both hands' references and
// carried samples, the open frame; new tracking ids make the validator start new tracks.
void HandFrameAssembler::restart() noexcept {
  last_frame_stamp_us_ = std::numeric_limits<std::int64_t>::min();
  open_ = false;
  in_open_ = {};
  for (std::size_t h = 0; h < hands_.size(); ++h) {
    new_track(h);
  }
  behind_run_ = 0;
  ++resyncs_;
}

// s becomes its hand's next sample; the velocity is from the hand's accepted reference.
void HandFrameAssembler::take(const HandPoseSample& s) noexcept {
  Hand& h = hands_[s.hand];
  h.velocity_mm_s = Vec3{};
  if (h.has_ref && s.stamp_us > h.ref.stamp_us) {
    // A non-finite position (the validator refuses it) gives no velocity, and since only
    // accepted samples become the reference, a refused one (NaN, 1e308 m, a teleport) never
    // enters the next sample's velocity.
    const Vec3 d = s.position_m - h.ref.position_m;
    const double dt = static_cast<double>(s.stamp_us - h.ref.stamp_us) * 1e-6;
    const Vec3 v = (1000.0 / dt) * d;
    if (std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z)) {
      h.velocity_mm_s = v;
    }
  }
  h.next = s;
  h.carried = true;
}

HandFrameAssembler::Ready HandFrameAssembler::add(const HandPoseSample& s) {
  Ready r;
  Hand& h = hands_[s.hand];
  if (!live(s.hand, s.arrival_ns)) {
    new_track(s.hand);  // (re)appeared: a new hand for the validator
  }
  h.seen = true;
  h.arrival_ns = s.arrival_ns;
  const bool stale = s.stamp_us <= newest_us(s.hand);
  const bool behind =
      stale || s.stamp_us <= last_frame_stamp_us_ || (open_ && s.stamp_us < open_stamp_us_);
  if (behind && ++behind_run_ >= resync_samples_) {
    restart();  // the stream restarted below what is kept: follow it from this sample
    r.resync = true;
  } else if (stale) {
    r.stale = true;
    return r;
  } else if (behind) {
    take(s);
    return r;  // carried into the next frame only
  }
  behind_run_ = 0;
  take(s);
  if (open_ && s.stamp_us == open_stamp_us_) {
    in_open_[s.hand] = true;
  } else {
    if (open_) {
      r.frame[r.count++] = build(s.arrival_ns);
    }
    open(s);
  }
  if (complete(s.arrival_ns)) {
    r.frame[r.count++] = build(s.arrival_ns);
  }
  return r;
}

std::optional<FrameCandidate> HandFrameAssembler::poll(std::int64_t now_ns) {
  if (!open_ || now_ns < deadline_ns()) {
    return std::nullopt;
  }
  return build(now_ns);
}

std::int64_t HandFrameAssembler::deadline_ns() const noexcept {
  return open_ ? open_since_ns_ + pair_wait_ns_ : std::numeric_limits<std::int64_t>::max();
}

void HandFrameAssembler::new_track(std::size_t hand) noexcept {
  Hand& h = hands_[hand];
  h.tracking_id = next_tracking_id_++;
  h.velocity_mm_s = Vec3{};
  h.has_ref = false;
  h.carried = false;
}

void HandFrameAssembler::reacquire(std::size_t hand) noexcept {
  new_track(hand);
  // The frame clock came partly from the old writer's stamps; the validator starts its
  // timing afresh at the same time (the caller marks the discontinuity).
  last_frame_stamp_us_ = std::numeric_limits<std::int64_t>::min();
}

FrameCandidate HandFrameAssembler::build(std::int64_t now_ns) {
  FrameCandidate c;
  c.source_timestamp_us = open_stamp_us_;
  c.source_frame_id = ++frame_id_;
  Built& b = built_[static_cast<std::size_t>(frame_id_) % built_.size()];
  b = Built{};
  b.frame_id = frame_id_;
  b.stamp_us = open_stamp_us_;
  for (std::size_t i = 0; i < hands_.size(); ++i) {
    const Hand& h = hands_[i];
    if (!h.carried || (!in_open_[i] && !live(i, now_ns))) {
      continue;
    }
    CandidateHand& out = c.hands[c.hand_count++];
    out.type = i == 0 ? HandType::kLeft : HandType::kRight;
    out.tracking_id = h.tracking_id;
    out.palm_position_mm = 1000.0 * h.next.position_m;
    out.palm_velocity_mm_s = h.velocity_mm_s;
    palm_axes(h.next.orientation, out.palm_normal, out.direction);
    out.confidence = 1.0;
    b.used[i] = true;
    b.sample[i] = h.next;
  }
  open_ = false;
  return c;
}

void HandFrameAssembler::judged(const FrameCandidate& c, bool accepted,
                                const HandFrame& published) noexcept {
  const Built& b = built_[static_cast<std::size_t>(c.source_frame_id) % built_.size()];
  if (b.frame_id != c.source_frame_id || c.source_frame_id == 0) {
    return;
  }
  if (accepted) {
    last_frame_stamp_us_ = std::max(last_frame_stamp_us_, b.stamp_us);
  }
  for (std::size_t i = 0; i < hands_.size(); ++i) {
    if (!b.used[i]) {
      continue;
    }
    Hand& h = hands_[i];
    const HandPoseSample& smp = b.sample[i];
    const bool same = h.carried && h.next.stamp_us == smp.stamp_us;
    if (accepted && published.hands[i].present) {
      if (!h.has_ref || smp.stamp_us > h.ref.stamp_us) {
        h.ref = smp;
        h.has_ref = true;
      }
    } else if (same && (accepted || smp.stamp_us == b.stamp_us)) {
      // Refused: this hand (a per-hand reason), or the frame at this sample's own stamp
      // (a whole-frame reason is the stamp's). A hand only carried into a refused frame is
      // not the cause and stays.
      h.carried = false;
    }
  }
}

// --- DdsSource ------------------------------------------------------------------------

namespace {

using dds_detail::Entity;

class DdsSource final : public InputSource {
 public:
  DdsSource(std::string spec, std::string topic, const DdsConfig& dds,
            const ValidatorConfig& validation)
      : InputSource(std::move(spec), validation),
        topic_(std::move(topic)),
        cfg_(dds),
        assembler_(static_cast<std::int64_t>(dds.input_pair_wait_s * 1e9),
                   static_cast<std::int64_t>(dds.input_hand_timeout_s * 1e9),
                   kResyncSamplesPerFrame * validation.resync_frames) {}
  ~DdsSource() override { stop(); }

 protected:
  bool prepare(std::string* error) override;
  void run(std::stop_token st) override;

 private:
  struct HandReader {
    Entity reader;
    dds_instance_handle_t writer = 0;  // the writer this hand follows (0: none yet)
    std::int64_t writer_seen_ns = 0;
  };
  // Samples per validator resync frame after which the assembler follows a restarted
  // clock: one per hand.
  static constexpr std::int32_t kResyncSamplesPerFrame = 2;
  void take(std::size_t hand);
  void on_sample(std::size_t hand, const geometry_msgs_msg_dds__PoseStamped_& m,
                 const dds_sample_info_t& info, std::int64_t now_ns);
  bool accept_writer(std::size_t hand, dds_instance_handle_t writer, std::int64_t now_ns);
  void submit_ready(const HandFrameAssembler::Ready& r, std::int64_t now_ns);
  void submit_judged(const FrameCandidate& c, std::int64_t now_ns);

  std::string topic_;
  DdsConfig cfg_;
  HandFrameAssembler assembler_;
  Entity participant_;
  Entity waitset_;
  std::array<HandReader, 2> hands_{};
  std::int64_t last_sample_ns_ = 0;
  std::int64_t last_arrival_ns_ = 0;  // host time given to the last sample or polled frame
  bool streaming_ = false;
  bool stalled_ = false;
};

bool DdsSource::prepare(std::string* error) {
  participant_ = dds_detail::make_participant(cfg_.domain_id, error);
  if (!participant_.ok()) {
    return false;
  }
  const dds_entity_t p = participant_.get();
  waitset_ = Entity{dds_create_waitset(p)};
  // Best effort matches every writer (reliable or not); the history is deeper than the
  // sensor-data profile's 5 (depth never affects matching) so that a burst on one hand's
  // topic does not overwrite samples before this thread takes them: each one is checked
  // and counted, none silently lost here.
  dds_qos_t* qos = dds_detail::make_qos(RosQos{false, kReaderDepth});
  for (std::size_t h = 0; h < hands_.size(); ++h) {
    const std::string name =
        dds_topic_name(cfg_.ros_namespace, topic_ + (h == 0 ? "/left" : "/right"));
    const dds_entity_t t = dds_create_topic(p, &geometry_msgs_msg_dds__PoseStamped__desc,
                                            name.c_str(), nullptr, nullptr);
    const dds_entity_t r = t < 0 ? t : dds_create_reader(p, t, qos, nullptr);
    if (r < 0) {
      dds_delete_qos(qos);
      if (error != nullptr) {
        *error = "dds: cannot subscribe to " + name + ": " + dds_strretcode(r);
      }
      return false;
    }
    hands_[h].reader = Entity{r};
    (void)dds_set_status_mask(r, DDS_DATA_AVAILABLE_STATUS);
    (void)dds_waitset_attach(waitset_.get(), r, static_cast<dds_attach_t>(h));
  }
  dds_delete_qos(qos);
  return true;
}

bool DdsSource::accept_writer(std::size_t hand, dds_instance_handle_t writer, std::int64_t now_ns) {
  HandReader& hr = hands_[hand];
  if (hr.writer == writer) {
    hr.writer_seen_ns = now_ns;
    return true;
  }
  const auto timeout_ns = static_cast<std::int64_t>(cfg_.input_writer_timeout_s * 1e9);
  if (hr.writer != 0 && now_ns - hr.writer_seen_ns <= timeout_ns) {
    update([](SourceStatus& s) { ++s.dds.foreign_writer; });
    return false;
  }
  if (hr.writer != 0) {
    update([](SourceStatus& s) { ++s.dds.writer_switches; });
    assembler_.reacquire(hand);  // the new writer's clock and track
    stream_reset();
  }
  hr.writer = writer;
  hr.writer_seen_ns = now_ns;
  return true;
}

void DdsSource::on_sample(std::size_t hand, const geometry_msgs_msg_dds__PoseStamped_& m,
                          const dds_sample_info_t& info, std::int64_t now_ns) {
  update([](SourceStatus& s) { ++s.messages; });
  if (!accept_writer(hand, info.publication_handle, now_ns)) {
    return;
  }
  if (m.header.frame_id == nullptr || cfg_.input_frame_id != m.header.frame_id) {
    update([](SourceStatus& s) { ++s.dds.wrong_frame; });
    return;
  }
  HandPoseSample s;
  s.hand = hand;
  s.orientation = {m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                   m.pose.orientation.w};
  if (!unit_quaternion(s.orientation)) {
    update([](SourceStatus& st) { ++st.dds.bad_orientation; });
    return;
  }
  s.stamp_us = static_cast<std::int64_t>(m.header.stamp.sec) * 1'000'000 +
               static_cast<std::int64_t>(m.header.stamp.nanosec / 1000U);
  s.position_m = {m.pose.position.x, m.pose.position.y, m.pose.position.z};
  s.arrival_ns = now_ns;
  last_sample_ns_ = now_ns;
  note_input(now_ns);
  if (!streaming_ || stalled_) {
    streaming_ = true;
    stalled_ = false;
    set_state(SourceState::kStreaming);
  }
  submit_ready(assembler_.add(s), now_ns);
}

void DdsSource::submit_ready(const HandFrameAssembler::Ready& r, std::int64_t now_ns) {
  if (r.stale) {
    update([](SourceStatus& st) { ++st.dds.stale; });
  }
  if (r.resync) {
    // The stream restarted below what the assembler held: the validator starts afresh too.
    update([](SourceStatus& st) { ++st.dds.resyncs; });
    stream_reset();
  }
  for (std::size_t i = 0; i < r.count; ++i) {
    submit_judged(r.frame[i], now_ns);
  }
}

// Validates c and tells the assembler, so that a refused sample leaves no state there.
void DdsSource::submit_judged(const FrameCandidate& c, std::int64_t now_ns) {
  HandFrame f;
  const Verdict v = submit(c, now_ns, f);
  assembler_.judged(c, v.accepted, f);
  if (const std::uint64_t n = v.accepted ? v.hands_rejected : c.hand_count; n != 0) {
    update([n](SourceStatus& st) { st.dds.refused += n; });
  }
}

void DdsSource::take(std::size_t hand) {
  constexpr std::size_t kBatch = 16;
  for (;;) {
    std::array<void*, kBatch> samples{};
    std::array<dds_sample_info_t, kBatch> infos{};
    const dds_return_t n =
        dds_take(hands_[hand].reader.get(), samples.data(), infos.data(), kBatch, kBatch);
    if (n <= 0) {
      return;
    }
    for (dds_return_t i = 0; i < n; ++i) {
      if (infos[static_cast<std::size_t>(i)].valid_data) {
        // Strictly increasing arrival times: the samples of one batch (a burst, or a
        // receiver scheduled late) would otherwise share one host time, and the validator
        // refuses the second frame of a host time (host_time_backwards) though it is good.
        const std::int64_t now = std::max(monotonic_now_ns(), last_arrival_ns_ + 1);
        last_arrival_ns_ = now;
        on_sample(hand,
                  *static_cast<const geometry_msgs_msg_dds__PoseStamped_*>(
                      samples[static_cast<std::size_t>(i)]),
                  infos[static_cast<std::size_t>(i)], now);
      }
    }
    (void)dds_return_loan(hands_[hand].reader.get(), samples.data(), n);
  }
}

void DdsSource::run(std::stop_token st) {
  (void)pthread_setname_np(pthread_self(), "c3-input-dds");
  set_state(SourceState::kConnecting);
  constexpr std::int64_t kMaxWaitNs = 20'000'000;  // checks the stop token and the stall
  const auto stall_ns = static_cast<std::int64_t>(cfg_.input_writer_timeout_s * 1e9);
  while (!st.stop_requested()) {
    const std::int64_t now = monotonic_now_ns();
    const std::int64_t wait =
        std::clamp(assembler_.deadline_ns() - now, std::int64_t{0}, kMaxWaitNs);
    (void)dds_waitset_wait(waitset_.get(), nullptr, 0, wait);
    for (std::size_t h = 0; h < hands_.size(); ++h) {
      take(h);
    }
    const std::int64_t after = std::max(monotonic_now_ns(), last_arrival_ns_ + 1);
    if (const std::optional<FrameCandidate> f = assembler_.poll(after)) {
      last_arrival_ns_ = after;
      submit_judged(*f, after);
    }
    check_starved(after, stall_ns);
    if (streaming_ && !stalled_ && after - last_sample_ns_ > stall_ns) {
      stalled_ = true;
      update([](SourceStatus& s) {
        ++s.stalls;
        s.state = SourceState::kStalled;
      });
    }
  }
  participant_.reset();
}

}  // namespace

std::unique_ptr<InputSource> make_dds_source(const SourceSpec& spec, const InputConfig& input,
                                             const DdsConfig& dds, std::string* error) {
  auto fail = [&](std::string why) -> std::unique_ptr<InputSource> {
    if (error != nullptr) {
      *error = std::move(why);
    }
    return nullptr;
  };
  if (spec.kind != SourceKind::kDds) {
    return fail("not a dds: input");
  }
  if (!valid_ros_topic(spec.topic)) {
    return fail("dds: \"" + spec.topic +
                "\" is not a ROS topic name (NAME[/NAME...], each [A-Za-z_][A-Za-z0-9_]*)");
  }
  for (const ConfigError& e : {input.validate(), dds.validate()}) {
    if (!e.ok()) {
      return fail(e.message());
    }
  }
  return std::make_unique<DdsSource>(spec.text, spec.topic, dds, input.validation);
}

}  // namespace c3::comms
