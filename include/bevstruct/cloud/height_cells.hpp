#pragma once
/// @file Height cells: what the flatten stage records, per XY cell of its
/// fine grid, for the height stage (height/height_stage.hpp). Plain data: the
/// flatten stage writes them, the height stage reads them, and neither
/// includes the other.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/grid_key.hpp"

namespace bevstruct {

/// What the flatten stage collects for the height stage: height cells over
/// the band [z_min_m, max(z_max_m, z_top_m)] (sensor frame), with an
/// occlusion-aware visible top when occluder_gap_m > 0. The pipeline derives
/// it from its height config (HeightEvidenceConfig::cells()); off by default.
struct HeightCellsConfig {
  bool enabled = false;         ///< record height cells (costs a per-cell sort in flatten)
  double z_top_m = 1.6;         ///< top of the height band, sensor frame [m], > FlattenConfig::z_min_m
  double occluder_gap_m = 0.0;  ///< > 0: cap a cell's visible top where, in its azimuth, something at least
                                ///< this much nearer returned above the cell's top [m]; 0 = off
  void validate() const {
    if (!enabled) return;
    check_finite(z_top_m, "HeightCellsConfig.z_top_m");
    BEVSTRUCT_CHECK(std::isfinite(occluder_gap_m) && occluder_gap_m >= 0,
                    "HeightCellsConfig.occluder_gap_m must be finite and >= 0, got " << occluder_gap_m);
  }
};

/// One XY cell of the flatten grid with its height record (sensor frame).
struct HeightCell {
  std::uint64_t key = 0;  ///< packed (cx, cy), ordered by cx then cy (grid_cell_key)
  float top_m = 0.f;     ///< highest return in the cell within the height band [m]
  float visible_top_m = 0.f;  ///< min(z_top, r·tan φ_up) at the cell's first return, capped by nearer occluders
                              ///< when HeightCellsConfig::occluder_gap_m > 0 [m]
  std::uint32_t count = 0;    ///< returns in the cell within the height band
};

/// A read-only view of a frame's height cells: sorted by key, with an optional
/// column index (col_start[cx − x0] … col_start[cx − x0 + 1] are the cells of
/// column cx) that makes a lookup a short search within one column. An empty
/// col_start means "search all cells" (any sorted span converts to a view).
struct HeightCells {
  std::span<const HeightCell> cells;
  std::int32_t x0 = 0;
  std::span<const std::uint32_t> col_start;
  HeightCells() = default;
  HeightCells(std::span<const HeightCell> c) : cells(c) {}  // NOLINT: implicit on purpose
  HeightCells(const std::vector<HeightCell>& c) : cells(c) {}  // NOLINT
  HeightCells(std::span<const HeightCell> c, std::int32_t x, std::span<const std::uint32_t> cs)
      : cells(c), x0(x), col_start(cs) {}
  bool empty() const { return cells.empty(); }
  /// The cells of column cx, as [first, last) into `cells`.
  std::pair<std::size_t, std::size_t> column(std::int64_t cx) const {
    if (col_start.empty()) return {0, cells.size()};
    const std::int64_t i = cx - x0;
    if (i < 0 || i + 1 >= std::int64_t(col_start.size())) return {0, 0};
    return {col_start[std::size_t(i)], col_start[std::size_t(i + 1)]};
  }
};

}  // namespace bevstruct
