#pragma once
/// @file Completion of a finished map: walls added where the accumulated
/// static endpoints (map frame) show straight structure that no mapped wall
/// explains. An offline step: it sees every scan at once, which the per-frame
/// pipeline does not.
///
///  1. **Static** endpoints: StaticPoints (static_points.hpp, its own config).
///  2. **Unexplained**: those farther than tol_m from every mapped wall
///     (WallDistance, wall_distance.hpp). Fewer than 2: nothing is added.
///  3. **Raster**: a BevGrid of resolution_m centred on their bounding box
///     centre c, covering ±(largest |p − c| + 4 px); the pixel whose centre is
///     nearest each point, (⌊u + ½⌋, ⌊v + ½⌋) of its continuous pixel
///     coordinate (pixel centres are integers, bev_grid.hpp), is occupied.
///  4. **Lines**: HoughDetector once on that image, `hough` when set, else its
///     defaults with threshold = max(2, round(votes_m / resolution_m)) (votes_m
///     of occupied pixels along a line: 0.8 m is the frame detector's 40 votes
///     at 2 cm/px, 16 at 5 cm; round half to even). Lines shorter than
///     min_length_m are dropped; the rest are the candidates.
///  5. **Refine**: WallRefiner (wall_refine.hpp, `refine`, whose min_scans
///     defaults to 2 here) against the static endpoints and their scan ids;
///     only refitted pieces are kept (a line the refiner cannot refit has too
///     few points to be evidence of a wall).
/// The output is the added segments in candidate order (pieces of one line
/// from its p1 towards its p2); the map's own walls are not changed.
/// Cost: the static rule and the distances O(N log N), the raster O(N + px),
/// Hough on the occupied crop, the refiner O(N log N + points near lines).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <vector>

#include <opencv2/core.hpp>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/detect/hough.hpp"
#include "bevstruct/offline/static_points.hpp"
#include "bevstruct/offline/wall_distance.hpp"
#include "bevstruct/offline/wall_refine.hpp"

namespace bevstruct {

/// Parameters of MapCompleter.
struct MapCompleteConfig {
  double tol_m = 0.10;         ///< static endpoints farther than this from every wall are unexplained [m], > 0
  double resolution_m = 0.05;  ///< raster cell [m], in (0, 0.5]
  double min_length_m = 0.6;   ///< shorter Hough lines are dropped [m], > 0
  double votes_m = 0.8;        ///< Hough threshold as a length of occupied pixels [m], > 0 (unused with `hough`)
  StaticPointsConfig static_points{};        ///< the static rule
  WallRefineConfig refine = default_refine();  ///< the refinement of each line (min_scans 2)
  std::optional<HoughConfig> hough;          ///< the detector as given; unset: see hough_config()

  static WallRefineConfig default_refine() {
    WallRefineConfig r;
    r.min_scans = 2;
    return r;
  }
  /// `hough` when set, else HoughConfig{} with threshold max(2, round(votes_m / resolution_m)).
  HoughConfig hough_config() const {
    if (hough) return *hough;
    HoughConfig h;
    h.threshold = std::max(2, int(std::nearbyint(votes_m / resolution_m)));
    return h;
  }
  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(tol_m, "MapCompleteConfig.tol_m");
    check_positive(resolution_m, "MapCompleteConfig.resolution_m");
    BEVSTRUCT_CHECK(resolution_m <= 0.5, "MapCompleteConfig.resolution_m " << resolution_m
                                             << " m is too coarse for walls (at most 0.5 m)");
    check_positive(min_length_m, "MapCompleteConfig.min_length_m");
    check_positive(votes_m, "MapCompleteConfig.votes_m");
    BEVSTRUCT_CHECK(hough || votes_m / resolution_m <= 1e6, "MapCompleteConfig.votes_m " << votes_m << " m is over 1e6 px at "
                                                                 << resolution_m << " m/px");
    static_points.validate();
    refine.validate();
    if (hough) hough->validate();
  }
};

/// What MapCompleter found.
struct MapCompletion {
  std::vector<Segment2d> added;  ///< the added walls (map frame), see the file comment
  int candidates = 0;            ///< Hough lines of at least min_length_m
  int hough_threshold = 0;       ///< the detector's vote threshold
};

/// Completes a map (see the file comment). Reuses its buffers; one per thread.
class MapCompleter {
 public:
  explicit MapCompleter(const MapCompleteConfig& cfg = {})
      : cfg_((cfg.validate(), cfg)),
        static_(cfg.static_points),
        dist_(WallDistanceConfig{2.0 * cfg.tol_m}),
        refiner_(cfg.refine),
        hough_(cfg.hough_config()) {}
  const MapCompleteConfig& config() const { return cfg_; }

  /// `walls`: the map's walls; `points`, `scan_ids`: the accumulated endpoints
  /// and the scan of each (same length; ids must fit in int32). Throws
  /// bevstruct::Error on bad input, or when the unexplained points span over
  /// kMaxBevSize pixels.
  MapCompletion run(std::span<const Segment2d> walls, std::span<const Vec2d> points,
                    std::span<const std::int64_t> scan_ids) {
    MapCompletion out;
    out.hough_threshold = hough_.config().threshold;
    BEVSTRUCT_CHECK(scan_ids.size() == points.size(),
                    "MapCompleter: " << scan_ids.size() << " scan ids for " << points.size() << " points");
    for (std::size_t i = 0; i < scan_ids.size(); ++i)
      BEVSTRUCT_CHECK(scan_ids[i] >= std::numeric_limits<int>::min() && scan_ids[i] <= std::numeric_limits<int>::max(),
                      "MapCompleter: scan id " << i << " (" << scan_ids[i] << ") does not fit in int32");
    for (std::size_t i = 0; i < walls.size(); ++i)
      BEVSTRUCT_CHECK(walls[i].p1.allFinite() && walls[i].p2.allFinite(),
                      "MapCompleter: wall " << i << " has a non-finite end");
    if (points.empty()) return out;
    // 1-2. static endpoints, then those no wall explains
    const std::vector<std::uint8_t> st = static_.run(points, scan_ids);
    stat_.clear();
    stat_scan_.clear();
    for (std::size_t i = 0; i < points.size(); ++i)
      if (st[i]) {
        stat_.push_back(points[i]);
        stat_scan_.push_back(int(scan_ids[i]));
      }
    far_.clear();
    if (walls.empty()) {
      far_ = stat_;
    } else {
      dist_.set_walls(walls);
      for (const Vec2d& p : stat_)
        if (dist_.distance(p) > cfg_.tol_m) far_.push_back(p);
    }
    if (far_.size() < 2) return out;
    // 3. raster around the centre of their bounding box
    Vec2d lo = far_.front(), hi = far_.front();
    for (const Vec2d& p : far_) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const Vec2d c = 0.5 * (lo + hi);
    double half = 0;
    for (const Vec2d& p : far_) half = std::max(half, (p - c).cwiseAbs().maxCoeff());
    const double res = cfg_.resolution_m;
    half += 4 * res;
    BEVSTRUCT_CHECK(half / res <= kMaxBevSize / 2, "MapCompleter: the points span " << 2 * half << " m, over "
                                                                                  << kMaxBevSize << " px at " << res
                                                                                  << " m/px");
    const BevGrid grid = BevGrid::centered(res, half);
    image_.create(grid.height_px(), grid.width_px(), CV_8UC1);
    image_.setTo(0);
    for (const Vec2d& p : far_) {
      const Vec2d uv = grid.metric_to_pixel(Vec2d(p - c));
      const double u = std::floor(uv.x() + 0.5), v = std::floor(uv.y() + 0.5);
      if (u >= 0 && v >= 0 && u < grid.width_px() && v < grid.height_px()) image_.at<std::uint8_t>(int(v), int(u)) = kOccupied;
    }
    // 4. Hough lines of at least min_length_m, back in the map frame
    Frame f;
    f.bev = image_;
    f.grid = grid;
    const Detections det = hough_.run(f);
    lines_.clear();
    for (const auto& w : det.walls) {
      const Vec2d d = w.segment.p2 - w.segment.p1;
      if (std::hypot(d.x(), d.y()) >= cfg_.min_length_m) lines_.emplace_back(w.segment.p1 + c, w.segment.p2 + c);
    }
    out.candidates = int(lines_.size());
    if (lines_.empty()) return out;
    // 5. refined against the static endpoints; only refitted pieces count
    refiner_.set_points(stat_, stat_scan_);
    for (const RefinedWall& r : refiner_.run(lines_))
      if (r.refit) out.added.push_back(r.segment);
    return out;
  }

 private:
  MapCompleteConfig cfg_;
  StaticPoints static_;
  WallDistance dist_;  ///< max_m = 2·tol_m (any radius ≥ tol_m gives the same verdicts)
  WallRefiner refiner_;
  HoughDetector hough_;
  std::vector<Vec2d> stat_, far_;
  std::vector<int> stat_scan_;
  std::vector<Segment2d> lines_;
  cv::Mat image_;
};

/// One-shot form of MapCompleter::run.
inline MapCompletion complete_walls(std::span<const Segment2d> walls, std::span<const Vec2d> points,
                                    std::span<const std::int64_t> scan_ids, const MapCompleteConfig& cfg = {}) {
  MapCompleter m(cfg);
  return m.run(walls, points, scan_ids);
}

}  // namespace bevstruct
