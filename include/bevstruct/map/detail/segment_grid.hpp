#pragma once
/// @file A uniform hash grid over segments, maintained incrementally: the
/// spatial index of global fusion. A segment is stored in every cell whose
/// centre lies within half a cell diagonal of it (so every cell it crosses).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct::detail {

class SegmentGrid {
 public:
  /// Empties the grid and sets the cell size [m] (> 0).
  void reset(double cell_m) {
    BEVSTRUCT_CHECK(std::isfinite(cell_m) && cell_m > 0, "SegmentGrid: cell size must be > 0, got " << cell_m);
    cell_m_ = cell_m;
    cells_.clear();
    slot_cells_.clear();
    stamp_.clear();
    tick_ = 0;
  }
  double cell_m() const { return cell_m_; }

  /// Inserts (or moves) slot `s` to cover segment `seg`.
  void set(int s, const Segment2d& seg) {
    erase(s);
    if (std::size_t(s) >= slot_cells_.size()) {
      slot_cells_.resize(s + 1);
      stamp_.resize(s + 1, 0);
    }
    auto& mine = slot_cells_[s];
    const double half_diag = 0.5 * std::sqrt(2.0) * cell_m_ + 1e-9;
    const int x0 = cell(std::min(seg.p1.x(), seg.p2.x())), x1 = cell(std::max(seg.p1.x(), seg.p2.x()));
    const int y0 = cell(std::min(seg.p1.y(), seg.p2.y())), y1 = cell(std::max(seg.p1.y(), seg.p2.y()));
    for (int cx = x0; cx <= x1; ++cx)
      for (int cy = y0; cy <= y1; ++cy) {
        const Vec2d c((cx + 0.5) * cell_m_, (cy + 0.5) * cell_m_);
        if (point_segment_distance(c, seg) > half_diag) continue;
        const std::int64_t k = key(cx, cy);
        cells_[k].push_back(s);
        mine.push_back(k);
      }
  }

  /// Removes slot `s` (no-op when absent).
  void erase(int s) {
    if (std::size_t(s) >= slot_cells_.size()) return;
    for (std::int64_t k : slot_cells_[s]) {
      auto it = cells_.find(k);
      if (it == cells_.end()) continue;
      auto& v = it->second;
      for (std::size_t i = 0; i < v.size(); ++i)
        if (v[i] == s) {
          v[i] = v.back();
          v.pop_back();
          break;
        }
    }
    slot_cells_[s].clear();
  }

  /// Appends to `out` every slot stored in a cell that meets the box
  /// [lo, hi] (each slot once). Superset of the segments meeting the box.
  void query(const Vec2d& lo, const Vec2d& hi, std::vector<int>& out) {
    if (++tick_ == 0) {  // wrap-around: clear the stamps
      std::fill(stamp_.begin(), stamp_.end(), 0u);
      tick_ = 1;
    }
    const int x0 = cell(lo.x()), x1 = cell(hi.x()), y0 = cell(lo.y()), y1 = cell(hi.y());
    for (int cx = x0; cx <= x1; ++cx)
      for (int cy = y0; cy <= y1; ++cy) {
        auto it = cells_.find(key(cx, cy));
        if (it == cells_.end()) continue;
        for (int s : it->second)
          if (stamp_[s] != tick_) {
            stamp_[s] = tick_;
            out.push_back(s);
          }
      }
  }

  /// Slots near segment `seg` inflated by `margin_m`.
  void query_segment(const Segment2d& seg, double margin_m, std::vector<int>& out) {
    const Vec2d lo = seg.p1.cwiseMin(seg.p2) - Vec2d::Constant(margin_m);
    const Vec2d hi = seg.p1.cwiseMax(seg.p2) + Vec2d::Constant(margin_m);
    query(lo, hi, out);
  }

 private:
  // Clamped before the cast (out-of-range float → int is UB); ±2^30 leaves
  // room for the loops' ++cx. Far coordinates share the edge cells.
  int cell(double v) const { return static_cast<int>(std::clamp(std::floor(v / cell_m_), -1073741824.0, 1073741823.0)); }
  static std::int64_t key(int cx, int cy) {
    return (std::int64_t(cx) << 32) ^ (std::int64_t(std::uint32_t(cy)));
  }
  double cell_m_ = 2.0;
  std::unordered_map<std::int64_t, std::vector<int>> cells_;
  std::vector<std::vector<std::int64_t>> slot_cells_;
  std::vector<std::uint32_t> stamp_;
  std::uint32_t tick_ = 0;
};

}  // namespace bevstruct::detail
