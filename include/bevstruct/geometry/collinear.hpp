#pragma once
/// @file Collinear segments: the merge test and the merged line, shared by
/// global fusion's duplicate merge and the Manhattan optimiser's merge.

#include <algorithm>
#include <cmath>
#include <utility>

#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// True when b can be merged into a: Δθ ≤ angle, every endpoint within `dist`
/// of the other line, and the extents along a overlap or leave a gap ≤ `gap`.
inline bool collinear_mergeable(const PolarSegmentd& a, const PolarSegmentd& b, double angle_rad, double dist_m,
                                double gap_m) {
  if (line_angle_diff(a.alpha, b.alpha) > angle_rad) return false;
  const Segment2d ea = a.to_segment(), eb = b.to_segment();
  if (point_line_distance(eb.p1, a) > dist_m || point_line_distance(eb.p2, a) > dist_m) return false;
  if (point_line_distance(ea.p1, b) > dist_m || point_line_distance(ea.p2, b) > dist_m) return false;
  double lo = a.project(eb.p1), hi = a.project(eb.p2);
  if (lo > hi) std::swap(lo, hi);
  const double gap = std::max(lo - a.d2, a.d1 - hi);  // < 0 when they overlap
  return gap <= gap_m;
}

/// The line through two collinear segments, weighted by w_a and w_b (> 0):
/// normal = normalised weighted sum of the aligned normals, offset = weighted
/// mean of the midpoints' offsets, extent = hull of all four endpoints.
inline PolarSegmentd merge_collinear_lines(const PolarSegmentd& a, double w_a, const PolarSegmentd& b, double w_b) {
  const SignedLine<double> lb = polar_align(b, a.alpha);
  const double wa = std::max(w_a, 1e-12), wb = std::max(w_b, 1e-12);
  const double alpha = a.alpha + wb / (wa + wb) * angle_diff(lb.alpha, a.alpha);
  const Vec2d n(std::cos(alpha), std::sin(alpha)), t(-std::sin(alpha), std::cos(alpha));
  const Segment2d ea = a.to_segment(), eb = b.to_segment();
  const double rho = (wa * n.dot(ea.midpoint()) + wb * n.dot(eb.midpoint())) / (wa + wb);
  const double p[4] = {t.dot(ea.p1), t.dot(ea.p2), t.dot(eb.p1), t.dot(eb.p2)};
  return PolarSegmentd::canonical(alpha, rho, *std::min_element(p, p + 4), *std::max_element(p, p + 4));
}

}  // namespace bevstruct
