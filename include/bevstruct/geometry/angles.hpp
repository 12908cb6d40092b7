#pragma once
/// @file Angle helpers. Every angle is in radians.
#include <cmath>

#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Wraps an angle to (−π, π]. Precondition: finite input.
template <class T>
inline T wrap_to_pi(T angle_rad) {
  const T two_pi = T(2) * kPi<T>;
  T a = std::fmod(angle_rad, two_pi);  // (−2π, 2π)
  if (a <= -kPi<T>) a += two_pi;
  if (a > kPi<T>) a -= two_pi;
  return a;
}

/// Signed difference a − b wrapped to (−π, π] (directed angles).
template <class T>
inline T angle_diff(T a_rad, T b_rad) {
  return wrap_to_pi(a_rad - b_rad);
}

/// Wraps an undirected line orientation to [0, π).
template <class T>
inline T wrap_to_half_turn(T angle_rad) {
  T a = std::fmod(angle_rad, kPi<T>);
  if (a < T(0)) a += kPi<T>;
  if (a >= kPi<T>) a -= kPi<T>;
  return a;
}

/// Unsigned difference between two undirected line orientations, in [0, π/2]:
/// Δθ = min(|θi − θj| mod π, π − |θi − θj| mod π).
template <class T>
inline T line_angle_diff(T a_rad, T b_rad) {
  const T d = wrap_to_half_turn(a_rad - b_rad);  // [0, π)
  return d <= kPi<T> / T(2) ? d : kPi<T> - d;
}

/// Degrees → radians.
template <class T>
inline constexpr T deg2rad(T deg) {
  return deg * kPi<T> / T(180);
}
/// Radians → degrees.
template <class T>
inline constexpr T rad2deg(T rad) {
  return rad * T(180) / kPi<T>;
}

}  // namespace bevstruct
