#pragma once
/// @file The detector interface shared by RANSAC, Hough, LSD and YOLO-OBB.
///
/// Every detector is a value type with a config struct and
///   Detections run(const Frame& frame);
/// It takes a Frame (2D points, BEV image and its BevGrid, all sensor frame)
/// and returns metric walls and columns in the sensor frame, plus the raw
/// primitives it found (for debugging and pictures).

#include <cmath>
#include <concepts>
#include <limits>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// One frame as the detectors see it. Non-owning: the caller keeps the
/// points and the image alive during run().
struct Frame {
  std::span<const Vec2f> points_m;  ///< flattened 2D points, sensor frame [m]
  cv::Mat bev;                      ///< binary CV_8UC1 BEV image (255 = occupied), may be empty
  BevGrid grid{};                   ///< geometry of `bev`
};

/// A wall segment found in one frame (sensor frame).
struct WallDetection {
  Segment2d segment;  ///< centre line endpoints [m]
  double score = 1.0; ///< detector confidence in [0, 1] (or a support count mapped to it)
  double thickness_m = std::numeric_limits<double>::quiet_NaN();  ///< band thickness [m]; NaN = unknown
  int support = 0;    ///< number of points / pixels / merged primitives behind it
};

/// A column or small object (sensor frame).
struct ColumnDetection {
  Vec2d center_m = Vec2d::Zero();  ///< centre [m]
  double radius_m = 0.0;           ///< radius [m]
  double score = 1.0;              ///< confidence in [0, 1]
};

/// Raw detector primitives, kept for debugging and pictures.
struct RawPrimitives {
  std::vector<Segment2d> pixel_segments;  ///< segments in pixel coordinates (u, v) as the detector saw them
  std::vector<int> point_labels;          ///< per-point cluster label (−1 = noise), RANSAC only
  cv::Rect crop;                          ///< image region the detector ran on (empty = whole image)
};

/// The output of a detector.
struct Detections {
  std::vector<WallDetection> walls;
  std::vector<ColumnDetection> columns;
  RawPrimitives raw;
  void clear() {
    walls.clear();
    columns.clear();
    raw.pixel_segments.clear();
    raw.point_labels.clear();
    raw.crop = cv::Rect();
  }
};

/// The one concept all four detectors satisfy.
template <class D>
concept Detector = requires(D d, const Frame& f) {
  typename D::Config;
  { d.run(f) } -> std::same_as<Detections>;
  { d.config() } -> std::convertible_to<const typename D::Config&>;
  { D::name() } -> std::convertible_to<std::string>;
};

}  // namespace bevstruct
