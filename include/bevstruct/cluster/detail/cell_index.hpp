#pragma once
/// @file A uniform 2D grid over (cell, id) entries, used by the DBSCAN index
/// policies. Cells are squares of side `cell_m`; an id may sit in several
/// cells (segments cover the cells of their inflated bounding box).
///
/// An optional number of layers stacks several such grids over the same box
/// (the segment index keeps one layer per orientation bin).
///
/// Layout: entries are sorted by the key k = (layer·nx + cx)·ny + cy, so the
/// cells cy0..cy1 of one column cx of one layer form one contiguous range. When the key
/// range is small (≤ 16·entries + 4096) the sort is a counting sort and a
/// dense `start_` table answers a range in O(1); otherwise the keys are sorted
/// with std::sort and a range is two binary searches. Either way one far
/// outlier never blows up memory (no dense table over a huge bounding box).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "bevstruct/core/error.hpp"

namespace bevstruct::detail {

class CellIndex {
 public:
  /// Half-open range [begin, end) into ids().
  struct Range {
    std::uint32_t begin = 0, end = 0;
  };

  /// Starts a build over the box [x0, x1] × [y0, y1] [m] with square cells of
  /// side `cell_m` (> 0) and `layers` (1..64) layers. Enlarges the cell when
  /// the box would need more than 2^26 cells per axis, so keys never overflow.
  void reset(double x0, double y0, double x1, double y1, double cell_m, int layers = 1) {
    BEVSTRUCT_ASSERT(cell_m > 0.0 && std::isfinite(cell_m));
    BEVSTRUCT_ASSERT(layers >= 1 && layers <= 64);
    const double span = std::max({x1 - x0, y1 - y0, 0.0});
    cell_m_ = std::max(cell_m, span / double(1 << 26));
    layers_ = layers;
    x0_ = x0;
    y0_ = y0;
    nx_ = std::int64_t(std::floor(std::max(x1 - x0, 0.0) / cell_m_)) + 1;
    ny_ = std::int64_t(std::floor(std::max(y1 - y0, 0.0) / cell_m_)) + 1;
    entries_.clear();
  }

  /// Cell column of x, clamped into the grid.
  std::int64_t cx(double x) const { return clamp_i(std::floor((x - x0_) / cell_m_), nx_); }
  /// Cell row of y, clamped into the grid.
  std::int64_t cy(double y) const { return clamp_i(std::floor((y - y0_) / cell_m_), ny_); }
  /// Cell side [m] actually used.
  double cell_m() const { return cell_m_; }

  /// Adds `id` to every cell of `layer` that the box [x0, x1] × [y0, y1] touches.
  void insert_box(std::uint32_t id, double x0, double y0, double x1, double y1, int layer = 0) {
    const std::int64_t a0 = cx(x0), a1 = cx(x1), b0 = cy(y0), b1 = cy(y1);
    for (std::int64_t a = a0; a <= a1; ++a)
      for (std::int64_t b = b0; b <= b1; ++b) entries_.emplace_back(key(layer, a, b), id);
  }
  /// Adds `id` to the one cell of point (x, y).
  void insert_point(std::uint32_t id, double x, double y, int layer = 0) {
    entries_.emplace_back(key(layer, cx(x), cy(y)), id);
  }

  /// Number of cells the box would touch (to size the grid before inserting).
  std::int64_t box_cells(double x0, double y0, double x1, double y1) const {
    return (cx(x1) - cx(x0) + 1) * (cy(y1) - cy(y0) + 1);
  }

  /// Sorts the entries into cells; call after the inserts, before ranges.
  void finalize() {
    const std::size_t m = entries_.size();
    BEVSTRUCT_CHECK(m < std::numeric_limits<std::uint32_t>::max(), "grid index: too many entries (" << m << ")");
    ids_.resize(m);
    const std::int64_t ncells = nx_ * ny_ * layers_;
    dense_ = ncells <= std::int64_t(16 * m + 4096);
    if (dense_) {
      start_.assign(std::size_t(ncells) + 1, 0);
      for (const auto& e : entries_) ++start_[std::size_t(e.first) + 1];
      for (std::size_t c = 0; c < std::size_t(ncells); ++c) start_[c + 1] += start_[c];
      fill_ = start_;
      for (const auto& e : entries_) ids_[fill_[std::size_t(e.first)]++] = e.second;
      keys_.clear();
    } else {
      std::sort(entries_.begin(), entries_.end());
      keys_.resize(m);
      for (std::size_t k = 0; k < m; ++k) {
        keys_[k] = entries_[k].first;
        ids_[k] = entries_[k].second;
      }
      start_.clear();
    }
  }

  /// The ids in cells (a, b0..b1) of column a of `layer`, as a range of ids().
  Range column_range(std::int64_t a, std::int64_t b0, std::int64_t b1, int layer = 0) const {
    const std::int64_t k0 = key(layer, a, b0), k1 = key(layer, a, b1);
    if (dense_) return {start_[std::size_t(k0)], start_[std::size_t(k1) + 1]};
    const auto lo = std::lower_bound(keys_.begin(), keys_.end(), k0);
    const auto hi = std::upper_bound(lo, keys_.end(), k1);
    return {std::uint32_t(lo - keys_.begin()), std::uint32_t(hi - keys_.begin())};
  }
  /// All ids, grouped by cell.
  const std::vector<std::uint32_t>& ids() const { return ids_; }

 private:
  std::int64_t key(int layer, std::int64_t a, std::int64_t b) const { return (layer * nx_ + a) * ny_ + b; }
  static std::int64_t clamp_i(double v, std::int64_t n) {
    if (!(v >= 0.0)) return 0;  // also NaN
    if (v >= double(n - 1)) return n - 1;
    return std::int64_t(v);
  }

  double x0_ = 0, y0_ = 0, cell_m_ = 1;
  std::int64_t nx_ = 1, ny_ = 1, layers_ = 1;
  bool dense_ = true;
  std::vector<std::pair<std::int64_t, std::uint32_t>> entries_;
  std::vector<std::int64_t> keys_;
  std::vector<std::uint32_t> ids_, start_, fill_;
};

}  // namespace bevstruct::detail
