#pragma once
/// @file Shared steps of the image detectors (Hough, LSD): frame checks, the
/// occupied crop, and turning merged walls into WallDetections (with the
/// optional pixel refinement). Internal (namespace detail).

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <vector>

#include "bevstruct/bev/rasterize.hpp"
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

}  // namespace bevstruct::detail
