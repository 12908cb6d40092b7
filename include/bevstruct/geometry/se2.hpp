#pragma once
/// @file SE(2) rigid transforms (x, y, yaw), REP-103 (x forward, y left).
#include <cmath>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// A planar pose. Named by frames, e.g. `SE2d T_map_sensor` maps sensor
/// coordinates into the map: p_map = T_map_sensor * p_sensor.
/// Invariant: yaw_rad ∈ (−π, π].
template <class T>
struct SE2 {
  T x_m = T(0);     ///< translation x [m]
  T y_m = T(0);     ///< translation y [m]
  T yaw_rad = T(0); ///< rotation [rad], (−π, π]

  SE2() = default;
  /// Builds from translation [m] and yaw [rad]; throws on non-finite values.
  SE2(T x, T y, T yaw) : x_m(x), y_m(y), yaw_rad(T(0)) {
    check_finite(x, "SE2.x_m");
    check_finite(y, "SE2.y_m");
    check_finite(yaw, "SE2.yaw_rad");
    yaw_rad = wrap_to_pi(yaw);
  }

  /// Rotation matrix R(yaw).
  Mat2<T> rotation() const {
    const T c = std::cos(yaw_rad), s = std::sin(yaw_rad);
    Mat2<T> R;
    R << c, -s, s, c;
    return R;
  }
  /// Translation vector [m].
  Vec2<T> translation() const { return Vec2<T>(x_m, y_m); }

  /// p' = R p + t.
  Vec2<T> operator*(const Vec2<T>& p) const { return rotation() * p + translation(); }

  /// Composition: (A * B)(p) = A(B(p)).
  SE2 operator*(const SE2& o) const {
    const Vec2<T> t = (*this) * o.translation();
    return SE2(t.x(), t.y(), yaw_rad + o.yaw_rad);
  }

  /// Inverse transform.
  SE2 inverse() const {
    const Vec2<T> t = -(rotation().transpose() * translation());
    return SE2(t.x(), t.y(), -yaw_rad);
  }

  /// Casts to another scalar type.
  template <class U>
  SE2<U> cast() const {
    return SE2<U>(U(x_m), U(y_m), U(yaw_rad));
  }

  /// The projection of a 4×4 homogeneous SE(3) pose to SE(2): translation x, y
  /// and the yaw of the rotated x axis. Roll and pitch are dropped (level the
  /// cloud first; see cloud/level.hpp).
  static SE2 from_matrix4(const Mat4<T>& M) {
    return SE2(M(0, 3), M(1, 3), std::atan2(M(1, 0), M(0, 0)));
  }
};

using SE2f = SE2<float>;
using SE2d = SE2<double>;

}  // namespace bevstruct
