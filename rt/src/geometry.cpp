#include "c3/rt/geometry.hpp"

#include <algorithm>

#include "c3/kin/robot.hpp"

namespace c3::rt {

void link_points(const kin::ArmModel& model, const Pose3& mount, double tool_length,
                 const std::array<double, kin::kJointsPerArm>& q, LinkPoints& out,
                 TipJacobian* jac) noexcept {
  const kin::JointArray th = kin::dh_from_epson(model.mapping, q);
  const kin::C3Dimensions& d = model.dim;
  // DH rows (a, alpha, d) of seed Table 4.2; alpha is one of 0, +-pi/2, so cos/sin are
  // exact constants.
  const std::array<double, 6> a{d.a1, d.a2, 0.0, 0.0, 0.0, 0.0};
  const std::array<double, 6> ca{0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
  const std::array<double, 6> sa{-1.0, 0.0, -1.0, 1.0, -1.0, 0.0};
  const std::array<double, 6> dd{d.d1, 0.0, 0.0, d.d4, 0.0, d.d6};

  // T accumulates base->frame i: rotation R (row-major) and origin p.
  std::array<double, 9> r{1, 0, 0, 0, 1, 0, 0, 0, 1};
  Vec3 p{};
  std::array<Vec3, 7> o{};
  std::array<Vec3, 6> z{};  // z[i]: axis of joint i + 1 (z of frame i), base frame
  o[0] = p;
  for (std::size_t i = 0; i < 6; ++i) {
    z[i] = Vec3{r[2], r[5], r[8]};
    const double ct = std::cos(th[i]);
    const double st = std::sin(th[i]);
    // A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha):
    //  [ct, -st ca,  st sa, a ct]
    //  [st,  ct ca, -ct sa, a st]
    //  [0,   sa,     ca,    d   ]
    const std::array<double, 9> ai{ct,          -st * ca[i], st * sa[i], st,   ct * ca[i],
                                   -ct * sa[i], 0.0,         sa[i],      ca[i]};
    const Vec3 ti{a[i] * ct, a[i] * st, dd[i]};
    p = p + Vec3{r[0] * ti.x + r[1] * ti.y + r[2] * ti.z, r[3] * ti.x + r[4] * ti.y + r[5] * ti.z,
                 r[6] * ti.x + r[7] * ti.y + r[8] * ti.z};
    std::array<double, 9> rn{};
    for (std::size_t row = 0; row < 3; ++row) {
      for (std::size_t col = 0; col < 3; ++col) {
        rn[row * 3 + col] = r[row * 3 + 0] * ai[0 + col] + r[row * 3 + 1] * ai[3 + col] +
                            r[row * 3 + 2] * ai[6 + col];
      }
    }
    r = rn;
    o[i + 1] = p;
  }
  const Vec3 z6{r[2], r[5], r[8]};
  out[kBase] = mount.apply(Vec3{});
  out[kJ2Column] = mount.apply(Vec3{0.0, 0.0, d.d1});
  out[kShoulder] = mount.apply(o[1]);
  out[kElbow] = mount.apply(o[2]);
  out[kWrist] = mount.apply(o[4]);
  out[kFlange] = mount.apply(o[6]);
  const Vec3 tip = o[6] + tool_length * z6;
  out[kToolTip] = mount.apply(tip);
  if (jac != nullptr) {
    for (std::size_t i = 0; i < 6; ++i) {
      const Vec3 w = tip - o[i];
      const Vec3 c{z[i].y * w.z - z[i].z * w.y, z[i].z * w.x - z[i].x * w.z,
                   z[i].x * w.y - z[i].y * w.x};
      (*jac)[i] = mount.rotate(model.mapping.sign[i] * c);
    }
  }
}

double segment_distance_sq(Vec3 p1, Vec3 q1, Vec3 p2, Vec3 q2) noexcept {
  constexpr double kEps = 1e-12;
  const Vec3 d1 = q1 - p1;
  const Vec3 d2 = q2 - p2;
  const Vec3 r = p1 - p2;
  const double a = dot(d1, d1);
  const double e = dot(d2, d2);
  const double f = dot(d2, r);
  double s = 0.0;
  double t = 0.0;
  if (a <= kEps && e <= kEps) {
    return dot(r, r);
  }
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = dot(d1, r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = dot(d1, d2);
      const double denom = a * e - b * b;
      s = denom > kEps * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  const Vec3 c1 = p1 + s * d1;
  const Vec3 c2 = p2 + t * d2;
  const Vec3 diff = c1 - c2;
  return dot(diff, diff);
}

bool point_in_polygon(const Zone& z, Point2 p) noexcept {
  const std::size_t n = z.vertices.size();
  if (n < 3) {
    return false;
  }
  bool inside = false;
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    const Point2 a = z.vertices[i];
    const Point2 b = z.vertices[j];
    // On-edge test (collinear and within the segment's box) counts as inside.
    const double cross = (b.u - a.u) * (p.v - a.v) - (b.v - a.v) * (p.u - a.u);
    if (std::fabs(cross) <= 1e-12 && p.u >= std::min(a.u, b.u) && p.u <= std::max(a.u, b.u) &&
        p.v >= std::min(a.v, b.v) && p.v <= std::max(a.v, b.v)) {
      return true;
    }
    if ((a.v > p.v) != (b.v > p.v)) {
      const double u_cross = a.u + (p.v - a.v) * (b.u - a.u) / (b.v - a.v);
      if (p.u < u_cross) {
        inside = !inside;
      }
    }
  }
  return inside;
}

namespace {

double orient(Point2 a, Point2 b, Point2 c) noexcept {
  return (b.u - a.u) * (c.v - a.v) - (b.v - a.v) * (c.u - a.u);
}

bool on_box(Point2 a, Point2 b, Point2 p) noexcept {
  return p.u >= std::min(a.u, b.u) && p.u <= std::max(a.u, b.u) && p.v >= std::min(a.v, b.v) &&
         p.v <= std::max(a.v, b.v);
}

bool segments_intersect(Point2 p1, Point2 p2, Point2 p3, Point2 p4) noexcept {
  const double d1 = orient(p3, p4, p1);
  const double d2 = orient(p3, p4, p2);
  const double d3 = orient(p1, p2, p3);
  const double d4 = orient(p1, p2, p4);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) {
    return true;
  }
  return (d1 == 0.0 && on_box(p3, p4, p1)) || (d2 == 0.0 && on_box(p3, p4, p2)) ||
         (d3 == 0.0 && on_box(p1, p2, p3)) || (d4 == 0.0 && on_box(p1, p2, p4));
}

}  // namespace

bool rect_intersects_polygon(const Zone& z, Point2 lo, Point2 hi) noexcept {
  const std::size_t n = z.vertices.size();
  if (n < 3) {
    return false;
  }
  // Bounding-box reject first: the common case by far.
  Point2 bmin = z.vertices[0];
  Point2 bmax = z.vertices[0];
  for (const Point2& v : z.vertices) {
    bmin.u = std::min(bmin.u, v.u);
    bmin.v = std::min(bmin.v, v.v);
    bmax.u = std::max(bmax.u, v.u);
    bmax.v = std::max(bmax.v, v.v);
  }
  if (hi.u < bmin.u || lo.u > bmax.u || hi.v < bmin.v || lo.v > bmax.v) {
    return false;
  }
  // A polygon vertex inside the rectangle.
  for (const Point2& v : z.vertices) {
    if (v.u >= lo.u && v.u <= hi.u && v.v >= lo.v && v.v <= hi.v) {
      return true;
    }
  }
  // A rectangle corner inside the polygon (covers rectangle inside polygon).
  const std::array<Point2, 4> c{lo, Point2{hi.u, lo.v}, hi, Point2{lo.u, hi.v}};
  for (const Point2& p : c) {
    if (point_in_polygon(z, p)) {
      return true;
    }
  }
  // Crossing edges.
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    for (std::size_t k = 0; k < 4; ++k) {
      if (segments_intersect(z.vertices[j], z.vertices[i], c[k], c[(k + 1) % 4])) {
        return true;
      }
    }
  }
  return false;
}

}  // namespace c3::rt
