#pragma once
/// @file Generic DBSCAN over any element type, templated on a metric functor
/// and a neighbour-query policy (nanoflann / small_gicp style).
///
/// Semantics are exactly scikit-learn's `sklearn.cluster.DBSCAN`:
///  - the neighbourhood of i is N(i) = { j : metric(e_i, e_j) ≤ eps }, and it
///    contains i itself (for a metric with d(x, x) = 0);
///  - i is a core point iff |N(i)| ≥ min_samples (so min_samples = 1 makes
///    every element core, i.e. connected components of the eps-graph);
///  - clusters are numbered 0, 1, … in the order of their first core point by
///    index; every element reachable from a cluster's core points joins it;
///    a border point (non-core, neighbour of several clusters) joins the
///    cluster with the lowest number, i.e. the first one expanded that
///    reaches it — sklearn expands one whole cluster before starting the
///    next, so this is what it does too;
///  - everything else is noise, labelled kNoise = −1.
/// The labels depend only on the neighbour *sets*, never on the order in
/// which a policy returns them, so every exact policy gives identical labels.
///
/// Neighbour-query policies (a template parameter with a default, stored as a
/// member so its buffers are reused between runs):
///  - BruteForceQuery: O(n²) metric evaluations, the test oracle;
///  - PrecomputedQuery: rows of an n×n distance matrix (sklearn's
///    metric='precomputed'); the matrix is supplied or built from the metric;
///  - PointGridQuery: a uniform grid for 2D points (cell ≥ eps, 3×3 cells);
///  - SegmentGridQuery (cluster/segment_metric.hpp): a grid over inflated
///    bounding boxes of segments for the local-fusion segment metric.
/// A policy must return *exactly* the elements within eps; index policies do
/// a conservative prefilter and then the same exact metric check as brute
/// force, so ties at the eps boundary are decided identically.
///
/// A metric is a functor `m(a, b) -> scalar`. It may also offer
/// `bool m.within(a, b, eps)` that must equal `m(a, b) <= eps` exactly; the
/// policies use it when present (it can exit early).

#include <algorithm>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "bevstruct/cluster/detail/cell_index.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Label of an element that belongs to no cluster.
inline constexpr int kNoise = -1;

/// DBSCAN parameters (same meaning as scikit-learn's).
struct DbscanConfig {
  double eps = 0.1;     ///< neighbourhood radius in metric units, finite and > 0; neighbours have d ≤ eps
  int min_samples = 5;  ///< neighbours (counting the element itself) needed to be a core point, ≥ 1

  /// Throws bevstruct::Error naming the offending field.
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(eps) && eps > 0.0, "DbscanConfig.eps must be finite and > 0, got " << eps);
    BEVSTRUCT_CHECK(min_samples >= 1, "DbscanConfig.min_samples must be >= 1, got " << min_samples);
  }
};

/// DBSCAN output.
struct DbscanResult {
  std::vector<int> labels;          ///< per element: cluster 0..num_clusters−1, or kNoise
  std::vector<std::uint8_t> core;   ///< per element: 1 when it is a core point
  int num_clusters = 0;             ///< number of clusters found
  std::size_t num_neighbours = 0;   ///< Σ|N(i)| over all elements (work measure; includes self pairs)
};

/// Euclidean distance between fixed-size Eigen vectors (nanoflann's L2 adaptor).
struct L2Metric {
  /// |a − b| [same unit as the coordinates].
  template <class V>
  auto operator()(const V& a, const V& b) const {
    return (a - b).norm();
  }
  /// |a − b| ≤ eps, decided on the squared norm (no sqrt). Note this is *not*
  /// bit-identical to operator()(a, b) <= eps at the boundary, so every policy
  /// uses within() when the metric has it.
  template <class V>
  bool within(const V& a, const V& b, double eps) const {
    return double((a - b).squaredNorm()) <= eps * eps;
  }
};

namespace detail {

/// metric.within(a, b, eps) when the metric offers it, else metric(a, b) <= eps.
template <class Metric, class Elem>
inline bool within_eps(const Metric& metric, const Elem& a, const Elem& b, double eps) {
  if constexpr (requires {
                  { metric.within(a, b, eps) } -> std::convertible_to<bool>;
                }) {
    return metric.within(a, b, eps);
  } else {
    return double(metric(a, b)) <= eps;
  }
}

/// The sklearn labelling (`_dbscan_inner.pyx`) on neighbourhoods in CSR form:
/// N(i) = idx[off[i] .. off[i+1]). Fills labels, core and num_clusters.
inline void dbscan_label(const std::vector<std::uint32_t>& off, const std::vector<std::uint32_t>& idx,
                         int min_samples, std::vector<std::uint32_t>& stack, DbscanResult& out) {
  const std::size_t n = off.empty() ? 0 : off.size() - 1;
  out.labels.assign(n, kNoise);
  out.core.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) out.core[i] = (off[i + 1] - off[i]) >= std::uint32_t(min_samples) ? 1 : 0;
  int label = 0;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (out.labels[seed] != kNoise || !out.core[seed]) continue;
    // Depth-first expansion; a point is labelled when popped (as sklearn does).
    stack.clear();
    stack.push_back(std::uint32_t(seed));
    while (!stack.empty()) {
      const std::uint32_t i = stack.back();
      stack.pop_back();
      if (out.labels[i] != kNoise) continue;
      out.labels[i] = label;
      if (!out.core[i]) continue;  // border point: reached, but does not expand
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k)
        if (out.labels[idx[k]] == kNoise) stack.push_back(idx[k]);
    }
    ++label;
  }
  out.num_clusters = label;
  out.num_neighbours = idx.size();
}

}  // namespace detail

/// O(n²) neighbour query: the oracle every other policy is tested against.
struct BruteForceQuery {
  /// Nothing to build.
  template <class Elem, class Metric>
  void prepare(std::span<const Elem>, const Metric&, double) {}
  /// Appends every j with metric(e_i, e_j) ≤ eps to `out`.
  template <class Elem, class Metric>
  void neighbours(std::size_t i, std::span<const Elem> elems, const Metric& metric, double eps,
                  std::vector<std::uint32_t>& out) {
    for (std::size_t j = 0; j < elems.size(); ++j)
      if (detail::within_eps(metric, elems[i], elems[j], eps)) out.push_back(std::uint32_t(j));
  }
};

/// Neighbours from the rows of an n×n distance matrix (row-major), with the
/// meaning of sklearn's metric='precomputed': N(i) = { j : D[i, j] ≤ eps }
/// (the diagonal is used as given). Either call set_matrix() before run() to
/// use an external matrix (not copied; it must outlive run()), or leave it
/// unset and prepare() builds D[i, j] = metric(e_i, e_j) into a member buffer.
struct PrecomputedQuery {
  /// Uses `matrix_rowmajor` (n×n, finite, ≥ 0) for the next runs.
  void set_matrix(std::span<const double> matrix_rowmajor, std::size_t n) {
    BEVSTRUCT_CHECK(matrix_rowmajor.size() == n * n,
                    "PrecomputedQuery: matrix has " << matrix_rowmajor.size() << " entries, expected n*n = " << n * n);
    for (double v : matrix_rowmajor)
      BEVSTRUCT_CHECK(std::isfinite(v) && v >= 0.0, "distance matrix entries must be finite and >= 0, got " << v);
    external_ = matrix_rowmajor;
    n_ = n;
    has_external_ = true;
  }
  /// Forgets an external matrix; prepare() will build one from the metric.
  void clear_matrix() { has_external_ = false; external_ = {}; }

  /// Builds the full matrix from the metric unless an external one is set.
  template <class Elem, class Metric>
  void prepare(std::span<const Elem> elems, const Metric& metric, double) {
    if (has_external_) {
      BEVSTRUCT_CHECK(elems.size() == n_, "PrecomputedQuery: " << elems.size() << " elements for a " << n_ << "x" << n_
                                                               << " matrix");
      return;
    }
    n_ = elems.size();
    own_.resize(n_ * n_);
    for (std::size_t i = 0; i < n_; ++i)
      for (std::size_t j = 0; j < n_; ++j) own_[i * n_ + j] = double(metric(elems[i], elems[j]));
  }
  /// Appends every j with D[i, j] ≤ eps.
  template <class Elem, class Metric>
  void neighbours(std::size_t i, std::span<const Elem>, const Metric&, double eps, std::vector<std::uint32_t>& out) {
    const double* row = (has_external_ ? external_.data() : own_.data()) + i * n_;
    for (std::size_t j = 0; j < n_; ++j)
      if (row[j] <= eps) out.push_back(std::uint32_t(j));
  }

 private:
  std::span<const double> external_;
  std::vector<double> own_;
  std::size_t n_ = 0;
  bool has_external_ = false;
};

/// Uniform-grid query for 2D points under a metric that dominates the
/// Euclidean distance (metric(a, b) ≥ |a − b|, e.g. L2Metric): cells of side
/// ≥ eps, so every neighbour lies in the ≤ 3×3 cells the box p ± eps touches; each
/// candidate then gets the exact metric check. Elem must be Vec2<T>.
struct PointGridQuery {
  /// Bins the points into cells of side eps.
  template <class Elem, class Metric>
  void prepare(std::span<const Elem> elems, const Metric&, double eps) {
    if (elems.empty()) return;
    double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
    for (const auto& p : elems) {
      x0 = std::min(x0, double(p.x()));
      x1 = std::max(x1, double(p.x()));
      y0 = std::min(y0, double(p.y()));
      y1 = std::max(y1, double(p.y()));
    }
    grid_.reset(x0, y0, x1, y1, eps);
    for (std::size_t i = 0; i < elems.size(); ++i)
      grid_.insert_point(std::uint32_t(i), double(elems[i].x()), double(elems[i].y()));
    grid_.finalize();
  }
  /// Appends every j with metric(e_i, e_j) ≤ eps, scanning the cells of p ± eps.
  template <class Elem, class Metric>
  void neighbours(std::size_t i, std::span<const Elem> elems, const Metric& metric, double eps,
                  std::vector<std::uint32_t>& out) {
    const auto& p = elems[i];
    const double x = double(p.x()), y = double(p.y());
    // The box p ± eps (padded for float rounding in the metric); clamping to
    // the grid only adds candidates, never drops one.
    const double r = eps * (1.0 + 1e-5);
    const std::int64_t a0 = grid_.cx(x - r), a1 = grid_.cx(x + r);
    const std::int64_t b0 = grid_.cy(y - r), b1 = grid_.cy(y + r);
    const auto& ids = grid_.ids();
    for (std::int64_t a = a0; a <= a1; ++a) {
      const auto range = grid_.column_range(a, b0, b1);
      for (std::uint32_t k = range.begin; k < range.end; ++k)
        if (detail::within_eps(metric, p, elems[ids[k]], eps)) out.push_back(ids[k]);
    }
  }

 private:
  detail::CellIndex grid_;
};

/// DBSCAN over `Elem` with a metric functor and a neighbour-query policy.
/// A value type: the neighbourhood buffers are members, reused across runs.
template <class Elem, class Metric, class Query = BruteForceQuery>
class Dbscan {
 public:
  using Config = DbscanConfig;

  /// Validates the config (throws bevstruct::Error naming the field).
  explicit Dbscan(const DbscanConfig& config = {}, Metric metric = Metric{}, Query query = Query{})
      : cfg_(config), metric_(std::move(metric)), query_(std::move(query)) {
    cfg_.validate();
  }

  /// Clusters `elems`; an empty input gives an empty result.
  DbscanResult run(std::span<const Elem> elems) {
    DbscanResult out;
    run(elems, out);
    return out;
  }
  /// Same, writing into `out` (reuses its capacity).
  void run(std::span<const Elem> elems, DbscanResult& out) {
    BEVSTRUCT_CHECK(elems.size() < std::size_t(std::numeric_limits<std::uint32_t>::max()),
                    "Dbscan: too many elements (" << elems.size() << ")");
    const std::size_t n = elems.size();
    query_.prepare(elems, metric_, cfg_.eps);
    off_.resize(n + 1);
    idx_.clear();
    off_[0] = 0;
    for (std::size_t i = 0; i < n; ++i) {
      query_.neighbours(i, elems, metric_, cfg_.eps, idx_);
      BEVSTRUCT_CHECK(idx_.size() < std::size_t(std::numeric_limits<std::uint32_t>::max()),
                      "Dbscan: too many neighbour pairs");
      off_[i + 1] = std::uint32_t(idx_.size());
    }
    if (n == 0) off_.clear();
    detail::dbscan_label(off_, idx_, cfg_.min_samples, stack_, out);
  }

  /// The config in use.
  const DbscanConfig& config() const { return cfg_; }
  /// The metric functor.
  const Metric& metric() const { return metric_; }
  /// The query policy (e.g. to set a precomputed matrix).
  Query& query() { return query_; }

 private:
  DbscanConfig cfg_;
  Metric metric_;
  Query query_;
  std::vector<std::uint32_t> off_, idx_, stack_;
};

/// DBSCAN of 2D points under the Euclidean distance with the grid index
/// (never O(n²) unless everything sits in a few cells). Throws on non-finite
/// points (naming `points_m`) or a bad config.
template <class T>
inline DbscanResult dbscan_points(std::span<const Vec2<T>> points_m, const DbscanConfig& cfg) {
  for (std::size_t i = 0; i < points_m.size(); ++i)
    BEVSTRUCT_CHECK(points_m[i].allFinite(), "points_m[" << i << "] is not finite");
  Dbscan<Vec2<T>, L2Metric, PointGridQuery> db(cfg);
  return db.run(points_m);
}

/// DBSCAN on a precomputed n×n distance matrix (row-major, finite, ≥ 0):
/// sklearn's DBSCAN(metric='precomputed').fit(D).
inline DbscanResult dbscan_precomputed(std::span<const double> matrix_rowmajor, std::size_t n, const DbscanConfig& cfg) {
  struct Index {};
  struct NoMetric {
    double operator()(const Index&, const Index&) const { return 0.0; }
  };
  Dbscan<Index, NoMetric, PrecomputedQuery> db(cfg);
  db.query().set_matrix(matrix_rowmajor, n);
  std::vector<Index> dummy(n);
  return db.run(std::span<const Index>(dummy));
}

}  // namespace bevstruct
