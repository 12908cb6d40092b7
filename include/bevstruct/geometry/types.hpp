#pragma once
/// @file Fixed-size Eigen aliases used across bevstruct.
#include <Eigen/Core>
#include <numbers>

namespace bevstruct {
template <class T> using Vec2 = Eigen::Matrix<T, 2, 1>;
template <class T> using Vec3 = Eigen::Matrix<T, 3, 1>;
template <class T> using Mat2 = Eigen::Matrix<T, 2, 2>;
template <class T> using Mat3 = Eigen::Matrix<T, 3, 3>;
template <class T> using Mat4 = Eigen::Matrix<T, 4, 4>;
using Vec2f = Vec2<float>;
using Vec2d = Vec2<double>;
using Vec3f = Vec3<float>;
using Vec3d = Vec3<double>;

template <class T> inline constexpr T kPi = std::numbers::pi_v<T>;
}  // namespace bevstruct
