// dds_probe: the other DDS process of the DDS tests, written against the same ROS 2 IDL
// (comms/idl/ros2_messages.idl) as the bridge, and against nothing of the bridge itself.
//
//   dds_probe listen DIR --duration S [--domain D] [--namespace NS] [--best-effort]
//     subscribes to joint_states, joint_commands, tf, diagnostics and both hand targets and
//     writes each message as CSV rows into DIR (stamps in ns), plus publications.csv: every
//     DDS writer discovered on an rt/ topic with its type name and QoS (DCPSPublication).
//   dds_probe publish RECORDING [--domain D] [--namespace NS] [--topic T] [--frame F]
//                     [--hostile] [--frames N]
//     plays a Leap recording as geometry_msgs/PoseStamped on T/left and T/right at its
//     recorded pace; --hostile adds NaN poses, wrong frame ids, non-unit quaternions, a
//     second writer and a flood, and prints what it sent as JSON.
#include <dds/dds.h>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "c3/comms/dds_config.hpp"
#include "c3/comms/recording.hpp"

#include "ros2_messages.h"

namespace {

struct Options {
  std::string mode;
  std::string dir;
  std::string recording;
  double duration_s = 10.0;
  double until_quiet_s = 0.0;  // listen: stop once nothing came for this long (0: off)
  int domain = 0;
  std::string ns;
  bool best_effort = false;
  std::string topic = "hands";
  std::string frame = "leap";
  bool hostile = false;
  std::size_t frames = 0;
};

std::int64_t realtime_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::int64_t stamp_ns(const builtin_interfaces_msg_dds__Time_& t) {
  return static_cast<std::int64_t>(t.sec) * 1'000'000'000 + t.nanosec;
}

builtin_interfaces_msg_dds__Time_ ros_time(std::int64_t ns) {
  return {static_cast<std::int32_t>(ns / 1'000'000'000),
          static_cast<std::uint32_t>(ns % 1'000'000'000)};
}

dds_entity_t participant(int domain) {
  const dds_entity_t p =
      dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  if (p < 0) {
    std::fprintf(stderr, "dds_probe: participant: %s\n", dds_strretcode(p));
    std::exit(2);
  }
  return p;
}

dds_entity_t reader(dds_entity_t p, const dds_topic_descriptor_t* d, const std::string& name,
                    bool reliable) {
  const dds_entity_t t = dds_create_topic(p, d, name.c_str(), nullptr, nullptr);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_SECS(1));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 2000);
  const dds_entity_t r = dds_create_reader(p, t, q, nullptr);
  dds_delete_qos(q);
  if (r < 0) {
    std::fprintf(stderr, "dds_probe: reader %s: %s\n", name.c_str(), dds_strretcode(r));
    std::exit(2);
  }
  return r;
}

// Takes every sample of r and hands each valid one to f.
template <class T, class F>
void take_all(dds_entity_t r, F&& f) {
  for (;;) {
    void* s[64] = {nullptr};
    dds_sample_info_t info[64];
    const dds_return_t n = dds_take(r, s, info, 64, 64);
    if (n <= 0) {
      return;
    }
    for (dds_return_t i = 0; i < n; ++i) {
      if (info[i].valid_data) {
        f(*static_cast<const T*>(s[i]), info[i]);
      }
    }
    (void)dds_return_loan(r, s, n);
  }
}

void write_joints(std::FILE* f, const sensor_msgs_msg_dds__JointState_& m) {
  std::fprintf(f, "%lld,%s,%u,%u,%u", static_cast<long long>(stamp_ns(m.header.stamp)),
               m.header.frame_id, m.name._length, m.position._length, m.velocity._length);
  for (std::uint32_t i = 0; i < m.name._length; ++i) {
    std::fprintf(f, ",%s", m.name._buffer[i]);
  }
  for (std::uint32_t i = 0; i < m.position._length; ++i) {
    std::fprintf(f, ",%.17g", m.position._buffer[i]);
  }
  for (std::uint32_t i = 0; i < m.velocity._length; ++i) {
    std::fprintf(f, ",%.17g", m.velocity._buffer[i]);
  }
  std::fprintf(f, "\n");
}

int listen(const Options& o) {
  const dds_entity_t p = participant(o.domain);
  auto name = [&](const char* n) { return c3::comms::dds_topic_name(o.ns, n); };
  const bool rel = !o.best_effort;
  const dds_entity_t js =
      reader(p, &sensor_msgs_msg_dds__JointState__desc, name("joint_states"), rel);
  const dds_entity_t jc =
      reader(p, &sensor_msgs_msg_dds__JointState__desc, name("joint_commands"), rel);
  const dds_entity_t tf = reader(p, &tf2_msgs_msg_dds__TFMessage__desc, name("tf"), true);
  const dds_entity_t dg =
      reader(p, &diagnostic_msgs_msg_dds__DiagnosticArray__desc, name("diagnostics"), true);
  const dds_entity_t lt =
      reader(p, &geometry_msgs_msg_dds__PoseStamped__desc, name("left_hand_target"), rel);
  const dds_entity_t rt =
      reader(p, &geometry_msgs_msg_dds__PoseStamped__desc, name("right_hand_target"), rel);
  const dds_entity_t pubs =
      dds_create_reader(p, DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
  auto open = [&](const char* file, const char* header) {
    std::FILE* f = std::fopen((o.dir + "/" + file).c_str(), "w");
    if (f == nullptr) {
      std::fprintf(stderr, "dds_probe: cannot write %s/%s\n", o.dir.c_str(), file);
      std::exit(2);
    }
    std::fprintf(f, "%s\n", header);
    return f;
  };
  std::FILE* f_js = open("joint_states.csv", "stamp_ns,frame_id,n_name,n_position,n_velocity,...");
  std::FILE* f_jc =
      open("joint_commands.csv", "stamp_ns,frame_id,n_name,n_position,n_velocity,...");
  std::FILE* f_tf = open("tf.csv", "stamp_ns,parent,child,x,y,z,qx,qy,qz,qw");
  std::FILE* f_dg = open("diagnostics.csv", "stamp_ns,name,level,message,key=value...");
  std::FILE* f_pt = open("targets.csv", "arm,stamp_ns,frame_id,x,y,z,qx,qy,qz,qw");
  std::FILE* f_pub = open("publications.csv", "topic,type,reliable,depth");
  const auto end = std::chrono::steady_clock::now() +
                   std::chrono::milliseconds(static_cast<long long>(o.duration_s * 1000));
  auto last_message = std::chrono::steady_clock::now();
  bool any = false;
  while (std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    const auto now = std::chrono::steady_clock::now();
    if (any && o.until_quiet_s > 0.0 &&
        now - last_message >
            std::chrono::milliseconds(static_cast<long long>(o.until_quiet_s * 1000))) {
      break;
    }
    take_all<sensor_msgs_msg_dds__JointState_>(js, [&](const auto& m, const auto&) {
      write_joints(f_js, m);
      any = true;
      last_message = now;
    });
    take_all<sensor_msgs_msg_dds__JointState_>(
        jc, [&](const auto& m, const auto&) { write_joints(f_jc, m); });
    take_all<tf2_msgs_msg_dds__TFMessage_>(tf, [&](const auto& m, const auto&) {
      for (std::uint32_t i = 0; i < m.transforms._length; ++i) {
        const auto& t = m.transforms._buffer[i];
        std::fprintf(f_tf, "%lld,%s,%s,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                     static_cast<long long>(stamp_ns(t.header.stamp)), t.header.frame_id,
                     t.child_frame_id, t.transform.translation.x, t.transform.translation.y,
                     t.transform.translation.z, t.transform.rotation.x, t.transform.rotation.y,
                     t.transform.rotation.z, t.transform.rotation.w);
      }
    });
    take_all<diagnostic_msgs_msg_dds__DiagnosticArray_>(dg, [&](const auto& m, const auto&) {
      for (std::uint32_t i = 0; i < m.status._length; ++i) {
        const auto& s = m.status._buffer[i];
        std::fprintf(f_dg, "%lld,%s,%u,%s", static_cast<long long>(stamp_ns(m.header.stamp)),
                     s.name, static_cast<unsigned>(s.level), s.message);
        for (std::uint32_t k = 0; k < s.values._length; ++k) {
          std::fprintf(f_dg, ",%s=%s", s.values._buffer[k].key, s.values._buffer[k].value);
        }
        std::fprintf(f_dg, "\n");
      }
    });
    int arm = 0;
    for (const dds_entity_t r : {lt, rt}) {
      take_all<geometry_msgs_msg_dds__PoseStamped_>(r, [&](const auto& m, const auto&) {
        std::fprintf(f_pt, "%s,%lld,%s,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n",
                     arm == 0 ? "left" : "right", static_cast<long long>(stamp_ns(m.header.stamp)),
                     m.header.frame_id, m.pose.position.x, m.pose.position.y, m.pose.position.z,
                     m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
                     m.pose.orientation.w);
      });
      ++arm;
    }
    take_all<dds_builtintopic_endpoint_t>(pubs, [&](const auto& e, const auto&) {
      if (std::string(e.topic_name).rfind("rt/", 0) != 0) {
        return;
      }
      dds_reliability_kind_t rk{};
      dds_duration_t blocking = 0;
      dds_history_kind_t hk{};
      int32_t depth = 0;
      (void)dds_qget_reliability(e.qos, &rk, &blocking);
      (void)dds_qget_history(e.qos, &hk, &depth);
      std::fprintf(f_pub, "%s,%s,%d,%d\n", e.topic_name, e.type_name,
                   rk == DDS_RELIABILITY_RELIABLE ? 1 : 0,
                   hk == DDS_HISTORY_KEEP_LAST ? depth : -1);
    });
  }
  for (std::FILE* f : {f_js, f_jc, f_tf, f_dg, f_pt, f_pub}) {
    std::fclose(f);
  }
  (void)dds_delete(p);
  return 0;
}

// --- publish --------------------------------------------------------------------------

struct Writer {
  dds_entity_t participant = 0;
  std::array<dds_entity_t, 2> hand{};
};

Writer make_writer(const Options& o) {
  Writer w;
  w.participant = participant(o.domain);
  dds_qos_t* q = dds_create_qos();  // a ROS tracker's default QoS: reliable, keep last 10
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 10);
  for (std::size_t h = 0; h < 2; ++h) {
    const std::string name =
        c3::comms::dds_topic_name(o.ns, o.topic + (h == 0 ? "/left" : "/right"));
    const dds_entity_t t = dds_create_topic(
        w.participant, &geometry_msgs_msg_dds__PoseStamped__desc, name.c_str(), nullptr, nullptr);
    w.hand[h] = dds_create_writer(w.participant, t, q, nullptr);
    if (w.hand[h] < 0) {
      std::fprintf(stderr, "dds_probe: writer %s: %s\n", name.c_str(), dds_strretcode(w.hand[h]));
      std::exit(2);
    }
  }
  dds_delete_qos(q);
  return w;
}

// Waits until every hand writer has a reader (the controller's DdsSource), at most 20 s.
bool wait_matched(const Writer& w) {
  for (int i = 0; i < 2000; ++i) {
    bool all = true;
    for (const dds_entity_t h : w.hand) {
      dds_publication_matched_status_t st{};
      (void)dds_get_publication_matched_status(h, &st);
      all = all && st.current_count > 0;
    }
    if (all) {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// The Leap hand as a PoseStamped: R (0, -1, 0) = palm normal, R (0, 0, -1) = direction.
geometry_msgs_msg_dds__PoseStamped_ pose(const c3::comms::HandSample& s, std::int64_t stamp,
                                         const std::string& frame) {
  const Eigen::Vector3d n(s.palm_normal.x, s.palm_normal.y, s.palm_normal.z);
  const Eigen::Vector3d d(s.direction.x, s.direction.y, s.direction.z);
  Eigen::Matrix3d r;
  r.col(1) = -n;
  r.col(2) = -d;
  r.col(0) = r.col(1).cross(r.col(2));
  const Eigen::Quaterniond q(r);
  geometry_msgs_msg_dds__PoseStamped_ m{};
  m.header.stamp = ros_time(stamp);
  m.header.frame_id = const_cast<char*>(frame.c_str());
  m.pose.position = {s.palm_position_mm.x * 1e-3, s.palm_position_mm.y * 1e-3,
                     s.palm_position_mm.z * 1e-3};
  m.pose.orientation = {q.x(), q.y(), q.z(), q.w()};
  return m;
}

struct Sent {
  std::size_t frames = 0;
  std::size_t samples = 0;
  std::size_t nan = 0;
  std::size_t wrong_frame = 0;
  std::size_t bad_orientation = 0;
  std::size_t foreign = 0;
  std::size_t flood = 0;
};

// One burst of every hostile input, stamps after `stamp`: on the left hand's topic, then a
// flood on the right's. `other` is a
// second writer on the same topics, matched since the start (a writer that has only just
// matched may not be matched by the reader yet, and its samples would never arrive).
void hostile(const Options& o, const Writer& w, const Writer& other, const c3::comms::HandSample& s,
             std::int64_t& stamp, Sent& sent) {
  // A NaN position, 3 ms after the last frame (so that it is not refused for its interval
  // first): the validator's hand check must reject it.
  auto m = pose(s, stamp += 3'000'000, o.frame);
  m.pose.position.x = std::numeric_limits<double>::quiet_NaN();
  (void)dds_write(w.hand[0], &m);
  ++sent.nan;
  // Dropped before the validator: a wrong frame id, a non-unit quaternion.
  const std::string wrong = "not_" + o.frame;
  m = pose(s, stamp += 3'000'000, wrong);
  (void)dds_write(w.hand[0], &m);
  ++sent.wrong_frame;
  m = pose(s, stamp += 3'000'000, o.frame);
  m.pose.orientation = {0.0, 0.0, 0.0, 2.0};
  (void)dds_write(w.hand[0], &m);
  ++sent.bad_orientation;
  // A second writer on the same topic while the first is alive: ignored.
  for (int i = 0; i < 5; ++i) {
    auto f = pose(s, stamp += 3'000'000, o.frame);
    f.pose.position.y += 0.2;
    (void)dds_write(other.hand[0], &f);
    ++sent.foreign;
  }
  // A flood on the right hand's topic: 200 samples 100 us apart in stamps, as fast as the
  // writer goes (its own reader history: the left hand's samples above are not overwritten).
  for (int i = 0; i < 200; ++i) {
    auto f = pose(s, stamp += 100'000, o.frame);
    (void)dds_write(w.hand[1], &f);
    ++sent.flood;
  }
}

int publish(const Options& o) {
  std::string err;
  auto loaded = c3::comms::load_recording(o.recording, {}, &err);
  if (!loaded) {
    std::fprintf(stderr, "dds_probe: %s\n", err.c_str());
    return 2;
  }
  const std::vector<c3::comms::HandFrame>& frames = loaded.value().frames;
  const Writer w = make_writer(o);
  const Writer other = o.hostile ? make_writer(o) : Writer{};
  if (!wait_matched(w) || (o.hostile && !wait_matched(other))) {
    std::fprintf(stderr, "dds_probe: no reader on %s/left and /right\n", o.topic.c_str());
    return 3;
  }
  const std::size_t n = o.frames == 0 ? frames.size() : std::min(o.frames, frames.size());
  const auto t0 = std::chrono::steady_clock::now();
  const std::int64_t r0 = realtime_ns();
  const std::int64_t f0 = frames.front().timestamp_ns;
  std::int64_t last_stamp = 0;
  Sent sent;
  for (std::size_t i = 0; i < n; ++i) {
    const c3::comms::HandFrame& f = frames[i];
    std::this_thread::sleep_until(t0 + std::chrono::nanoseconds(f.timestamp_ns - f0));
    std::int64_t stamp = std::max(r0 + (f.timestamp_ns - f0), last_stamp + 1'000);
    for (std::size_t h = 0; h < 2; ++h) {
      if (f.hands[h].present) {
        const auto m = pose(f.hands[h], stamp, o.frame);
        (void)dds_write(w.hand[h], &m);
        ++sent.samples;
      }
    }
    last_stamp = stamp;
    ++sent.frames;
    if (o.hostile && i == n / 3 && f.hands[0].present) {
      hostile(o, w, other, f.hands[0], last_stamp, sent);
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  std::printf(
      "{\"frames\": %zu, \"samples\": %zu, \"nan\": %zu, \"wrong_frame\": %zu, "
      "\"bad_orientation\": %zu, \"foreign\": %zu, \"flood\": %zu}\n",
      sent.frames, sent.samples, sent.nan, sent.wrong_frame, sent.bad_orientation, sent.foreign,
      sent.flood);
  (void)dds_delete(w.participant);
  if (o.hostile) {
    (void)dds_delete(other.participant);
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"dds_probe: the DDS tests' subscriber and publisher"};
  app.require_subcommand(1);
  auto* l = app.add_subcommand("listen", "record the bridge's topics into DIR");
  l->add_option("dir", o.dir)->required();
  l->add_option("--duration", o.duration_s);
  l->add_flag("--best-effort", o.best_effort);
  l->add_option("--until-quiet", o.until_quiet_s);
  auto* p = app.add_subcommand("publish", "play a recording as PoseStamped per hand");
  p->add_option("recording", o.recording)->required();
  p->add_option("--topic", o.topic);
  p->add_option("--frame", o.frame);
  p->add_flag("--hostile", o.hostile);
  p->add_option("--frames", o.frames);
  for (auto* s : {l, p}) {
    s->add_option("--domain", o.domain);
    s->add_option("--namespace", o.ns);
  }
  CLI11_PARSE(app, argc, argv);
  return l->parsed() ? listen(o) : publish(o);
}
