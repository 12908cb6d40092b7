#pragma once
/// @file Segments in endpoint form and in the method's polar form.
///
/// Polar segment (ρ, α, d1, d2) — see shared CONTRACTS.md:
///  - ρ ≥ 0 is the distance from the origin to the infinite line;
///  - α ∈ (−π, π] is the angle of the line's normal n = (cos α, sin α);
///  - the direction is t = (−sin α, cos α) and the foot is ρ·n;
///  - the endpoints are foot + d1·t and foot + d2·t, with d1 ≤ d2.
///
/// Origin rule: when ρ ≤ kOriginTol<T> (the line passes through the origin,
/// up to rounding) ρ is set to 0 and α is chosen in (−π/2, π/2], i.e. the
/// normal with positive x; when n.x is zero up to 64 ulp (the line y = 0)
/// the normal is n = (0, 1), α = π/2. This makes
/// the representation unique. Near the origin, α of two almost identical lines
/// can therefore differ by π; code that averages or compares lines must use
/// line-space helpers (see polar_align()) instead of raw (ρ, α).
///
/// Polar segments are undirected: endpoints → polar → endpoints returns the
/// two endpoints sorted by their position along t.

#include <cmath>
#include <limits>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// ρ at or below which a line is treated as passing through the origin [m].
template <class T>
inline constexpr T kOriginTol = std::is_same_v<T, float> ? T(1e-6) : T(1e-12);

/// A segment given by its two endpoints (metres, in some frame).
template <class T>
struct Segment2 {
  Vec2<T> p1 = Vec2<T>::Zero();  ///< first endpoint [m]
  Vec2<T> p2 = Vec2<T>::Zero();  ///< second endpoint [m]

  Segment2() = default;
  Segment2(const Vec2<T>& a, const Vec2<T>& b) : p1(a), p2(b) {}
  Segment2(T x1, T y1, T x2, T y2) : p1(x1, y1), p2(x2, y2) {}

  /// Length [m].
  T length() const { return (p2 - p1).norm(); }
  /// Midpoint [m].
  Vec2<T> midpoint() const { return T(0.5) * (p1 + p2); }
  /// Unit direction p1 → p2; precondition: length() > 0.
  Vec2<T> direction() const { return (p2 - p1).normalized(); }
  /// Undirected orientation of the line in [0, π).
  T orientation() const {
    const Vec2<T> d = p2 - p1;
    return wrap_to_half_turn(std::atan2(d.y(), d.x()));
  }
  /// True when both endpoints are finite.
  bool is_finite() const { return p1.allFinite() && p2.allFinite(); }

  template <class U>
  Segment2<U> cast() const {
    return Segment2<U>(p1.template cast<U>(), p2.template cast<U>());
  }
};

/// A segment in the method's polar form; invariants in the file comment.
template <class T>
struct PolarSegment {
  T rho = T(0);    ///< distance origin → line [m], ≥ 0
  T alpha = T(0);  ///< normal angle [rad], (−π, π]
  T d1 = T(0);     ///< start position along t [m]
  T d2 = T(0);     ///< end position along t [m], d1 ≤ d2

  /// Unit normal n = (cos α, sin α).
  Vec2<T> normal() const { return Vec2<T>(std::cos(alpha), std::sin(alpha)); }
  /// Unit direction t = (−sin α, cos α).
  Vec2<T> direction() const { return Vec2<T>(-std::sin(alpha), std::cos(alpha)); }
  /// Foot of the perpendicular from the origin, ρ·n.
  Vec2<T> foot() const { return rho * normal(); }
  /// Point at position d along the line.
  Vec2<T> point_at(T d) const { return foot() + d * direction(); }
  /// Length d2 − d1 [m].
  T length() const { return d2 - d1; }
  /// Position of the projection of p on the line, t·p.
  T project(const Vec2<T>& p) const { return direction().dot(p); }
  /// Signed distance of p from the line, n·p − ρ.
  T signed_distance(const Vec2<T>& p) const { return normal().dot(p) - rho; }

  /// Endpoint form (the same values as point_at(d1), point_at(d2), with one cos and one sin).
  Segment2<T> to_segment() const {
    const Vec2<T> n = normal(), t(-n.y(), n.x()), f = rho * n;
    return Segment2<T>(f + d1 * t, f + d2 * t);
  }

  /// Builds the canonical polar form from a normal angle, a signed offset
  /// ρ_s = n·p (any sign) and two positions; enforces every invariant.
  static PolarSegment canonical(T alpha_rad, T rho_signed, T da, T db) {
    PolarSegment s;
    T a = wrap_to_pi(alpha_rad);
    T r = rho_signed;
    if (r < T(0)) {  // flip the normal: t flips too, so positions negate
      r = -r;
      a = wrap_to_pi(a + kPi<T>);
      da = -da;
      db = -db;
    }
    if (r <= kOriginTol<T>) {
      r = T(0);
      // Keep the normal with n.x > 0; at n.x ≈ 0 (a line along x) keep n.y > 0.
      // The tolerance absorbs atan2 rounding so both orientations agree.
      const T c = std::cos(a);
      const T tol = T(64) * std::numeric_limits<T>::epsilon();
      if (c < -tol || (std::abs(c) <= tol && std::sin(a) < T(0))) {
        a = wrap_to_pi(a + kPi<T>);
        da = -da;
        db = -db;
      }
    }
    s.rho = r;
    s.alpha = a;
    s.d1 = std::min(da, db);
    s.d2 = std::max(da, db);
    return s;
  }

  /// Polar form of an endpoint segment. Throws bevstruct::Error when the
  /// endpoints are not finite or coincide (the line is undefined).
  static PolarSegment from_segment(const Segment2<T>& seg) {
    BEVSTRUCT_CHECK(seg.is_finite(), "segment endpoints must be finite");
    const Vec2<T> d = seg.p2 - seg.p1;
    const T len = d.norm();
    BEVSTRUCT_CHECK(len > T(0), "degenerate segment: both endpoints are equal");
    const Vec2<T> t = d / len;
    const Vec2<T> n(t.y(), -t.x());  // t = rot90(n)
    const T alpha = std::atan2(n.y(), n.x());
    // Average both endpoints' offsets: exact for an exact line, symmetric in p1/p2.
    const T rho_s = T(0.5) * (n.dot(seg.p1) + n.dot(seg.p2));
    return canonical(alpha, rho_s, t.dot(seg.p1), t.dot(seg.p2));
  }

  template <class U>
  PolarSegment<U> cast() const {
    PolarSegment<U> s;
    s.rho = U(rho);
    s.alpha = U(alpha);
    s.d1 = U(d1);
    s.d2 = U(d2);
    return s;
  }
};

using Segment2f = Segment2<float>;
using Segment2d = Segment2<double>;
using PolarSegmentf = PolarSegment<float>;
using PolarSegmentd = PolarSegment<double>;

/// A line in *signed* polar form: the same set as a PolarSegment, but with
/// the normal chosen freely, so ρ may be negative. Used to average lines.
template <class T>
struct SignedLine {
  T alpha = T(0);  ///< normal angle [rad]
  T rho = T(0);    ///< signed offset n·p [m], any sign
  T d1 = T(0);     ///< start along t(α) [m]
  T d2 = T(0);     ///< end along t(α) [m]
};

/// Re-expresses s with the normal within π/2 of `ref_alpha_rad` (ρ may turn
/// negative). Lines near the origin, whose canonical α may flip by π, then
/// average and compare consistently. Inverse: PolarSegment::canonical().
template <class T>
inline SignedLine<T> polar_align(const PolarSegment<T>& s, T ref_alpha_rad) {
  SignedLine<T> l{s.alpha, s.rho, s.d1, s.d2};
  if (std::abs(angle_diff(s.alpha, ref_alpha_rad)) > kPi<T> / T(2)) {
    l.alpha = wrap_to_pi(s.alpha + kPi<T>);
    l.rho = -s.rho;
    l.d1 = -s.d2;
    l.d2 = -s.d1;
  }
  return l;
}

/// Transforms a polar segment by an SE(2) pose, exactly:
/// α' = α + yaw, ρ'_s = ρ + n'·t, d' = d + t'·t, then re-canonicalised (ρ' ≥ 0).
template <class T>
inline PolarSegment<T> transform(const SE2<T>& T_ab, const PolarSegment<T>& s) {
  const T a = s.alpha + T_ab.yaw_rad;
  const Vec2<T> n(std::cos(a), std::sin(a));
  const Vec2<T> t(-std::sin(a), std::cos(a));
  const Vec2<T> tr = T_ab.translation();
  const T off = t.dot(tr);
  return PolarSegment<T>::canonical(a, s.rho + n.dot(tr), s.d1 + off, s.d2 + off);
}

/// Transforms both endpoints of a segment.
template <class T>
inline Segment2<T> transform(const SE2<T>& T_ab, const Segment2<T>& s) {
  return Segment2<T>(T_ab * s.p1, T_ab * s.p2);
}

/// Unsigned distance from p to the infinite line of s.
template <class T>
inline T point_line_distance(const Vec2<T>& p, const PolarSegment<T>& s) {
  return std::abs(s.signed_distance(p));
}

/// Unsigned distance from p to the infinite line through seg (seg non-degenerate).
template <class T>
inline T point_line_distance(const Vec2<T>& p, const Segment2<T>& seg) {
  const Vec2<T> d = seg.p2 - seg.p1;
  const T len = d.norm();
  BEVSTRUCT_ASSERT(len > T(0));
  return std::abs(d.x() * (p.y() - seg.p1.y()) - d.y() * (p.x() - seg.p1.x())) / len;
}

/// Distance from p to the closed segment (falls back to the point distance
/// for a degenerate segment).
template <class T>
inline T point_segment_distance(const Vec2<T>& p, const Segment2<T>& seg) {
  const Vec2<T> d = seg.p2 - seg.p1;
  const T l2 = d.squaredNorm();
  if (l2 <= T(0)) return (p - seg.p1).norm();
  const T u = std::clamp((p - seg.p1).dot(d) / l2, T(0), T(1));
  return (seg.p1 + u * d - p).norm();
}

/// Distance from p to a polar segment (clamped to [d1, d2]).
template <class T>
inline T point_segment_distance(const Vec2<T>& p, const PolarSegment<T>& s) {
  const T u = std::clamp(s.project(p), s.d1, s.d2);
  return (s.point_at(u) - p).norm();
}

/// Undirected angle between two segments' lines, in [0, π/2].
template <class T>
inline T line_angle_diff(const Segment2<T>& a, const Segment2<T>& b) {
  return line_angle_diff(a.orientation(), b.orientation());
}

/// Intersection of two infinite lines; false when (nearly) parallel.
template <class T>
inline bool intersect_lines(const PolarSegment<T>& a, const PolarSegment<T>& b, Vec2<T>& out) {
  // n_a·p = ρ_a, n_b·p = ρ_b
  const T det = std::sin(b.alpha - a.alpha);
  if (std::abs(det) < T(1e-9)) return false;
  const T ca = std::cos(a.alpha), sa = std::sin(a.alpha);
  const T cb = std::cos(b.alpha), sb = std::sin(b.alpha);
  out = Vec2<T>((a.rho * sb - b.rho * sa) / det, (b.rho * ca - a.rho * cb) / det);
  return true;
}

}  // namespace bevstruct
