#pragma once
/// @file Rasterisation of 2D points into a binary BEV image, and the crop to
/// the occupied bounds. Pixel conventions live in bev_grid.hpp.

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <span>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Configuration of the rasteriser.
struct RasterizeConfig {
  BevGrid grid{};              ///< image geometry (default BevGrid(): 2 cm/px, 2048²)
  int dilation_px = 0;         ///< radius of an optional square dilation [px], 0 = off, ≤ 32
  void validate() const {
    BEVSTRUCT_CHECK(dilation_px >= 0 && dilation_px <= 32,
                    "RasterizeConfig.dilation_px must be in [0, 32], got " << dilation_px);
  }
};

/// Statistics of one rasterisation.
struct RasterizeStats {
  std::size_t points_in = 0;        ///< points given
  std::size_t points_in_image = 0;  ///< points that fell inside the image
};

/// Stage: 2D points (sensor frame, metres) → binary CV_8U image (255 = occupied).
/// Reuses its output buffer across calls when `image` already has the right size.
class Rasterizer {
 public:
  Rasterizer() = default;
  explicit Rasterizer(const RasterizeConfig& cfg) : cfg_(cfg) { cfg_.validate(); }
  const RasterizeConfig& config() const { return cfg_; }

  /// Rasterises into `image` (re-allocated only if its size or type differ).
  /// Precondition: finite points (flatten() guarantees it; checked here too).
  template <class T>
  RasterizeStats run(std::span<const Vec2<T>> points_m, cv::Mat& image) {
    const BevGrid& g = cfg_.grid;
    image.create(g.height_px(), g.width_px(), CV_8UC1);
    image.setTo(0);
    RasterizeStats st;
    st.points_in = points_m.size();
    const double inv = 1.0 / g.resolution_m_per_px();
    const double cu = g.sensor_col_px() + 0.5, cv = g.sensor_row_px() + 0.5;
    const int W = g.width_px(), H = g.height_px();
    for (const auto& p : points_m) {
      const double fu = cu - double(p.y()) * inv;
      const double fv = cv - double(p.x()) * inv;
      BEVSTRUCT_CHECK(std::isfinite(fu) && std::isfinite(fv), "rasterize: points must be finite");
      if (fu < 0.0 || fv < 0.0 || fu >= double(W) || fv >= double(H)) continue;
      image.ptr<std::uint8_t>(int(fv))[int(fu)] = kOccupied;
      ++st.points_in_image;
    }
    if (cfg_.dilation_px > 0) {
      const int k = 2 * cfg_.dilation_px + 1;
      cv::dilate(image, image, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
    }
    return st;
  }

  /// Convenience overload that allocates the image.
  template <class T>
  cv::Mat operator()(std::span<const Vec2<T>> points_m) {
    cv::Mat img;
    run(points_m, img);
    return img;
  }

 private:
  RasterizeConfig cfg_{};
};

/// Calls f(u, v) for every non-zero pixel of a CV_8UC1 image, in row-major
/// order. A BEV is sparse (under 0.1 % of a 2048² garage frame is occupied),
/// so each row is read 32 bytes at a time and a zero block is skipped whole.
/// On those frames the bounds take a third of cv::boundingRect's time, and
/// the pixel list a tenth of cv::findNonZero's.
template <class F>
inline void for_each_occupied(const cv::Mat& image, F&& f) {
  BEVSTRUCT_CHECK(image.type() == CV_8UC1, "for_each_occupied: image must be CV_8UC1");
  constexpr int kBlock = 32;
  for (int v = 0; v < image.rows; ++v) {
    const std::uint8_t* row = image.ptr<std::uint8_t>(v);
    int u = 0;
    for (; u + kBlock <= image.cols; u += kBlock) {
      std::uint64_t w[4];
      std::memcpy(w, row + u, kBlock);
      if ((w[0] | w[1] | w[2] | w[3]) == 0) continue;
      for (int k = u; k < u + kBlock; ++k)
        if (row[k] != 0) f(k, v);
    }
    for (; u < image.cols; ++u)
      if (row[u] != 0) f(u, v);
  }
}

/// Bounding box of the occupied pixels, grown by `margin_px` and clipped to the
/// image. An empty image gives an empty rect (width = height = 0).
inline cv::Rect occupied_bounds(const cv::Mat& image, int margin_px = 0) {
  BEVSTRUCT_CHECK(image.type() == CV_8UC1, "occupied_bounds: image must be CV_8UC1");
  BEVSTRUCT_CHECK(margin_px >= 0, "occupied_bounds: margin_px must be >= 0, got " << margin_px);
  int u0 = image.cols, v0 = image.rows, u1 = -1, v1 = -1;
  for_each_occupied(image, [&](int u, int v) {
    u0 = std::min(u0, u), u1 = std::max(u1, u);
    v0 = std::min(v0, v), v1 = v;  // row-major: the last call has the largest v
  });
  if (u1 < 0) return cv::Rect();
  const cv::Rect grown(u0 - margin_px, v0 - margin_px, u1 - u0 + 1 + 2 * margin_px, v1 - v0 + 1 + 2 * margin_px);
  return grown & cv::Rect(0, 0, image.cols, image.rows);
}

}  // namespace bevstruct
