#pragma once
/// @file A uniform-grid index over segments, for "which segments can be within
/// `margin_m` of this point" queries. Used by the evaluation so that sampling
/// n points against m segments costs O(n·k) with k the local density, not O(n·m).
///
/// Invariant: if a point p lies within margin_m (in the ∞-norm, hence also in
/// the Euclidean norm) of segment i, then i is in query(p). The converse does
/// not hold: the query returns a superset, and callers test the exact gate.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct::detail {

template <class T>
class StaticSegmentGrid {
 public:
  /// Indexes `segs` (finite endpoints) so that query() finds every segment
  /// within `margin_m` ≥ 0 of a point. Reuses its buffers between builds.
  void build(std::span<const Segment2<T>> segs, T margin_m) {
    cell_start_.clear();
    items_.clear();
    nx_ = ny_ = 0;
    if (segs.empty()) return;
    T xmin = segs[0].p1.x(), xmax = xmin, ymin = segs[0].p1.y(), ymax = ymin;
    for (const auto& s : segs) {
      xmin = std::min({xmin, s.p1.x(), s.p2.x()});
      xmax = std::max({xmax, s.p1.x(), s.p2.x()});
      ymin = std::min({ymin, s.p1.y(), s.p2.y()});
      ymax = std::max({ymax, s.p1.y(), s.p2.y()});
    }
    x0_ = xmin - margin_m;
    y0_ = ymin - margin_m;
    const T wx = xmax - xmin + T(2) * margin_m, wy = ymax - ymin + T(2) * margin_m;
    // Cells of at least 2·margin (so one point touches few cells per segment)
    // and at most ~2^20 cells in all.
    cell_m_ = std::max({T(2) * margin_m, T(0.5), std::sqrt(wx * wy / T(1 << 20))});
    nx_ = std::max(1, int(std::ceil(wx / cell_m_)) + 1);
    ny_ = std::max(1, int(std::ceil(wy / cell_m_)) + 1);
    counts_.assign(std::size_t(nx_) * ny_, 0);
    // Two passes (count, then fill) give a compact CSR layout.
    for (int pass = 0; pass < 2; ++pass) {
      if (pass == 1) {
        cell_start_.assign(counts_.size() + 1, 0);
        for (std::size_t c = 0; c < counts_.size(); ++c) cell_start_[c + 1] = cell_start_[c] + counts_[c];
        items_.assign(cell_start_.back(), -1);
        std::fill(counts_.begin(), counts_.end(), 0);
      }
      for (std::size_t i = 0; i < segs.size(); ++i) {
        visit_cells(segs[i], margin_m, [&](std::size_t c) {
          if (pass == 0) {
            ++counts_[c];
          } else {
            items_[cell_start_[c] + counts_[c]++] = int(i);
          }
        });
      }
    }
  }

  /// Indices of the segments that may be within the margin of p (a superset).
  std::span<const int> query(const Vec2<T>& p) const {
    if (nx_ == 0) return {};
    const T fx = (p.x() - x0_) / cell_m_, fy = (p.y() - y0_) / cell_m_;
    if (!(fx >= T(0) && fy >= T(0)) || fx >= T(nx_) || fy >= T(ny_)) return {};
    const std::size_t c = std::size_t(int(fy)) * nx_ + std::size_t(int(fx));
    return {items_.data() + cell_start_[c], std::size_t(cell_start_[c + 1] - cell_start_[c])};
  }

 private:
  // Calls f(cell) once for every cell that holds a point within `m` (∞-norm)
  // of segment s: per cell column [cx0, cx1], the segment points with x in
  // [cx0 − m, cx1 + m] have y in an interval, which is dilated by m.
  template <class F>
  void visit_cells(const Segment2<T>& s, T m, F&& f) const {
    const T sx0 = std::min(s.p1.x(), s.p2.x()), sx1 = std::max(s.p1.x(), s.p2.x());
    const int ix0 = std::clamp(int((sx0 - m - x0_) / cell_m_), 0, nx_ - 1);
    const int ix1 = std::clamp(int((sx1 + m - x0_) / cell_m_), 0, nx_ - 1);
    const T dx = s.p2.x() - s.p1.x();
    for (int ix = ix0; ix <= ix1; ++ix) {
      const T cx0 = x0_ + T(ix) * cell_m_, cx1 = cx0 + cell_m_;
      const T xa = std::max(sx0, cx0 - m), xb = std::min(sx1, cx1 + m);
      T ya, yb;
      if (std::abs(dx) <= T(0) || xb < xa) {  // vertical segment (or rounding): whole y range
        ya = std::min(s.p1.y(), s.p2.y());
        yb = std::max(s.p1.y(), s.p2.y());
      } else {
        const T u0 = (xa - s.p1.x()) / dx, u1 = (xb - s.p1.x()) / dx;
        const T y_at0 = s.p1.y() + u0 * (s.p2.y() - s.p1.y());
        const T y_at1 = s.p1.y() + u1 * (s.p2.y() - s.p1.y());
        ya = std::min(y_at0, y_at1);
        yb = std::max(y_at0, y_at1);
      }
      const int iy0 = std::clamp(int((ya - m - y0_) / cell_m_), 0, ny_ - 1);
      const int iy1 = std::clamp(int((yb + m - y0_) / cell_m_), 0, ny_ - 1);
      for (int iy = iy0; iy <= iy1; ++iy) f(std::size_t(iy) * nx_ + std::size_t(ix));
    }
  }

  T x0_ = T(0), y0_ = T(0), cell_m_ = T(1);
  int nx_ = 0, ny_ = 0;
  std::vector<std::uint32_t> counts_;
  std::vector<std::uint32_t> cell_start_;
  std::vector<int> items_;
};

}  // namespace bevstruct::detail
