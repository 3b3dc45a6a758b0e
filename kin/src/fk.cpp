#include "c3/kin/fk.hpp"

#include <cmath>

#include "dh.hpp"

namespace c3::kin {

namespace {

// Frames 1..n (n <= 6) of the DH chain into frames[1..n]; frames[0] = identity.
template <std::size_t N>
void chain(const ArmModel& m, const JointArray& q, std::array<Pose, N>& frames,
           std::size_t n) noexcept {
  const JointArray th = dh_from_epson(m.mapping, q);
  const auto table = dh_table(m.dim);
  frames[0] = Pose{};
  for (std::size_t i = 0; i < n; ++i) {
    frames[i + 1] = frames[i];
    detail::dh_step(frames[i + 1], std::cos(th[i]), std::sin(th[i]), table[i],
                    detail::twist_trig(table[i].alpha));
  }
}

void fill_points(const ArmModel& m, ArmKinematics& k) noexcept {
  auto set = [&k](KeyPoint p, const Vec3& v) { k.point[static_cast<std::size_t>(p)] = v; };
  set(KeyPoint::kBase, Vec3::Zero());
  set(KeyPoint::kColumnTop, Vec3{0.0, 0.0, m.dim.d1});
  set(KeyPoint::kShoulder, k.frame[1].t);
  set(KeyPoint::kElbow, k.frame[2].t);
  set(KeyPoint::kWrist, k.frame[4].t);
  set(KeyPoint::kFlange, k.frame[6].t);
  set(KeyPoint::kTcp, k.tcp.t);
}

}  // namespace

Pose fk_flange(const ArmModel& m, const JointArray& q) noexcept {
  const JointArray th = dh_from_epson(m.mapping, q);
  const auto table = dh_table(m.dim);
  Pose pose;
  for (std::size_t i = 0; i < kDof; ++i) {
    detail::dh_step(pose, std::cos(th[i]), std::sin(th[i]), table[i],
                    detail::twist_trig(table[i].alpha));
  }
  return pose;
}

Pose fk_tcp(const ArmModel& m, const JointArray& q) noexcept {
  return detail::compose(fk_flange(m, q), m.tool);
}

Vec3 wrist_centre(const ArmModel& m, const JointArray& q) noexcept {
  std::array<Pose, kDof + 1> f;
  chain(m, q, f, 4);
  return f[4].t;
}

ArmKinematics fk_all(const ArmModel& m, const JointArray& q) noexcept {
  ArmKinematics k;
  chain(m, q, k.frame, kDof);
  k.tcp = detail::compose(k.frame[kDof], m.tool);
  fill_points(m, k);
  return k;
}

ArmKinematics to_world(const ArmKinematics& in_base, const Pose& world_from_base) noexcept {
  ArmKinematics w;
  for (std::size_t i = 0; i < in_base.frame.size(); ++i) {
    w.frame[i] = world_from_base * in_base.frame[i];
  }
  w.tcp = world_from_base * in_base.tcp;
  for (std::size_t i = 0; i < kKeyPoints; ++i) {
    w.point[i] = world_from_base * in_base.point[i];
  }
  return w;
}

ArmKinematics fk_all_world(const ArmModel& m, const Pose& world_from_base,
                           const JointArray& q) noexcept {
  return to_world(fk_all(m, q), world_from_base);
}

}  // namespace c3::kin
