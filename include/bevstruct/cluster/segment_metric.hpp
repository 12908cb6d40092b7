#pragma once
/// @file The local-fusion segment metric (a DBSCAN metric functor) and an
/// exact grid index for it.
///
/// For segments i and j (undirected, non-degenerate):
///
///   D_ij = max(Δd/τd, Δθ/τθ, Δo/τo)
///
///  - Δd: the minimum of the four distances from the endpoints of one segment
///    to the infinite line of the other, min(|n_j·(p_i,k − p_j,1)|, |n_i·(p_j,k − p_i,1)|);
///  - Δθ = min(|θi − θj|, π − |θi − θj|) with θ ∈ [0, π) the undirected
///    orientation of each line, so Δθ ∈ [0, π/2];
///  - Δo: the gap between the two segments' intervals projected on the common
///    direction u = normalise(t_i + s·t_j), s = sign(t_i·t_j) (the bisector of
///    the two aligned directions), and 0 when they overlap.
///
/// Neighbours are those with D ≤ eps; local fusion uses eps = 1, i.e.
/// Δd ≤ τd and Δθ ≤ τθ and Δo ≤ τo. D is symmetric bit for bit (every step
/// is commutative or an exact negation when i and j swap) and D(i, i) = 0.
///
/// Note Δd uses *infinite* lines: a long segment at a small angle whose far
/// endpoint touches the other's line counts as close even where it is laterally
/// far away. The index below accounts for that, so it stays exact.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "bevstruct/cluster/dbscan.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// A segment with the quantities the metric needs precomputed once.
/// Invariants: length_m > 0, |t| = 1, n = (−t.y, t.x), theta_rad ∈ [0, π).
template <class T>
struct PreparedSegment {
  Vec2<T> p1 = Vec2<T>::Zero();  ///< first endpoint [m]
  Vec2<T> p2 = Vec2<T>::Zero();  ///< second endpoint [m]
  Vec2<T> t = Vec2<T>::UnitX();  ///< unit direction p1 → p2
  Vec2<T> n = Vec2<T>::UnitY();  ///< unit normal, t rotated by +90°
  T theta_rad = T(0);            ///< undirected orientation [rad], [0, π)
  T length_m = T(0);             ///< |p2 − p1| [m], > 0

  /// Prepares `seg`; throws bevstruct::Error when it is not finite or has
  /// zero length (its line is undefined).
  static PreparedSegment from(const Segment2<T>& seg) {
    BEVSTRUCT_CHECK(seg.is_finite(), "segment endpoints must be finite");
    PreparedSegment s;
    s.p1 = seg.p1;
    s.p2 = seg.p2;
    const Vec2<T> d = seg.p2 - seg.p1;
    s.length_m = d.norm();
    BEVSTRUCT_CHECK(s.length_m > T(0), "degenerate segment: both endpoints are equal");
    s.t = d / s.length_m;
    s.n = Vec2<T>(-s.t.y(), s.t.x());
    s.theta_rad = wrap_to_half_turn(std::atan2(d.y(), d.x()));
    return s;
  }
  /// Back to endpoint form.
  Segment2<T> segment() const { return Segment2<T>(p1, p2); }
};

/// The segment metric D_ij (see the file comment) as a DBSCAN metric functor.
template <class T>
struct SegmentMetric {
  T tau_d_m = T(0.10);                    ///< normaliser of Δd [m], > 0
  T tau_theta_rad = deg2rad(T(10));       ///< normaliser of Δθ [rad], > 0
  T tau_o_m = T(0.30);                    ///< normaliser of Δo [m], > 0

  /// Throws bevstruct::Error naming the offending field.
  void validate() const {
    check_positive(tau_d_m, "SegmentMetric.tau_d_m");
    check_positive(tau_theta_rad, "SegmentMetric.tau_theta_rad");
    check_positive(tau_o_m, "SegmentMetric.tau_o_m");
  }

  /// The three raw components, in their own units.
  struct Components {
    T delta_d_m = T(0);        ///< Δd [m]
    T delta_theta_rad = T(0);  ///< Δθ [rad], [0, π/2]
    T delta_o_m = T(0);        ///< Δo [m], ≥ 0
  };

  /// Δθ = min(|θi − θj|, π − |θi − θj|).
  static T delta_theta(const PreparedSegment<T>& a, const PreparedSegment<T>& b) {
    const T d = std::abs(a.theta_rad - b.theta_rad);  // [0, π)
    return std::min(d, kPi<T> - d);
  }
  /// Δd: the smallest endpoint-to-other-line distance.
  static T delta_d(const PreparedSegment<T>& a, const PreparedSegment<T>& b) {
    const T d1 = std::abs(b.n.dot(a.p1 - b.p1));
    const T d2 = std::abs(b.n.dot(a.p2 - b.p1));
    const T d3 = std::abs(a.n.dot(b.p1 - a.p1));
    const T d4 = std::abs(a.n.dot(b.p2 - a.p1));
    return std::min(std::min(d1, d2), std::min(d3, d4));
  }
  /// Δo: gap of the projections on the bisector direction (0 when overlapping).
  static T delta_o(const PreparedSegment<T>& a, const PreparedSegment<T>& b) {
    const T s = a.t.dot(b.t) >= T(0) ? T(1) : T(-1);
    Vec2<T> u = a.t + s * b.t;  // |u| ≥ √2 since the aligned directions are within 90°
    u /= u.norm();
    const T a1 = u.dot(a.p1), a2 = u.dot(a.p2), b1 = u.dot(b.p1), b2 = u.dot(b.p2);
    const T gap = std::max(std::min(a1, a2), std::min(b1, b2)) - std::min(std::max(a1, a2), std::max(b1, b2));
    return std::max(gap, T(0));
  }
  /// Δd, Δθ and Δo of one pair.
  static Components components(const PreparedSegment<T>& a, const PreparedSegment<T>& b) {
    return {delta_d(a, b), delta_theta(a, b), delta_o(a, b)};
  }

  /// D_ij = max(Δd/τd, Δθ/τθ, Δo/τo) (dimensionless, ≥ 0).
  T operator()(const PreparedSegment<T>& a, const PreparedSegment<T>& b) const {
    return std::max(std::max(delta_d(a, b) / tau_d_m, delta_theta(a, b) / tau_theta_rad), delta_o(a, b) / tau_o_m);
  }
  /// D_ij of two endpoint segments (prepares both; throws on degenerate ones).
  T operator()(const Segment2<T>& a, const Segment2<T>& b) const {
    return (*this)(PreparedSegment<T>::from(a), PreparedSegment<T>::from(b));
  }
  /// D_ij ≤ eps, exactly as operator()(a, b) <= eps, but cheapest test first.
  bool within(const PreparedSegment<T>& a, const PreparedSegment<T>& b, double eps) const {
    if (double(delta_theta(a, b) / tau_theta_rad) > eps) return false;
    if (double(delta_d(a, b) / tau_d_m) > eps) return false;
    return double(delta_o(a, b) / tau_o_m) <= eps;
  }
};

/// Exact index for SegmentMetric<T> over PreparedSegment<T>.
///
/// Bound (with δ = Δθ ≤ θmax = min(eps·τθ, π/2), k = tan(θmax/2) ≤ 1): if
/// D_ij ≤ eps then the Euclidean distance between the two *segments* is
///   dist(i, j) ≤ (τo + τd)(1 + k) + 2k·max(L_i, L_j)        (τ's scaled by eps).
/// Proof sketch: take x ∈ i, y ∈ j whose projections on the bisector u are
/// within τo; say an endpoint p of j is within τd of line i (the other case is
/// symmetric). Along u, |x − y| ≤ τo; across u, |n·(x − y)| ≤
/// τd + k(τo + τd + L_j) + L_j·sin(δ/2), where the k-terms come from the
/// segments turning by δ/2 away from u. Summing gives the bound.
/// Splitting it as m_i + m_j with m_k = (τo + τd)(1 + k)/2 + 2k·L_k, every
/// neighbour pair has overlapping boxes AABB(k) ⊕ m_k. The grid stores each
/// segment in every cell its box touches; a query visits the cells of its own
/// box, drops duplicates with a stamp, tests box overlap, then runs the exact
/// SegmentMetric::within — so the neighbour sets equal brute force's.
/// Orientation: the grid has one layer per orientation bin of width
/// w = π/nb ≥ θmax (nb ≤ 64); a neighbour has Δθ ≤ θmax ≤ w, so it sits in
/// the query's bin or one of the two cyclically adjacent ones, and only those
/// three layers are visited (nb < 4 uses a single layer).
template <class T>
struct SegmentGridQuery {
  /// Builds the grid for eps and the metric's τ's.
  void prepare(std::span<const PreparedSegment<T>> segs, const SegmentMetric<T>& metric, double eps) {
    const std::size_t n = segs.size();
    boxes_.resize(n);
    stamp_.assign(n, 0);
    if (n == 0) return;
    const double tau_d = double(metric.tau_d_m) * eps, tau_o = double(metric.tau_o_m) * eps;
    const double theta_max = std::min(double(metric.tau_theta_rad) * eps, kPi<double> / 2);
    const double k = std::tan(theta_max / 2);
    double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
    std::vector<double>& ext = scratch_;
    ext.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const auto& s = segs[i];
      // Padding covers rounding of the metric in T (float at ~km coordinates).
      const double m = ((tau_o + tau_d) * (1 + k) / 2 + 2 * k * double(s.length_m)) * 1.001 + 1e-4;
      Box& b = boxes_[i];
      b.x0 = double(std::min(s.p1.x(), s.p2.x())) - m;
      b.x1 = double(std::max(s.p1.x(), s.p2.x())) + m;
      b.y0 = double(std::min(s.p1.y(), s.p2.y())) - m;
      b.y1 = double(std::max(s.p1.y(), s.p2.y())) + m;
      x0 = std::min(x0, b.x0);
      y0 = std::min(y0, b.y0);
      x1 = std::max(x1, b.x1);
      y1 = std::max(y1, b.y1);
      ext[i] = std::max(b.x1 - b.x0, b.y1 - b.y0);
    }
    // Cell ≈ the median box: a typical box touches ≤ 4 cells. Grow it while
    // long boxes would put more than ~8 entries per segment into the grid.
    std::nth_element(ext.begin(), ext.begin() + n / 2, ext.end());
    double cell = std::max(ext[n / 2], 1e-6);
    // Orientation bins: w = π/nb ≥ θmax with a relative margin for rounding.
    const double nb_real = std::floor(kPi<double> / (theta_max * (1 + 1e-4)));
    bins_ = nb_real >= 4 ? int(std::min(nb_real, 64.0)) : 1;
    const double bin_w = kPi<double> / bins_;
    bin_.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      bin_[i] = std::min(bins_ - 1, std::max(0, int(double(segs[i].theta_rad) / bin_w)));
    // Terminates: once cell ≥ the whole span every box touches ≤ 2 × 2 cells.
    // (A fixed iteration cap let one huge segment among tiny ones, e.g. at
    // 1e30 m, insert ~2^52 entries: found by tests/fuzz/fuzz_local_fusion.)
    // The count is a double: n boxes × 2^52 cells overflows int64.
    const double span = std::max(x1 - x0, y1 - y0);
    const double budget = double(8 * n + 1024);
    for (;;) {
      grid_.reset(x0, y0, x1, y1, cell, bins_);
      double total = 0;
      for (const Box& b : boxes_) total += double(grid_.box_cells(b.x0, b.y0, b.x1, b.y1));
      if (total <= budget || !(cell < span)) break;
      cell *= std::max(1.5, std::sqrt(total / budget));
    }
    for (std::size_t i = 0; i < n; ++i)
      grid_.insert_box(std::uint32_t(i), boxes_[i].x0, boxes_[i].y0, boxes_[i].x1, boxes_[i].y1, bin_[i]);
    grid_.finalize();
    query_id_ = 0;
  }

  /// Appends every j with D_ij ≤ eps.
  void neighbours(std::size_t i, std::span<const PreparedSegment<T>> segs, const SegmentMetric<T>& metric, double eps,
                  std::vector<std::uint32_t>& out) {
    if (++query_id_ == 0) {  // stamp wrap-around: start afresh
      std::fill(stamp_.begin(), stamp_.end(), 0);
      query_id_ = 1;
    }
    const Box& q = boxes_[i];
    const std::int64_t a0 = grid_.cx(q.x0), a1 = grid_.cx(q.x1), b0 = grid_.cy(q.y0), b1 = grid_.cy(q.y1);
    const auto& ids = grid_.ids();
    const int nl = bins_ == 1 ? 1 : 3;
    for (int l = 0; l < nl; ++l) {
      const int layer = bins_ == 1 ? 0 : (bin_[i] + bins_ - 1 + l) % bins_;
      for (std::int64_t a = a0; a <= a1; ++a) {
        const auto r = grid_.column_range(a, b0, b1, layer);
        for (std::uint32_t kk = r.begin; kk < r.end; ++kk) {
          const std::uint32_t j = ids[kk];
          if (stamp_[j] == query_id_) continue;
          stamp_[j] = query_id_;
          const Box& c = boxes_[j];
          if (c.x0 > q.x1 || c.x1 < q.x0 || c.y0 > q.y1 || c.y1 < q.y0) continue;
          if (metric.within(segs[i], segs[j], eps)) out.push_back(j);
        }
      }
    }
  }

 private:
  struct Box {
    double x0, y0, x1, y1;
  };
  std::vector<Box> boxes_;
  std::vector<double> scratch_;
  std::vector<std::uint32_t> stamp_;
  std::vector<int> bin_;
  int bins_ = 1;
  std::uint32_t query_id_ = 0;
  detail::CellIndex grid_;
};

/// Which neighbour query a segment DBSCAN uses.
enum class SegmentQuery {
  grid,         ///< SegmentGridQuery (exact, fast)
  brute_force,  ///< BruteForceQuery (O(n²), the oracle)
  precomputed,  ///< PrecomputedQuery (builds the n×n matrix, like sklearn)
};

/// DBSCAN of endpoint segments under SegmentMetric with the chosen policy.
/// Throws bevstruct::Error on a degenerate or non-finite segment (naming its
/// index) or a bad config/metric.
template <class T>
inline DbscanResult dbscan_segments(std::span<const Segment2<T>> segments_m, const SegmentMetric<T>& metric,
                                    const DbscanConfig& cfg, SegmentQuery query = SegmentQuery::grid) {
  metric.validate();
  std::vector<PreparedSegment<T>> prep;
  prep.reserve(segments_m.size());
  for (std::size_t i = 0; i < segments_m.size(); ++i) {
    BEVSTRUCT_CHECK(segments_m[i].is_finite() && segments_m[i].length() > T(0),
                    "segments_m[" << i << "] is degenerate or not finite");
    prep.push_back(PreparedSegment<T>::from(segments_m[i]));
  }
  const std::span<const PreparedSegment<T>> s(prep);
  switch (query) {
    case SegmentQuery::grid:
      return Dbscan<PreparedSegment<T>, SegmentMetric<T>, SegmentGridQuery<T>>(cfg, metric).run(s);
    case SegmentQuery::brute_force:
      return Dbscan<PreparedSegment<T>, SegmentMetric<T>, BruteForceQuery>(cfg, metric).run(s);
    case SegmentQuery::precomputed:
      return Dbscan<PreparedSegment<T>, SegmentMetric<T>, PrecomputedQuery>(cfg, metric).run(s);
  }
  BEVSTRUCT_CHECK(false, "dbscan_segments: unknown query policy");
  return {};
}

}  // namespace bevstruct
