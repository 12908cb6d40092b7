#pragma once
/// @file The static rule for accumulated laser endpoints (map frame): an
/// endpoint is static when the cell_m grid cell that holds it, or one of its
/// 8 neighbours, was hit by at least min_scans distinct scans whose indices
/// span at least min_span (max id − min id). A person walking by is in one
/// 3 × 3 block for a few consecutive scans only; a wall is hit by every scan
/// that sees it. The cell of a point is floor(x / cell_m), floor(y / cell_m).
///
/// Used by the offline steps (map_complete.hpp) and the floor-plan-free
/// measures (python/bevstruct/realdata.py). Defaults: 10 cm, 3 scans, span 2.
/// Cost: O(N log N) (a sort of the (cell, scan) pairs, then one binary search
/// per neighbour column of each occupied cell).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/grid_key.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Parameters of StaticPoints.
struct StaticPointsConfig {
  double cell_m = 0.10;  ///< grid cell [m], > 0
  int min_scans = 3;     ///< distinct scans the 3 × 3 block needs, ≥ 1
  int min_span = 2;      ///< ... whose ids span at least this, ≥ 0
  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(cell_m, "StaticPointsConfig.cell_m");
    BEVSTRUCT_CHECK(min_scans >= 1, "StaticPointsConfig.min_scans must be >= 1, got " << min_scans);
    BEVSTRUCT_CHECK(min_span >= 0, "StaticPointsConfig.min_span must be >= 0, got " << min_span);
  }
};

/// Marks the static points (see the file comment). Reuses its buffers between
/// calls; one per thread.
class StaticPoints {
 public:
  explicit StaticPoints(const StaticPointsConfig& cfg = {}) : cfg_(cfg) { cfg_.validate(); }
  const StaticPointsConfig& config() const { return cfg_; }

  /// One flag per point (1 = static), in the input order. `scan_ids[i]` is the
  /// scan of point i (any integers; only equality and differences count).
  /// Throws on a length mismatch, a non-finite point, or a point beyond 2^30
  /// cells of the origin.
  std::vector<std::uint8_t> run(std::span<const Vec2d> points, std::span<const std::int64_t> scan_ids) {
    BEVSTRUCT_CHECK(scan_ids.size() == points.size(),
                    "StaticPoints: " << scan_ids.size() << " scan ids for " << points.size() << " points");
    point_key_.clear();
    pairs_.clear();
    point_key_.reserve(points.size());
    pairs_.reserve(points.size());
    constexpr double kMaxCell = 1073741824.0;  // 2^30: room for the neighbours in int32
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Vec2d& p = points[i];
      BEVSTRUCT_CHECK(std::isfinite(p.x()) && std::isfinite(p.y()), "StaticPoints: point " << i << " is not finite");
      const double fx = std::floor(p.x() / cfg_.cell_m), fy = std::floor(p.y() / cfg_.cell_m);
      BEVSTRUCT_CHECK(std::abs(fx) < kMaxCell && std::abs(fy) < kMaxCell,
                      "StaticPoints: point " << i << " is beyond 2^30 cells (" << cfg_.cell_m << " m) of the origin");
      const std::uint64_t k = grid_cell_pack(std::int32_t(fx), std::int32_t(fy));
      point_key_.push_back(k);
      pairs_.push_back({k, scan_ids[i]});
    }
    std::sort(pairs_.begin(), pairs_.end());
    pairs_.erase(std::unique(pairs_.begin(), pairs_.end()), pairs_.end());
    // One verdict per occupied cell (the cells appear in key order in pairs_).
    cells_.clear();
    good_.clear();
    for (std::size_t a = 0; a < pairs_.size();) {
      const std::uint64_t k = pairs_[a].key;
      std::size_t b = a;
      while (b < pairs_.size() && pairs_[b].key == k) ++b;
      cells_.push_back(k);
      good_.push_back(block_is_static(k) ? 1 : 0);
      a = b;
    }
    std::vector<std::uint8_t> out(points.size(), 0);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const auto it = std::lower_bound(cells_.begin(), cells_.end(), point_key_[i]);
      out[i] = good_[std::size_t(it - cells_.begin())];
    }
    return out;
  }

 private:
  struct Pair {
    std::uint64_t key;
    std::int64_t scan;
    auto operator<=>(const Pair&) const = default;
  };
  static std::int32_t cx_of(std::uint64_t k) { return std::int32_t(std::uint32_t(k >> 32) ^ 0x80000000u); }
  static std::int32_t cy_of(std::uint64_t k) { return std::int32_t(std::uint32_t(k) ^ 0x80000000u); }

  /// Distinct scans of the 3 × 3 block around cell k: enough of them, spanning enough ids?
  bool block_is_static(std::uint64_t k) {
    const std::int32_t cx = cx_of(k), cy = cy_of(k);
    scans_.clear();
    for (int dx = -1; dx <= 1; ++dx) {
      // keys sort by cx, then cy: the column's three cells are one run of pairs_
      const std::uint64_t lo = grid_cell_pack(cx + dx, cy - 1), hi = grid_cell_pack(cx + dx, cy + 1);
      auto it = std::lower_bound(pairs_.begin(), pairs_.end(), Pair{lo, std::numeric_limits<std::int64_t>::min()});
      for (; it != pairs_.end() && it->key <= hi; ++it) scans_.push_back(it->scan);
    }
    std::sort(scans_.begin(), scans_.end());
    const auto n = std::unique(scans_.begin(), scans_.end()) - scans_.begin();
    if (n < cfg_.min_scans) return false;
    // hi ≥ lo, so the unsigned difference is exact even for ids near the int64 limits
    const std::uint64_t span = std::uint64_t(scans_[std::size_t(n - 1)]) - std::uint64_t(scans_.front());
    return span >= std::uint64_t(cfg_.min_span);
  }

  StaticPointsConfig cfg_;
  std::vector<std::uint64_t> point_key_, cells_;
  std::vector<Pair> pairs_;
  std::vector<std::uint8_t> good_;
  std::vector<std::int64_t> scans_;
};

/// One-shot form of StaticPoints::run.
inline std::vector<std::uint8_t> static_mask(std::span<const Vec2d> points, std::span<const std::int64_t> scan_ids,
                                             const StaticPointsConfig& cfg = {}) {
  StaticPoints s(cfg);
  return s.run(points, scan_ids);
}

}  // namespace bevstruct
