#pragma once
/// @file The column filter: withholds the columns that are not columns.
///
/// Two tests, in this order:
///  - **on a wall**: a column whose centre lies within on_wall_fraction of its
///    radius of a mapped wall segment is a piece of that wall (its end, a
///    door's jamb, a bump on its face) → StructuralMap::on_wall_column_ids;
///  - **seen through**: a column whose core the sensor saw as free space (a
///    person who stood still and then walked on, a cart that was moved) →
///    StructuralMap::seen_through_ids.
///
/// The free-space grid (map/free_space.hpp) never marks the inside of a solid
/// object free: each ray's free stretch ends half a cell short of its return.
/// A column the tracker confirmed while something stood there, whose core was
/// later crossed by rays (and holds no return since), was not structure.
/// From far, a real column whose returns the flatten stage dropped in one
/// frame (the reach-top test at range) leaves a bearing gap that the free
/// polygon bridges, claiming its core too; such a column keeps returns on its
/// face from the nearer frames, so a column whose face ring still holds an
/// occupied cell is kept.

#include <algorithm>
#include <cmath>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/map/detail/segment_grid.hpp"
#include "bevstruct/map/evidence.hpp"
#include "bevstruct/map/structural_map.hpp"

namespace bevstruct {

/// Parameters of the column filter.
struct ColumnFilterConfig {
  bool enabled = true;             ///< false = keep every column
  double on_wall_fraction = 0.5;   ///< withheld when its centre is this share of its radius or less from a wall; 0 = off
  bool seen_through = true;        ///< the seen-through test (needs the free-space grid)
  double core_fraction = 0.5;      ///< the core: the cells within this share of the radius of the centre (at least the centre's cell)
  double min_free_fraction = 0.5;  ///< a column is withheld when at least this share of its core's cells was seen free
  double face_margin_m = 0.10;     ///< the face ring: cells from the core out to radius + this [m]; one occupied cell keeps the column
  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(on_wall_fraction) && on_wall_fraction >= 0 && on_wall_fraction <= 2,
                    "ColumnFilterConfig.on_wall_fraction must be in [0, 2], got " << on_wall_fraction);
    BEVSTRUCT_CHECK(std::isfinite(core_fraction) && core_fraction >= 0 && core_fraction <= 1,
                    "ColumnFilterConfig.core_fraction must be in [0, 1], got " << core_fraction);
    BEVSTRUCT_CHECK(std::isfinite(min_free_fraction) && min_free_fraction > 0 && min_free_fraction <= 1,
                    "ColumnFilterConfig.min_free_fraction must be in (0, 1], got " << min_free_fraction);
    BEVSTRUCT_CHECK(std::isfinite(face_margin_m) && face_margin_m >= 0 && face_margin_m <= 1,
                    "ColumnFilterConfig.face_margin_m must be in [0, 1] m, got " << face_margin_m);
  }
};

/// The column filter stage: `{Config, run(map, evidence) → map}`.
class ColumnFilter {
 public:
  using Config = ColumnFilterConfig;
  ColumnFilter() = default;
  /// Validates and keeps the config.
  explicit ColumnFilter(const ColumnFilterConfig& cfg) : cfg_((cfg.validate(), cfg)) {}
  const ColumnFilterConfig& config() const { return cfg_; }

  /// The share of the cells of a column's core that `free` saw free (see
  /// FreeSpaceGrid::seen_free): cells whose centre lies within
  /// core_fraction · radius of the column's centre, or the centre's cell alone.
  double free_fraction(const MapColumn& c, const FreeSpaceGrid& free) const {
    int n = 0, f = 0;
    for_each_cell(c, free.config().cell_m, -1.0, cfg_.core_fraction * radius(c), [&](const Vec2d& q) {
      ++n;
      f += free.seen_free(q) ? 1 : 0;
      return false;
    });
    return n > 0 ? double(f) / double(n) : 0.0;
  }

  /// Whether a cell of the column's face ring (centre distance above the
  /// core's radius, at most radius + face_margin_m) is occupied in `free`.
  bool face_occupied(const MapColumn& c, const FreeSpaceGrid& free) const {
    const double r = radius(c);
    return for_each_cell(c, free.config().cell_m, cfg_.core_fraction * r, r + cfg_.face_margin_m,
                         [&](const Vec2d& q) { return free.occupied(q); });
  }

  /// Moves the columns of `m` on one of its walls to m.on_wall_column_ids,
  /// then those whose core was seen free and whose face ring holds no
  /// occupied cell to m.seen_through_ids (both sorted). Without a free-space
  /// grid in `ev` the seen-through test withholds nothing. Cost: the walls
  /// go into a SegmentGrid once; each column queries its neighbourhood.
  StructuralMap run(StructuralMap m, const MapEvidence& ev = {}) {
    if (!cfg_.enabled) return m;
    const FreeSpaceGrid* free = cfg_.seen_through && ev.free_space != nullptr && ev.free_space->tiles() > 0 ? ev.free_space : nullptr;
    const bool walls = cfg_.on_wall_fraction > 0 && !m.columns.empty() && !m.walls.empty();
    if (walls) {
      grid_.reset(kIndexCellM);
      for (std::size_t i = 0; i < m.walls.size(); ++i)
        if (m.walls[i].segment.is_finite()) grid_.set(int(i), m.walls[i].segment);
    }
    std::size_t k = 0;
    for (std::size_t i = 0; i < m.columns.size(); ++i) {
      const MapColumn& c = m.columns[i];
      if (walls && on_wall(c, m.walls)) {
        m.on_wall_column_ids.push_back(c.id);
      } else if (free && free_fraction(c, *free) >= cfg_.min_free_fraction && !face_occupied(c, *free)) {
        m.seen_through_ids.push_back(c.id);
      } else {
        if (k != i) m.columns[k] = std::move(m.columns[i]);
        ++k;
      }
    }
    m.columns.resize(k);
    std::sort(m.on_wall_column_ids.begin(), m.on_wall_column_ids.end());
    std::sort(m.seen_through_ids.begin(), m.seen_through_ids.end());
    return m;
  }

 private:
  static constexpr double kIndexCellM = 2.0;  // the wall index's cell [m]

  static double radius(const MapColumn& c) { return std::isfinite(c.radius_m) ? std::max(0.0, c.radius_m) : 0.0; }

  // Whether the column's centre lies within on_wall_fraction · radius of one of `walls` (indexed in grid_).
  bool on_wall(const MapColumn& c, const std::vector<MapWall>& walls) {
    const double tol = cfg_.on_wall_fraction * radius(c);
    if (!(tol > 0) || !c.center_m.allFinite()) return false;
    near_.clear();
    grid_.query(c.center_m - Vec2d::Constant(tol), c.center_m + Vec2d::Constant(tol), near_);
    for (int w : near_)
      if (point_segment_distance(c.center_m, walls[std::size_t(w)].segment) <= tol) return true;
    return false;
  }

  // Calls f(q) on the centres q of the grid cells (of side `cell`) whose distance d from the column's
  // centre has r_lo < d ≤ r_hi, and on the centre's own cell when r_lo < 0; true as soon as f is.
  template <class F>
  static bool for_each_cell(const MapColumn& c, double cell, double r_lo, double r_hi, F&& f) {
    const Vec2d& o = c.center_m;
    if (!o.allFinite()) return false;
    const int k = int(std::ceil(std::max(0.0, r_hi) / cell));
    const Vec2d base((std::floor(o.x() / cell) + 0.5) * cell, (std::floor(o.y() / cell) + 0.5) * cell);
    const double lo2 = r_lo < 0 ? -1.0 : r_lo * r_lo, hi2 = r_hi * r_hi;
    for (int j = -k; j <= k; ++j)
      for (int i = -k; i <= k; ++i) {
        const Vec2d q = base + Vec2d(i * cell, j * cell);
        const double d2 = (q - o).squaredNorm();
        const bool own = i == 0 && j == 0 && r_lo < 0;
        if (!own && (d2 <= lo2 || d2 > hi2)) continue;
        if (f(q)) return true;
      }
    return false;
  }

  ColumnFilterConfig cfg_{};
  detail::SegmentGrid grid_;  // the walls of the map being filtered (reused)
  std::vector<int> near_;     // a query's walls (reused)
};

}  // namespace bevstruct
