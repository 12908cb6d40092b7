#pragma once
/// @file Local fusion: one frame's fragmented wall detections → a short list
/// of clean walls, merged columns and corners (all in the sensor frame).
///
/// Pipeline of run():
///  1. drop wall detections shorter than τ_len (min_length_m);
///  2. cluster the rest with the generic DBSCAN under the segment metric
///     D = max(Δd/τd, Δθ/τθ, Δo/τo), eps = 1 (neighbours: D ≤ 1), with the
///     exact grid index by default (cluster/segment_metric.hpp), so thousands
///     of LSD fragments never build an O(n²) matrix;
///  3. fuse each cluster into one LocalWall (math below);
///  4. merge columns whose centres are within column_merge_distance_m
///     (DBSCAN on the centres, min_samples 1 = single linkage);
///  5. report corners: pairs of fused walls at ≥ corner_min_angle_rad whose
///     line intersection lies within corner_distance_m of an endpoint of each.
///
/// Fused line of a cluster with members k (weights w_k = length L_k):
///  - every member is put in polar form and re-expressed with polar_align()
///    against the longest member, so lines near the origin (ρ ≈ 0, whose
///    canonical α may flip by π) average consistently;
///  - ᾱ = atan2(Σ w_k sin α_k, Σ w_k cos α_k) (length-weighted circular mean);
///  - ρ̄ = Σ w_k (n̄·m_k) / Σ w_k: the length-weighted mean of the members'
///    offsets along the fused normal n̄, each taken at its own midpoint m_k
///    (equal to ρ_k when α_k = ᾱ; this avoids the lever-arm bias d·Δα of
///    averaging raw ρ's measured at far-away feet);
///  - d1, d2 = min, max of t̄·p over all members' endpoints p;
///  - the result is re-canonicalised (ρ ≥ 0; origin rule of geometry/segment.hpp).
///
/// Covariance of (ρ [m], α [rad]): evaluated at the endpoint centroid c (at
/// position s̄ along t̄), where offset h and angle are uncorrelated, and then
/// moved to the foot with J = [[1, s̄], [0, 1]] (a rotation δα about c changes
/// ρ by s̄·δα):
///  - prior (always): the 2M member endpoints are measurements of the line
///    with lateral σ = endpoint_sigma_m, as in a least-squares line fit:
///    var(h) = σ²/(2M), var(α) = σ²/Σ_e (s_e − s̄)²; it shrinks with the
///    member count and the squared extent;
///  - spread (M ≥ 2): the length-weighted sample covariance of the members'
///    (h_k, α_k − ᾱ), with h_k = n̄·m_k − ρ̄ + (α_k − ᾱ)(s_k − s̄) the member
///    line's offset at s̄, divided by the Kish effective count (Σw)²/Σw²
///    (standard error of the weighted mean). Two fused faces of one band thus
///    add their half-separation to var(h).
///  Σ = J (prior + spread) Jᵀ, with the sign of the off-diagonal flipped when
///  canonicalisation flipped the normal (δρ → −δρ).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "bevstruct/cluster/dbscan.hpp"
#include "bevstruct/cluster/detail/cell_index.hpp"
#include "bevstruct/cluster/segment_metric.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/detect/detections.hpp"
#include "bevstruct/fusion/local_types.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// Parameters of local fusion (metres, radians).
struct LocalFusionConfig {
  double min_length_m = 0.10;                   ///< τ_len: walls shorter than this are dropped [m], ≥ 0
  double tau_d_m = 0.10;                        ///< τd: max endpoint-to-line distance of neighbours [m], > 0
  double tau_theta_rad = deg2rad(10.0);         ///< τθ: max orientation difference of neighbours [rad], > 0
  double tau_o_m = 0.30;                        ///< τo: max gap along the common direction [m], > 0
  int min_samples = 1;                          ///< DBSCAN min_samples (1: a single clean detection is a wall), ≥ 1
  SegmentQuery query = SegmentQuery::grid;      ///< neighbour query; brute_force/precomputed are O(n²) references
  double endpoint_sigma_m = 0.05;               ///< lateral σ of a detected endpoint [m] (≈ 1 px at 5 cm/px), > 0
  double column_merge_distance_m = 0.30;        ///< columns with centres this close are one column [m], > 0
  double corner_distance_m = 0.30;              ///< max intersection-to-endpoint distance for a corner [m], > 0
  double corner_min_angle_rad = deg2rad(30.0);  ///< walls meeting at a smaller angle make no corner [rad], [0, π/2]

  /// Throws bevstruct::Error naming the offending field.
  void validate() const {
    check_non_negative(min_length_m, "LocalFusionConfig.min_length_m");
    check_positive(tau_d_m, "LocalFusionConfig.tau_d_m");
    check_positive(tau_theta_rad, "LocalFusionConfig.tau_theta_rad");
    check_positive(tau_o_m, "LocalFusionConfig.tau_o_m");
    BEVSTRUCT_CHECK(min_samples >= 1, "LocalFusionConfig.min_samples must be >= 1, got " << min_samples);
    check_positive(endpoint_sigma_m, "LocalFusionConfig.endpoint_sigma_m");
    check_positive(column_merge_distance_m, "LocalFusionConfig.column_merge_distance_m");
    check_positive(corner_distance_m, "LocalFusionConfig.corner_distance_m");
    BEVSTRUCT_CHECK(std::isfinite(corner_min_angle_rad) && corner_min_angle_rad >= 0.0 &&
                        corner_min_angle_rad <= kPi<double> / 2,
                    "LocalFusionConfig.corner_min_angle_rad must be in [0, pi/2], got " << corner_min_angle_rad);
  }
  /// The segment metric these τ's define.
  SegmentMetric<double> metric() const { return SegmentMetric<double>{tau_d_m, tau_theta_rad, tau_o_m}; }
};

/// Wall-clock time of each step of the last LocalFusion::run() [ms].
struct LocalFusionTimings {
  double cluster_ms = 0;  ///< τ_len filter, segment preparation and DBSCAN
  double fuse_ms = 0;     ///< fused line, support and covariance of every cluster
  double columns_ms = 0;  ///< column merge
  double corners_ms = 0;  ///< corner search
  /// Sum of the steps [ms].
  double total_ms() const { return cluster_ms + fuse_ms + columns_ms + corners_ms; }
};

/// The local-fusion stage. A value type; all buffers are members and reused.
class LocalFusion {
 public:
  using Config = LocalFusionConfig;

  /// Validates the config (throws bevstruct::Error naming the field).
  explicit LocalFusion(const LocalFusionConfig& config = {})
      : cfg_((config.validate(), config)),
        grid_db_(dbscan_config(), cfg_.metric()),
        brute_db_(dbscan_config(), cfg_.metric()),
        pre_db_(dbscan_config(), cfg_.metric()),
        column_db_(column_dbscan_config()) {}

  /// Stage name.
  static std::string name() { return "local_fusion"; }
  /// The config in use.
  const LocalFusionConfig& config() const { return cfg_; }

  /// Fuses one frame's detections. Throws bevstruct::Error on non-finite
  /// input (naming e.g. `walls[3]`); an empty input gives an empty result.
  LocalFusionResult run(const Detections& det) {
    LocalFusionResult out;
    run(det, out);
    return out;
  }

  /// Same, writing into `out` (reuses its capacity).
  void run(const Detections& det, LocalFusionResult& out) {
    out.walls.clear();
    out.columns.clear();
    out.corners.clear();
    check_input(det);
    using clock = std::chrono::steady_clock;
    const auto ms = [](clock::time_point a, clock::time_point b) {
      return std::chrono::duration<double, std::milli>(b - a).count();
    };
    const auto t0 = clock::now();
    cluster_walls(det, out);
    const auto t1 = clock::now();
    fuse_walls(det, out);
    const auto t2 = clock::now();
    fuse_columns(det, out);
    const auto t3 = clock::now();
    find_corners(out);
    const auto t4 = clock::now();
    timings_ = {ms(t0, t1), ms(t1, t2), ms(t2, t3), ms(t3, t4)};
  }

  /// Per-step timings of the last run().
  const LocalFusionTimings& timings() const { return timings_; }

 private:
  DbscanConfig column_dbscan_config() const {  // columns: centres within column_merge_distance_m
    DbscanConfig c;
    c.eps = cfg_.column_merge_distance_m;
    c.min_samples = 1;
    return c;
  }
  DbscanConfig dbscan_config() const {
    DbscanConfig c;
    c.eps = 1.0;  // the metric is normalised: D ≤ 1
    c.min_samples = cfg_.min_samples;
    return c;
  }

  static void check_input(const Detections& det) {
    for (std::size_t i = 0; i < det.walls.size(); ++i) {
      const auto& w = det.walls[i];
      BEVSTRUCT_CHECK(w.segment.is_finite(), "walls[" << i << "].segment is not finite");
      BEVSTRUCT_CHECK(std::isfinite(w.score), "walls[" << i << "].score is not finite");
      BEVSTRUCT_CHECK(std::isnan(w.thickness_m) || (std::isfinite(w.thickness_m) && w.thickness_m >= 0),
                      "walls[" << i << "].thickness_m must be NaN (unknown) or finite >= 0, got " << w.thickness_m);
    }
    for (std::size_t i = 0; i < det.columns.size(); ++i) {
      const auto& c = det.columns[i];
      BEVSTRUCT_CHECK(c.center_m.allFinite(), "columns[" << i << "].center_m is not finite");
      BEVSTRUCT_CHECK(std::isfinite(c.radius_m) && c.radius_m >= 0,
                      "columns[" << i << "].radius_m must be finite and >= 0, got " << c.radius_m);
      BEVSTRUCT_CHECK(std::isfinite(c.score), "columns[" << i << "].score is not finite");
    }
  }

  void cluster_walls(const Detections& det, LocalFusionResult& out) {
    const std::size_t n = det.walls.size();
    out.labels.assign(n, kNoise);
    kept_.clear();
    prep_.clear();
    for (std::size_t i = 0; i < n; ++i) {
      const auto& s = det.walls[i].segment;
      const double len = s.length();
      if (!(len > 0.0) || len < cfg_.min_length_m) continue;  // τ_len (a zero-length one has no line)
      kept_.push_back(std::uint32_t(i));
      prep_.push_back(PreparedSegment<double>::from(s));
    }
    const std::span<const PreparedSegment<double>> segs(prep_);
    switch (cfg_.query) {
      case SegmentQuery::grid: grid_db_.run(segs, db_); break;
      case SegmentQuery::brute_force: brute_db_.run(segs, db_); break;
      case SegmentQuery::precomputed: pre_db_.run(segs, db_); break;
    }
  }

  void fuse_walls(const Detections& det, LocalFusionResult& out) {
    const int nc = db_.num_clusters;
    // Members grouped by cluster (counting sort keeps input order inside each).
    start_.assign(std::size_t(nc) + 1, 0);
    for (int l : db_.labels)
      if (l >= 0) ++start_[std::size_t(l) + 1];
    for (int c = 0; c < nc; ++c) start_[std::size_t(c) + 1] += start_[std::size_t(c)];
    members_.resize(start_.back());
    fill_ = start_;
    for (std::size_t k = 0; k < kept_.size(); ++k) {
      const int l = db_.labels[k];
      if (l < 0) continue;
      out.labels[kept_[k]] = l;
      members_[fill_[std::size_t(l)]++] = std::uint32_t(k);
    }
    out.walls.resize(std::size_t(nc));
    for (int c = 0; c < nc; ++c)
      out.walls[std::size_t(c)] =
          fuse_cluster(det, std::span<const std::uint32_t>(members_.data() + start_[std::size_t(c)],
                                                          start_[std::size_t(c) + 1] - start_[std::size_t(c)]));
  }

  /// The fused wall of one cluster (indices into kept_/prep_); math in the file comment.
  LocalWall fuse_cluster(const Detections& det, std::span<const std::uint32_t> mem) {
    BEVSTRUCT_ASSERT(!mem.empty());
    // Reference orientation: the longest member.
    std::uint32_t longest = mem[0];
    for (std::uint32_t k : mem)
      if (prep_[k].length_m > prep_[longest].length_m) longest = k;
    polar_.clear();
    for (std::uint32_t k : mem) polar_.push_back(PolarSegmentd::from_segment(prep_[k].segment()));
    double ref_alpha = 0;
    for (std::size_t q = 0; q < mem.size(); ++q)
      if (mem[q] == longest) ref_alpha = polar_[q].alpha;

    double sw = 0, sw2 = 0, sc = 0, ss = 0;
    for (std::size_t q = 0; q < mem.size(); ++q) {
      const std::uint32_t k = mem[q];
      const SignedLine<double> l = polar_align(polar_[q], ref_alpha);
      const double w = prep_[k].length_m;
      sw += w;
      sw2 += w * w;
      sc += w * std::cos(l.alpha);
      ss += w * std::sin(l.alpha);
    }
    const double alpha = std::atan2(ss, sc);
    const Vec2d nrm(std::cos(alpha), std::sin(alpha)), dir(-std::sin(alpha), std::cos(alpha));

    LocalWall wall;
    double rho = 0, dmin = std::numeric_limits<double>::infinity(), dmax = -dmin;
    double score = 0, th_w = 0, th_sum = 0, s_end = 0;
    int support = 0;
    for (std::uint32_t k : mem) {
      const auto& s = prep_[k];
      const auto& d = det.walls[kept_[k]];
      rho += s.length_m * nrm.dot(0.5 * (s.p1 + s.p2));
      const double a = dir.dot(s.p1), b = dir.dot(s.p2);
      dmin = std::min({dmin, a, b});
      dmax = std::max({dmax, a, b});
      s_end += a + b;
      score += d.score;
      support += d.support;
      if (std::isfinite(d.thickness_m)) {
        th_sum += s.length_m * d.thickness_m;
        th_w += s.length_m;
      }
    }
    rho /= sw;
    const double m_count = double(mem.size());
    const double s_bar = s_end / (2 * m_count);  // endpoint centroid along t̄

    // Covariance at the centroid: prior from the endpoints' lateral noise ...
    const double sig2 = cfg_.endpoint_sigma_m * cfg_.endpoint_sigma_m;
    double s_spread = 0;
    for (std::uint32_t k : mem) {
      const double a = dir.dot(prep_[k].p1) - s_bar, b = dir.dot(prep_[k].p2) - s_bar;
      s_spread += a * a + b * b;
    }
    Mat2<double> C = Mat2<double>::Zero();
    C(0, 0) = sig2 / (2 * m_count);
    C(1, 1) = sig2 / std::max(s_spread, 1e-12);
    // ... plus the members' disagreement (standard error of the weighted mean).
    if (mem.size() >= 2) {
      double mh = 0, ma = 0;
      for (std::size_t q = 0; q < mem.size(); ++q) {
        const auto& s = prep_[mem[q]];
        const SignedLine<double> l = polar_align(polar_[q], alpha);
        const Vec2d mid = 0.5 * (s.p1 + s.p2);
        const double da = angle_diff(l.alpha, alpha);
        const double h = nrm.dot(mid) - rho + da * (dir.dot(mid) - s_bar);
        mh += s.length_m * h;
        ma += s.length_m * da;
        buf_h_.push_back(h);
        buf_a_.push_back(da);
      }
      mh /= sw;
      ma /= sw;
      Mat2<double> S = Mat2<double>::Zero();
      for (std::size_t q = 0; q < mem.size(); ++q) {
        const double w = prep_[mem[q]].length_m, eh = buf_h_[q] - mh, ea = buf_a_[q] - ma;
        S(0, 0) += w * eh * eh;
        S(0, 1) += w * eh * ea;
        S(1, 1) += w * ea * ea;
      }
      S(1, 0) = S(0, 1);
      const double n_eff = sw * sw / sw2;
      C += S / (sw * n_eff);
      buf_h_.clear();
      buf_a_.clear();
    }
    Mat2<double> J;
    J << 1.0, s_bar, 0.0, 1.0;
    Mat2<double> cov = J * C * J.transpose();

    wall.line = PolarSegmentd::canonical(alpha, rho, dmin, dmax);
    if (std::abs(angle_diff(wall.line.alpha, alpha)) > kPi<double> / 2) {  // normal flipped: δρ → −δρ
      cov(0, 1) = -cov(0, 1);
      cov(1, 0) = -cov(1, 0);
    }
    wall.cov = cov;
    wall.members = int(mem.size());
    wall.total_length_m = sw;
    wall.thickness_m = th_w > 0 ? th_sum / th_w : std::numeric_limits<double>::quiet_NaN();
    wall.score = score / m_count;
    wall.support = support;
    return wall;
  }

  void fuse_columns(const Detections& det, LocalFusionResult& out) {
    const std::size_t n = det.columns.size();
    if (n == 0) return;
    centres_.resize(n);
    for (std::size_t i = 0; i < n; ++i) centres_[i] = det.columns[i].center_m;
    column_db_.run(std::span<const Vec2d>(centres_), col_db_);
    out.columns.assign(std::size_t(col_db_.num_clusters), LocalColumn{});
    for (auto& col : out.columns) {
      col.members = 0;
      col.score = 0;
    }
    // Uniform means: the detectors' column scores are not calibrated enough
    // to weight centres by them.
    for (std::size_t i = 0; i < n; ++i) {
      auto& col = out.columns[std::size_t(col_db_.labels[i])];
      const auto& d = det.columns[i];
      col.center_m += d.center_m;
      col.radius_m += d.radius_m;
      col.score += d.score;
      ++col.members;
    }
    for (auto& col : out.columns) {
      col.center_m /= double(col.members);
      col.radius_m /= double(col.members);
      col.score /= double(col.members);
    }
  }

  void find_corners(LocalFusionResult& out) {
    const std::size_t nw = out.walls.size();
    if (nw < 2) return;
    // Both walls have an endpoint within corner_distance_m of the intersection,
    // so those endpoints are within 2·corner_distance_m of each other: a grid
    // over the endpoints finds every candidate pair without O(W²) work.
    const double r = 2 * cfg_.corner_distance_m * (1 + 1e-9);
    // Angle test on precomputed directions: Δθ ≥ θmin ⇔ |t_a × t_b| ≥ sin θmin
    // (both in [0, π/2]), which saves the trig of line_angle_diff per pair.
    const double min_sin = std::sin(cfg_.corner_min_angle_rad);
    ends_.resize(2 * nw);
    dirs_.resize(nw);
    double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
    for (std::size_t w = 0; w < nw; ++w) {
      const Segment2d s = out.walls[w].segment();
      ends_[2 * w] = s.p1;
      ends_[2 * w + 1] = s.p2;
      dirs_[w] = out.walls[w].line.direction();
    }
    for (const auto& p : ends_) {
      x0 = std::min(x0, p.x());
      x1 = std::max(x1, p.x());
      y0 = std::min(y0, p.y());
      y1 = std::max(y1, p.y());
    }
    // Cells of side r: a query box p ± r spans 2-3 cell columns (the candidate
    // set only grows with the cell, the exact tests below decide).
    corner_grid_.reset(x0, y0, x1, y1, r);
    for (std::size_t e = 0; e < ends_.size(); ++e) corner_grid_.insert_point(std::uint32_t(e), ends_[e].x(), ends_[e].y());
    corner_grid_.finalize();
    const auto& ids = corner_grid_.ids();
    // Endpoints in cell order, so the candidate scan reads memory sequentially.
    sorted_ends_.resize(ids.size());
    for (std::size_t k = 0; k < ids.size(); ++k) sorted_ends_[k] = ends_[ids[k]];
    const double r2 = r * r, cd2 = cfg_.corner_distance_m * cfg_.corner_distance_m;
    const auto close = [&](std::size_t e, std::size_t f) { return (ends_[e] - ends_[f]).squaredNorm() <= r2; };
    for (std::size_t e = 0; e < ends_.size(); ++e) {
      const Vec2d& p = ends_[e];
      const std::size_t a = e / 2;
      const std::int64_t c0 = corner_grid_.cx(p.x() - r), c1 = corner_grid_.cx(p.x() + r);
      const std::int64_t r0 = corner_grid_.cy(p.y() - r), r1 = corner_grid_.cy(p.y() + r);
      for (std::int64_t cx = c0; cx <= c1; ++cx) {
        const auto range = corner_grid_.column_range(cx, r0, r1);
        for (std::uint32_t k = range.begin; k < range.end; ++k) {
          const std::size_t f = ids[k], b = f / 2;
          if (b <= a || (sorted_ends_[k] - p).squaredNorm() > r2) continue;
          // Each pair (a, b) once: only from its first close endpoint combination.
          if (e == 2 * a + 1 && (close(2 * a, 2 * b) || close(2 * a, 2 * b + 1))) continue;
          if (f == 2 * b + 1 && close(e, 2 * b)) continue;
          const double cross = dirs_[a].x() * dirs_[b].y() - dirs_[a].y() * dirs_[b].x();
          if (std::abs(cross) < min_sin || std::abs(cross) == 0.0) continue;
          // Intersection n_a·x = ρ_a, n_b·x = ρ_b, as intersect_lines() but
          // with the normals n = (t.y, −t.x) of the cached canonical directions.
          const Vec2d na(dirs_[a].y(), -dirs_[a].x()), nb(dirs_[b].y(), -dirs_[b].x());
          const double det = na.x() * nb.y() - na.y() * nb.x();
          const double ra = out.walls[a].line.rho, rb = out.walls[b].line.rho;
          const Vec2d x((ra * nb.y() - rb * na.y()) / det, (rb * na.x() - ra * nb.x()) / det);
          const double da2 = std::min((x - ends_[2 * a]).squaredNorm(), (x - ends_[2 * a + 1]).squaredNorm());
          const double db2 = std::min((x - ends_[2 * b]).squaredNorm(), (x - ends_[2 * b + 1]).squaredNorm());
          if (da2 <= cd2 && db2 <= cd2)
            out.corners.push_back(LocalCorner{int(a), int(b), x});
        }
      }
    }
    // Deterministic order, independent of the grid: by (wall_a, wall_b).
    std::sort(out.corners.begin(), out.corners.end(), [](const LocalCorner& u, const LocalCorner& v) {
      return u.wall_a != v.wall_a ? u.wall_a < v.wall_a : u.wall_b < v.wall_b;
    });
  }

  LocalFusionConfig cfg_;
  Dbscan<PreparedSegment<double>, SegmentMetric<double>, SegmentGridQuery<double>> grid_db_;
  Dbscan<PreparedSegment<double>, SegmentMetric<double>, BruteForceQuery> brute_db_;
  Dbscan<PreparedSegment<double>, SegmentMetric<double>, PrecomputedQuery> pre_db_;
  Dbscan<Vec2d, L2Metric, PointGridQuery> column_db_;  // kept: its grid and buffers are reused frame to frame
  DbscanResult db_, col_db_;
  LocalFusionTimings timings_;
  std::vector<std::uint32_t> kept_, start_, fill_, members_;
  std::vector<PreparedSegment<double>> prep_;
  std::vector<PolarSegmentd> polar_;
  std::vector<double> buf_h_, buf_a_;
  std::vector<Vec2d> centres_, ends_, dirs_, sorted_ends_;
  detail::CellIndex corner_grid_;
};

}  // namespace bevstruct
