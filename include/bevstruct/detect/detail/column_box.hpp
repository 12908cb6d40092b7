#pragma once
/// @file The centre of a column from the box of its scanned points, shared by
/// every detector's column step (Hough and LSD on pixel boxes, RANSAC on the
/// reduced points). Internal (namespace detail).

#include <algorithm>
#include <cmath>

#include "bevstruct/geometry/types.hpp"

namespace bevstruct::detail {

/// Centre and radius of a column whose scanned points fill the axis-aligned
/// box [lo, hi] (metres, sensor frame, sensor at the origin). A scan sees the
/// near arc of a column only, so the box centre lies in front of the true
/// centre; it is pushed away from the sensor by max(0, r − d/2), r = half the
/// box's larger side, d = the box's extent along the view ray: exact for a
/// square column seen face-on (d = 0), ≈ 0.06 R short for a round one seen
/// over ±70°. The radius is r, at least min_radius_m.
struct ColumnBox {
  Vec2d center_m;
  double radius_m;
};
inline ColumnBox column_from_box(const Vec2d& lo, const Vec2d& hi, double min_radius_m) {
  const Vec2d size = hi - lo;
  const double r = 0.5 * size.maxCoeff();
  ColumnBox c{0.5 * (lo + hi), std::max(r, min_radius_m)};
  const double dist = c.center_m.norm();
  if (dist > 1e-9) {
    const Vec2d u = c.center_m / dist;
    const double depth = std::abs(u.x()) * size.x() + std::abs(u.y()) * size.y();  // box extent along u
    c.center_m += std::max(0.0, r - 0.5 * std::min(depth, size.maxCoeff())) * u;
  }
  return c;
}

}  // namespace bevstruct::detail
