#pragma once
/// @file Exact distance of points to the nearest of a set of wall segments,
/// up to a radius: d(p) = min over walls of |p − closest point of the wall|
/// (point_segment_distance, geometry/segment.hpp; a zero-length wall is its
/// point), or +inf when no wall is within max_m.
///
/// The walls go into a uniform segment grid (map/detail/segment_grid.hpp)
/// whose cells are at least 2·max_m wide, so a point's candidates are the
/// walls stored in the few cells that meet the box p ± max_m: a wall within
/// max_m of p meets that box. Cost: O(M · cells per wall) to index, then per
/// point the walls of ≤ 9 cells, rather than O(N·M).

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/detail/segment_grid.hpp"

namespace bevstruct {

/// Parameters of WallDistance.
struct WallDistanceConfig {
  double max_m = 0.10;  ///< distances beyond this are +inf [m], > 0
  /// Throws bevstruct::Error naming the first bad field.
  void validate() const { check_positive(max_m, "WallDistanceConfig.max_m"); }
};

/// Nearest-wall distances (see the file comment). Reuses its buffers; one per thread.
class WallDistance {
 public:
  explicit WallDistance(const WallDistanceConfig& cfg = {}) : cfg_(cfg) { cfg_.validate(); }
  const WallDistanceConfig& config() const { return cfg_; }

  /// Indexes the walls. Throws on a non-finite end.
  void set_walls(std::span<const Segment2d> walls) {
    walls_.assign(walls.begin(), walls.end());
    double side = 0, far = 0;
    for (std::size_t i = 0; i < walls_.size(); ++i) {
      const Segment2d& w = walls_[i];
      BEVSTRUCT_CHECK(w.p1.allFinite() && w.p2.allFinite(), "WallDistance: wall " << i << " has a non-finite end");
      side = std::max(side, (w.p1 - w.p2).cwiseAbs().maxCoeff());
      far = std::max({far, w.p1.cwiseAbs().maxCoeff(), w.p2.cwiseAbs().maxCoeff()});
    }
    // Cells of ≥ 2·max_m (a query meets ≤ 3 × 3 of them); at most 256 cells
    // along a wall's longer side; every wall end within 2^28 cells of the
    // origin (the grid clamps its cell indices at 2^30).
    const double cell = std::max({2.0 * cfg_.max_m, side / 256.0, far / 268435456.0});
    grid_.reset(cell);
    for (std::size_t i = 0; i < walls_.size(); ++i) grid_.set(int(i), walls_[i]);
  }
  std::size_t num_walls() const { return walls_.size(); }

  /// Distance of p to the nearest indexed wall, +inf beyond max_m (or without
  /// walls). Throws on a non-finite point.
  double distance(const Vec2d& p) {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    BEVSTRUCT_CHECK(p.allFinite(), "WallDistance: point (" << p.x() << ", " << p.y() << ") is not finite");
    if (walls_.empty()) return kInf;
    cand_.clear();
    const Vec2d r = Vec2d::Constant(cfg_.max_m);
    grid_.query(p - r, p + r, cand_);
    double best = kInf;
    for (int k : cand_) best = std::min(best, point_segment_distance(p, walls_[std::size_t(k)]));
    return best <= cfg_.max_m ? best : kInf;
  }

  /// distance() of every point, in order. Throws on a non-finite point.
  std::vector<double> run(std::span<const Vec2d> points) {
    std::vector<double> out(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      BEVSTRUCT_CHECK(points[i].allFinite(), "WallDistance: point " << i << " is not finite");
      out[i] = distance(points[i]);
    }
    return out;
  }

 private:
  WallDistanceConfig cfg_;
  std::vector<Segment2d> walls_;
  detail::SegmentGrid grid_;
  std::vector<int> cand_;
};

/// One-shot form: the distance of each point to the nearest wall, +inf beyond max_m.
inline std::vector<double> distance_to_walls(std::span<const Vec2d> points, std::span<const Segment2d> walls,
                                             double max_m) {
  WallDistance d(WallDistanceConfig{max_m});
  d.set_walls(walls);
  return d.run(points);
}

}  // namespace bevstruct
