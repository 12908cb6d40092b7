#pragma once
/// @file The BEV grid: the only place that converts between metres and pixels.
///
/// Conventions (documented once, here):
///  - The image is CV_8U, single channel. Occupied pixels are 255
///    (kOccupied), free pixels 0.
///  - Pixel (col u, row v) has its *centre* at the continuous coordinate
///    (u, v), the OpenCV convention of cv::HoughLinesP and LSD output.
///  - Axes: image up (−v) is sensor +x (forward); image left (−u) is sensor +y
///    (left). So the picture looks like a map seen from above, forward up:
///        u = cu − y / res,   v = cv − x / res
///        x = (cv − v)·res,   y = (cu − u)·res
///    These are exact inverses of each other (up to floating point rounding).
///  - The sensor (metric origin) is at the centre of pixel (cu, cv); by default
///    (width/2, height/2).

#include <cmath>
#include <cstdint>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Value of an occupied pixel in a BEV image.
inline constexpr std::uint8_t kOccupied = 255;
/// Largest accepted image side [px].
inline constexpr int kMaxBevSize = 16384;

/// Geometry of a BEV image: resolution, size and the sensor's pixel.
class BevGrid {
 public:
  /// Default grid: 2 cm/px, 2048×2048 px (±20.48 m), sensor at the centre.
  /// It is the pipeline's default BEV, and the only default grid size.
  BevGrid() : BevGrid(0.02, 2048, 2048) {}

  /// A grid of width_px × height_px at `resolution_m_per_px`, sensor at the
  /// image centre. Throws bevstruct::Error on a non-positive resolution or a
  /// size outside [1, 16384].
  BevGrid(double resolution_m_per_px, int width_px, int height_px)
      : BevGrid(resolution_m_per_px, width_px, height_px, width_px / 2, height_px / 2) {}

  /// As above with an explicit sensor pixel (may lie outside the image).
  BevGrid(double resolution_m_per_px, int width_px, int height_px, double sensor_col_px,
          double sensor_row_px)
      : res_(resolution_m_per_px), w_(width_px), h_(height_px), cu_(sensor_col_px), cv_(sensor_row_px) {
    BEVSTRUCT_CHECK(std::isfinite(res_) && res_ > 0.0,
                    "BevGrid resolution_m_per_px must be finite and > 0, got " << res_);
    BEVSTRUCT_CHECK(w_ >= 1 && w_ <= kMaxBevSize,
                    "BevGrid width_px must be in [1, " << kMaxBevSize << "], got " << w_);
    BEVSTRUCT_CHECK(h_ >= 1 && h_ <= kMaxBevSize,
                    "BevGrid height_px must be in [1, " << kMaxBevSize << "], got " << h_);
    BEVSTRUCT_CHECK(std::isfinite(cu_) && std::isfinite(cv_), "BevGrid sensor pixel must be finite");
  }

  /// The grid that covers a square of ±half_extent_m around the sensor.
  static BevGrid centered(double resolution_m_per_px, double half_extent_m) {
    check_positive(resolution_m_per_px, "resolution_m_per_px");
    check_positive(half_extent_m, "half_extent_m");
    const double side = 2.0 * std::ceil(half_extent_m / resolution_m_per_px);
    BEVSTRUCT_CHECK(side <= kMaxBevSize, "BevGrid of ±" << half_extent_m << " m at "
                                                       << resolution_m_per_px << " m/px needs " << side
                                                       << " px per side, over the limit " << kMaxBevSize);
    const int s = static_cast<int>(std::max(1.0, side));
    return BevGrid(resolution_m_per_px, s, s);
  }

  double resolution_m_per_px() const { return res_; }  ///< [m/px]
  int width_px() const { return w_; }                   ///< columns [px]
  int height_px() const { return h_; }                  ///< rows [px]
  double sensor_col_px() const { return cu_; }          ///< sensor column (pixel centre) [px]
  double sensor_row_px() const { return cv_; }          ///< sensor row (pixel centre) [px]

  /// Metres (sensor frame) → continuous pixel coordinates (u = col, v = row).
  template <class T>
  Vec2<T> metric_to_pixel(const Vec2<T>& p_m) const {
    return Vec2<T>(T(cu_ - double(p_m.y()) / res_), T(cv_ - double(p_m.x()) / res_));
  }
  /// Continuous pixel coordinates (u, v) → metres (sensor frame).
  template <class T>
  Vec2<T> pixel_to_metric(const Vec2<T>& uv) const {
    return Vec2<T>(T((cv_ - double(uv.y())) * res_), T((cu_ - double(uv.x())) * res_));
  }
  /// The pixel that contains metric point (x, y); may lie outside the image.
  inline void pixel_index(double x_m, double y_m, int& col, int& row) const {
    col = static_cast<int>(std::floor(cu_ - y_m / res_ + 0.5));
    row = static_cast<int>(std::floor(cv_ - x_m / res_ + 0.5));
  }
  /// True when (col, row) lies inside the image.
  bool contains(int col, int row) const { return col >= 0 && row >= 0 && col < w_ && row < h_; }

  /// A segment given in pixel coordinates → metres.
  template <class T>
  Segment2<T> pixel_to_metric(const Segment2<T>& s_px) const {
    return Segment2<T>(pixel_to_metric(s_px.p1), pixel_to_metric(s_px.p2));
  }
  /// A metric segment → pixel coordinates.
  template <class T>
  Segment2<T> metric_to_pixel(const Segment2<T>& s_m) const {
    return Segment2<T>(metric_to_pixel(s_m.p1), metric_to_pixel(s_m.p2));
  }

  /// Metric half extent along x covered above the sensor [m].
  double extent_forward_m() const { return (cv_ + 0.5) * res_; }

  bool operator==(const BevGrid& o) const {
    return res_ == o.res_ && w_ == o.w_ && h_ == o.h_ && cu_ == o.cu_ && cv_ == o.cv_;
  }

 private:
  double res_;
  int w_, h_;
  double cu_, cv_;
};

}  // namespace bevstruct
