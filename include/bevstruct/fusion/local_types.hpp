#pragma once
/// @file What local fusion hands to global fusion: one frame's clean walls and
/// columns, in the sensor frame.

#include <limits>
#include <vector>

#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// A fused wall of one frame (sensor frame).
struct LocalWall {
  PolarSegmentd line;                    ///< fused line, canonical polar form
  Mat2<double> cov = Mat2<double>::Identity() * 1e-2;  ///< covariance of (ρ [m], α [rad])
  int members = 1;                       ///< detections fused into it
  double total_length_m = 0.0;           ///< summed length of the members [m]
  double thickness_m = std::numeric_limits<double>::quiet_NaN();  ///< NaN = unknown
  double score = 1.0;                    ///< mean member score in [0, 1]
  int support = 0;                       ///< summed detector support (points/pixels) of the members
  Segment2d segment() const { return line.to_segment(); }
};

/// A fused column of one frame (sensor frame).
struct LocalColumn {
  Vec2d center_m = Vec2d::Zero();  ///< [m]
  double radius_m = 0.0;           ///< [m]
  int members = 1;
  double score = 1.0;
};

/// A corner: two fused walls that meet near both of their endpoints.
struct LocalCorner {
  int wall_a = -1, wall_b = -1;     ///< indices into LocalFusionResult::walls
  Vec2d point_m = Vec2d::Zero();    ///< intersection of the two lines [m]
};

/// Output of local fusion for one frame.
struct LocalFusionResult {
  std::vector<LocalWall> walls;
  std::vector<LocalColumn> columns;
  std::vector<LocalCorner> corners;
  std::vector<int> labels;  ///< cluster label per input detection (−1 = dropped as short or noise)
};

}  // namespace bevstruct
