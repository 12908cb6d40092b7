#pragma once
/// @file Shared steps of the image detectors (Hough, LSD): frame checks, the
/// occupied crop, and turning merged walls into WallDetections (with the
/// optional pixel refinement). Internal (namespace detail).

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/detect/detail/column_box.hpp"
#include "bevstruct/detect/detail/pixel_refine.hpp"
#include "bevstruct/detect/detections.hpp"
#include "bevstruct/detect/envelope_merge.hpp"

namespace bevstruct::detail {

/// Checks the image of a frame: empty is fine (returns false = nothing to do);
/// otherwise CV_8UC1 of the grid's size.
inline bool check_bev(const Frame& f, const char* who) {
  if (f.bev.empty()) return false;
  BEVSTRUCT_CHECK(f.bev.type() == CV_8UC1, who << ": frame.bev must be CV_8UC1, got type " << f.bev.type());
  BEVSTRUCT_CHECK(f.bev.cols == f.grid.width_px() && f.bev.rows == f.grid.height_px(),
                  who << ": frame.bev is " << f.bev.cols << "x" << f.bev.rows << " px but frame.grid is "
                      << f.grid.width_px() << "x" << f.grid.height_px());
  return true;
}

/// Throws when a minimum length in metres exceeds the image's larger side.
inline void check_min_length(double min_length_m, const char* field, const Frame& f) {
  const double px = min_length_m / f.grid.resolution_m_per_px();
  const int side = std::max(f.grid.width_px(), f.grid.height_px());
  BEVSTRUCT_CHECK(px <= double(side), field << " (" << min_length_m << " m = " << px
                                            << " px) exceeds the image size (" << f.grid.width_px() << "x"
                                            << f.grid.height_px() << " px)");
}

/// Merged walls → detections: optional refinement on the band pixels, then
/// the length filter. Score = fill ratio when refined, else longest member /
/// merged length (both in [0, 1]).
inline void emit_walls(const std::vector<MergedWall>& merged, const Frame& f, bool refine, double max_thickness_m,
                       double min_wall_length_m, std::vector<std::uint8_t>& bins, Detections& out) {
  const double res = f.grid.resolution_m_per_px();
  for (const MergedWall& w : merged) {
    WallDetection d;
    d.segment = w.segment;
    d.thickness_m = w.thickness_m;
    d.support = w.members;
    d.score = std::clamp(w.member_length_m / std::max(1e-12, double(w.members) * w.segment.length()), 0.0, 1.0);
    if (refine) {
      const double th = std::isfinite(w.thickness_m) ? w.thickness_m : max_thickness_m;
      const double half_px = std::min(0.5 * max_thickness_m / res, 0.5 * th / res + 1.5);
      const auto r = refine_on_pixels(f.bev, f.grid.metric_to_pixel(w.segment), half_px, 2.0, bins);
      if (r.ok) {
        d.segment = f.grid.pixel_to_metric(r.segment_px);
        d.score = r.fill;
      }
    }
    if (d.segment.length() >= min_wall_length_m) out.walls.push_back(d);
  }
}

/// Parameters of the compact-blob column step of the image detectors.
struct ImageColumnConfig {
  bool enabled = true;             ///< emit small compact occupied blobs as columns
  double max_radius_m = 0.40;      ///< a blob whose larger side is ≤ 2·max_radius_m is a column [m], > 0
  int min_pixels = 25;             ///< fewer occupied pixels = noise or clutter, not a column, ≥ 1 (25 px =
                                   ///< 0.5 m of 1-px arc at 2 cm/px; 8 kept 3–10× more false columns)
  /// Throws bevstruct::Error naming the first bad field (prefix = owner's name).
  void validate(const char* owner) const {
    BEVSTRUCT_CHECK(std::isfinite(max_radius_m) && max_radius_m > 0,
                    owner << ".columns.max_radius_m must be > 0, got " << max_radius_m);
    BEVSTRUCT_CHECK(min_pixels >= 1, owner << ".columns.min_pixels must be >= 1, got " << min_pixels);
  }
};

/// Buffers of find_columns (kept by the detector, reused every frame).
struct ColumnBuffers {
  std::vector<cv::Point> px;         ///< occupied pixels of the crop, row-major
  std::vector<int> row_begin;        ///< index in px of each crop row's first pixel (rows + 1)
  std::vector<int> parent;           ///< union-find forest over px
  std::vector<int> comp;             ///< per root: its component's index, −1 before it is seen
  std::vector<cv::Vec4i> comp_box;   ///< per component: min u, min v, max u, max v of its pixels
  std::vector<cv::Rect> boxes_px;    ///< full-image pixel boxes of the emitted columns
};

/// Columns from the occupied crop `roi` (at `crop` in the full image): the
/// 8-connected components of the image dilated by one pixel (which joins the
/// dots of a sparsely sampled far column) whose box, less that pixel, fits in
/// 2·max_radius_m; centre and radius from column_from_box (column_box.hpp).
/// Score = occupied pixels / (2 · box perimeter), clamped to [0, 1].
///
/// The BEV is sparse, so the components are found on its pixel list, not on
/// a labelled image: two occupied pixels fall in one component of the dilated
/// image exactly when they are at most 3 px apart in both u and v (their 3×3
/// squares then touch or overlap), so a union-find over the pixels within
/// that window gives the same components. Labelling the dilated crop with
/// connectedComponentsWithStats took 7-9 ms a garage frame (2048² at 2 cm,
/// one thread), mostly the background's statistics; this takes 0.7-1.2 ms.
/// Components, and so the columns, come in the row-major order of their
/// first pixel.
inline void find_columns(const cv::Mat& roi, const cv::Rect& crop, const BevGrid& grid, const ImageColumnConfig& cfg,
                         ColumnBuffers& buf, Detections& out) {
  buf.boxes_px.clear();
  if (!cfg.enabled || roi.empty()) return;
  buf.px.clear();
  for_each_occupied(roi, [&](int u, int v) { buf.px.emplace_back(u, v); });
  const int n = int(buf.px.size());
  buf.row_begin.assign(std::size_t(roi.rows) + 1, 0);
  for (const cv::Point& p : buf.px) ++buf.row_begin[std::size_t(p.y) + 1];
  for (int v = 0; v < roi.rows; ++v) buf.row_begin[std::size_t(v) + 1] += buf.row_begin[std::size_t(v)];
  buf.parent.resize(std::size_t(n));
  for (int i = 0; i < n; ++i) buf.parent[std::size_t(i)] = i;
  auto find = [&](int i) {
    while (buf.parent[std::size_t(i)] != i) {
      buf.parent[std::size_t(i)] = buf.parent[std::size_t(buf.parent[std::size_t(i)])];  // path halving
      i = buf.parent[std::size_t(i)];
    }
    return i;
  };
  constexpr int kReach = 3;  // the dilation's 1 px on each side, plus 8-adjacency
  for (int i = 0; i < n; ++i) {
    const cv::Point p = buf.px[std::size_t(i)];
    for (int v = std::max(0, p.y - kReach); v <= p.y; ++v) {
      const auto first = buf.px.begin() + buf.row_begin[std::size_t(v)];
      const auto last = v == p.y ? buf.px.begin() + i : buf.px.begin() + buf.row_begin[std::size_t(v) + 1];
      auto it = std::lower_bound(first, last, p.x - kReach, [](const cv::Point& q, int u) { return q.x < u; });
      for (; it != last && it->x <= p.x + kReach; ++it) {
        const int a = find(i), b = find(int(it - buf.px.begin()));
        if (a != b) buf.parent[std::size_t(std::max(a, b))] = std::min(a, b);  // the root is the first pixel
      }
    }
  }
  buf.comp.assign(std::size_t(n), -1);
  buf.comp_box.clear();
  for (int i = 0; i < n; ++i) {
    const int r = find(i);
    const cv::Point p = buf.px[std::size_t(i)];
    int& c = buf.comp[std::size_t(r)];
    if (c < 0) {
      c = int(buf.comp_box.size());
      buf.comp_box.emplace_back(p.x, p.y, p.x, p.y);
      continue;
    }
    cv::Vec4i& b = buf.comp_box[std::size_t(c)];
    b[0] = std::min(b[0], p.x), b[1] = std::min(b[1], p.y), b[2] = std::max(b[2], p.x), b[3] = std::max(b[3], p.y);
  }
  const double res = grid.resolution_m_per_px();
  const double max_side_px = 2.0 * cfg.max_radius_m / res;
  for (const cv::Vec4i& pb : buf.comp_box) {
    // The dilated component's box (clipped to the crop), less the dilation's pixel.
    const int du0 = std::max(0, pb[0] - 1), dv0 = std::max(0, pb[1] - 1);
    const int du1 = std::min(roi.cols - 1, pb[2] + 1), dv1 = std::min(roi.rows - 1, pb[3] + 1);
    const int x = du0 + 1, y = dv0 + 1;
    const int w = std::max(1, du1 - du0 + 1 - 2);
    const int h = std::max(1, dv1 - dv0 + 1 - 2);
    if (double(std::max(w, h)) > max_side_px) continue;
    const cv::Rect box(x + crop.x, y + crop.y, w, h);
    const int occupied = cv::countNonZero(roi(cv::Rect(x, y, w, h) & cv::Rect(0, 0, roi.cols, roi.rows)));
    if (occupied < cfg.min_pixels) continue;
    // Box corners in metres (pixel edges), then the view-ray correction.
    const Vec2d a = grid.pixel_to_metric(Vec2d(box.x - 0.5, box.y - 0.5));
    const Vec2d b = grid.pixel_to_metric(Vec2d(box.x + box.width - 0.5, box.y + box.height - 0.5));
    const ColumnBox cb = column_from_box(a.cwiseMin(b), a.cwiseMax(b), 0.5 * res);
    ColumnDetection c;
    c.center_m = cb.center_m;
    c.radius_m = cb.radius_m;
    c.score = std::clamp(double(occupied) / (2.0 * double(box.width + box.height)), 0.0, 1.0);
    out.columns.push_back(c);
    buf.boxes_px.push_back(box);
  }
}

/// Drops the walls whose both ends lie in one column's box (grown by 2 px):
/// the short faces of a column are not walls.
inline void drop_walls_in_columns(const BevGrid& grid, const std::vector<cv::Rect>& boxes_px, Detections& out) {
  if (boxes_px.empty()) return;
  auto inside = [&](const Vec2d& p, const cv::Rect& r) {
    return p.x() >= r.x - 2.5 && p.x() <= r.x + r.width + 1.5 && p.y() >= r.y - 2.5 && p.y() <= r.y + r.height + 1.5;
  };
  std::erase_if(out.walls, [&](const WallDetection& w) {
    const Segment2d s = grid.metric_to_pixel(w.segment);
    for (const cv::Rect& r : boxes_px)
      if (inside(s.p1, r) && inside(s.p2, r)) return true;
    return false;
  });
}

}  // namespace bevstruct::detail
