#pragma once
/// @file Gravity compensation for a tilted sensor with an SE(3) pose.
///
/// Write the sensor's rotation in the map (z up, gravity along −z) as
///   R = Rz(yaw) · Ry(pitch) · Rx(roll)          (ZYX Euler angles)
/// and split it into a heading part and a tilt part:
///   R_level = Rz(yaw)ᵀ R = Ry(pitch) Rx(roll)    (the sensor's tilt)
/// Then p_level = R_level p_sensor expresses the scan in the gravity-aligned
/// frame at the sensor (z up, x along the sensor's heading): the z band of the
/// flatten stage cuts horizontal slices, and the 2D pose of that levelled
/// frame in the map is SE(2)(t_x, t_y, yaw). So
///   p_map = R p + t = Rz(yaw) (R_level p) + t,
/// and the xy of p_map = SE2(t_x, t_y, yaw) · xy(p_level) exactly.
/// yaw = atan2(R₁₀, R₀₀), the same as SE2::from_matrix4.

#include <cmath>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// An SE(3) pose split into its tilt and its planar part.
template <class T>
struct LevelledPose {
  Mat3<T> R_level = Mat3<T>::Identity();  ///< tilt: p_level = R_level · p_sensor (roll, pitch removed)
  SE2<T> T_map_level;                    ///< planar pose of the levelled sensor frame in the map (x, y, yaw)
  T z_m = T(0);                          ///< sensor height in the map [m]
  T roll_rad = T(0);                     ///< roll about x [rad]
  T pitch_rad = T(0);                    ///< pitch about y [rad]
};

/// Splits a 4×4 homogeneous T_map_sensor into tilt and SE(2).
/// Throws bevstruct::Error unless the matrix is finite with an orthonormal
/// rotation (‖RᵀR − I‖ ≤ 1e-3) and a [0 0 0 1] last row. Precondition for a
/// meaningful yaw: |pitch| < π/2.
template <class T>
inline LevelledPose<T> level_pose(const Mat4<T>& T_map_sensor) {
  BEVSTRUCT_CHECK(T_map_sensor.allFinite(), "level_pose: T_map_sensor must be finite");
  const Mat3<T> R = T_map_sensor.template topLeftCorner<3, 3>();
  BEVSTRUCT_CHECK((R.transpose() * R - Mat3<T>::Identity()).norm() <= T(1e-3),
                  "level_pose: T_map_sensor's rotation block is not orthonormal");
  BEVSTRUCT_CHECK(std::abs(T_map_sensor(3, 0)) + std::abs(T_map_sensor(3, 1)) + std::abs(T_map_sensor(3, 2)) +
                          std::abs(T_map_sensor(3, 3) - T(1)) <= T(1e-6),
                  "level_pose: T_map_sensor's last row must be [0 0 0 1]");
  LevelledPose<T> out;
  const T yaw = std::atan2(R(1, 0), R(0, 0));
  const T c = std::cos(yaw), s = std::sin(yaw);
  Mat3<T> Rz;
  Rz << c, -s, T(0), s, c, T(0), T(0), T(0), T(1);
  out.R_level = Rz.transpose() * R;
  out.T_map_level = SE2<T>(T_map_sensor(0, 3), T_map_sensor(1, 3), yaw);
  out.z_m = T_map_sensor(2, 3);
  out.pitch_rad = std::asin(std::clamp(-R(2, 0), T(-1), T(1)));
  out.roll_rad = std::atan2(R(2, 1), R(2, 2));
  return out;
}

/// Rotates a cloud by R_level (out is cleared first; may not alias `points`).
/// Throws bevstruct::Error on a non-finite point, naming its index.
template <class T>
inline void level_points(std::span<const Vec3<T>> points, const Mat3<T>& R_level, std::vector<Vec3<T>>& out) {
  out.clear();
  out.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    BEVSTRUCT_CHECK(points[i].allFinite(), "level_points: point " << i << " is not finite");
    out.push_back(R_level * points[i]);
  }
}

}  // namespace bevstruct
