#pragma once
/// @file DBSCAN-aided sequential RANSAC wall detector on the 2D points.
///
/// Steps (all in the sensor frame, metres):
///  1. voxel reduction: one point (the centroid) per voxel_m cell, so the many
///     beams of a multi-beam LiDAR that hit one wall column count once and the
///     work no longer grows with the beam count (open-addressing hash, O(n));
///  2. DBSCAN (eps, min_samples) on the reduced points with the grid index of
///     cluster/dbscan.hpp (never O(n²)); noise points are dropped;
///  3. a cluster whose bounding box's larger side is ≤ 2·max_object_radius_m
///     and that holds ≥ min_object_points reduced points is also reported as
///     a small object (column), its centre corrected along the view ray as in
///     the image detectors (detail/column_box.hpp); except a
///     straight one (TLS rms ≤ inlier_threshold_m / 2, diagonal ≥
///     min_wall_length_m): a stretch of wall seen between obstacles, or a
///     square column seen on one face. Every cluster, compact or not, then
///     goes to step 4: a compact L is as often the corner of two short walls
///     as a column (measured: not fitting the compact clusters cost the
///     garage 0.05 wall recall and the CARMEN logs 3-33 % of their walls);
///  4. sequential RANSAC inside the cluster: hypotheses from two
///     random points, inliers by *orthogonal* distance |n·p − c| ≤
///     inlier_threshold_m (so vertical walls are no special case), at most
///     max_iterations hypotheses with the adaptive stop
///       N = log(1 − confidence) / log(1 − w²),  w = best inlier fraction;
///     the best line (≥ min_inliers) is refined by total least squares on its
///     inliers, the inliers are re-selected on the refined line and refit;
///  5. the inliers are sorted along the line and split at gaps > max_gap_m;
///     each run is refit (TLS) and its endpoints are the extreme projections;
///     runs shorter than min_wall_length_m are dropped (a compact cluster is
///     the only source of columns, as a compact blob is for Hough and LSD:
///     short runs of a larger cluster are wall fragments far more often than
///     columns);
///  6. the line's inliers leave the cluster; repeat until too few remain.
/// With use_clustering = false, step 2–3 are skipped and one global sequential
/// RANSAC runs on all reduced points: the baseline of the benchmark.
///
/// Randomness: a std::mt19937 seeded with `seed` at the start of every run(),
/// so the same input gives the same output whatever ran before.
/// Wall thickness is unknown to this detector (a scan sees one face): NaN.

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "bevstruct/cluster/dbscan.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/detect/detail/column_box.hpp"
#include "bevstruct/detect/detail/line_fit.hpp"
#include "bevstruct/detect/detections.hpp"

namespace bevstruct {

/// Parameters of RansacDetector. Tuned on synthetic rooms and halls (2 cm
/// range noise) and on the 128-beam hall of the benchmark.
struct RansacConfig {
  DbscanConfig dbscan{0.15, 4};   ///< clustering of the reduced points: eps [m] (> 0), min_samples (≥ 1)
  bool use_clustering = true;     ///< false: one global sequential RANSAC on all points (baseline)
  double voxel_m = 0.02;          ///< voxel of the point reduction [m], ≥ 0 (0 = keep every point)
  double inlier_threshold_m = 0.05;  ///< orthogonal inlier distance [m], > 0
  int min_inliers = 12;           ///< fewest (reduced) inliers a line needs, ≥ 2
  int max_iterations = 500;       ///< cap on hypotheses per line, ≥ 1
  double confidence = 0.999;      ///< adaptive-stop confidence, in (0, 1)
  int max_lines_per_cluster = 24;  ///< cap on lines taken from one cluster (or from all points), ≥ 1
  double max_gap_m = 0.30;        ///< a line's inliers are split at gaps longer than this [m], > 0
  double min_wall_length_m = 0.5;  ///< shorter runs are dropped [m], ≥ 0
  double max_object_radius_m = 0.40;  ///< clusters whose bbox's larger side is ≤ 2× this are small objects [m], ≥ 0
  int min_object_points = 25;     ///< fewest reduced points of a small object, ≥ 1 (25 voxels of 2 cm =
                                  ///< 0.5 m of arc, as the image detectors' 25 px)
  double fill_bin_m = 0.05;       ///< bin of the fill-ratio score along a wall [m], > 0
  std::uint32_t seed = 42;        ///< seed of the random generator

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(dbscan.eps) && dbscan.eps > 0.0,
                    "RansacConfig.dbscan.eps must be finite and > 0, got " << dbscan.eps);
    BEVSTRUCT_CHECK(dbscan.min_samples >= 1, "RansacConfig.dbscan.min_samples must be >= 1, got " << dbscan.min_samples);
    check_non_negative(voxel_m, "RansacConfig.voxel_m");
    check_positive(inlier_threshold_m, "RansacConfig.inlier_threshold_m");
    BEVSTRUCT_CHECK(min_inliers >= 2, "RansacConfig.min_inliers must be >= 2, got " << min_inliers);
    BEVSTRUCT_CHECK(max_iterations >= 1, "RansacConfig.max_iterations must be >= 1, got " << max_iterations);
    BEVSTRUCT_CHECK(std::isfinite(confidence) && confidence > 0.0 && confidence < 1.0,
                    "RansacConfig.confidence must be in (0, 1), got " << confidence);
    BEVSTRUCT_CHECK(max_lines_per_cluster >= 1,
                    "RansacConfig.max_lines_per_cluster must be >= 1, got " << max_lines_per_cluster);
    check_positive(max_gap_m, "RansacConfig.max_gap_m");
    check_non_negative(min_wall_length_m, "RansacConfig.min_wall_length_m");
    check_non_negative(max_object_radius_m, "RansacConfig.max_object_radius_m");
    BEVSTRUCT_CHECK(min_object_points >= 1, "RansacConfig.min_object_points must be >= 1, got " << min_object_points);
    check_positive(fill_bin_m, "RansacConfig.fill_bin_m");
  }
};

/// Per-stage counts of the last run (for benchmarks and debugging).
struct RansacStats {
  std::size_t points_in = 0;       ///< input points
  std::size_t points_reduced = 0;  ///< after the voxel reduction
  int clusters = 0;                ///< DBSCAN clusters (1 with use_clustering = false)
  long long hypotheses = 0;        ///< RANSAC hypotheses scored
  long long distance_evals = 0;    ///< point-line distances computed while scoring
  double reduce_ms = 0.0;          ///< time of the voxel reduction [ms]
  double cluster_ms = 0.0;         ///< time of DBSCAN [ms]
  double fit_ms = 0.0;             ///< time of RANSAC, refinement and splitting [ms]
};

/// DBSCAN-aided RANSAC detector (satisfies the Detector concept).
class RansacDetector {
 public:
  using Config = RansacConfig;
  RansacDetector() : RansacDetector(Config{}) {}
  explicit RansacDetector(const Config& cfg) : cfg_((cfg.validate(), cfg)), dbscan_(cfg.dbscan) {}
  const Config& config() const { return cfg_; }
  static std::string name() { return "ransac"; }
  /// Counts of the last run().
  const RansacStats& stats() const { return stats_; }

  /// Detects walls and small objects in frame.points_m (the image is not
  /// used). An empty cloud gives an empty result. Throws bevstruct::Error
  /// naming the index of a non-finite point.
  Detections run(const Frame& frame) {
    Detections out;
    stats_ = RansacStats{};
    stats_.points_in = frame.points_m.size();
    rng_.seed(cfg_.seed);
    using Clock = std::chrono::steady_clock;
    const auto ms_since = [](Clock::time_point t0) {
      return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    };
    auto t0 = Clock::now();
    reduce(frame.points_m);
    stats_.points_reduced = pts_.size();
    stats_.reduce_ms = ms_since(t0);
    t0 = Clock::now();
    out.raw.point_labels.assign(frame.points_m.size(), kNoise);
    if (pts_.empty()) return out;
    // Clusters as lists of reduced-point indices.
    members_.clear();
    if (cfg_.use_clustering) {
      dbscan_.run(std::span<const Vec2d>(pts_), db_);
      stats_.clusters = db_.num_clusters;
      offsets_.assign(std::size_t(db_.num_clusters) + 1, 0);
      for (int l : db_.labels)
        if (l != kNoise) ++offsets_[std::size_t(l) + 1];
      for (std::size_t c = 1; c < offsets_.size(); ++c) offsets_[c] += offsets_[c - 1];
      members_.resize(offsets_.back());
      cursor_.assign(offsets_.begin(), offsets_.end() - 1);
      for (std::size_t i = 0; i < db_.labels.size(); ++i)
        if (db_.labels[i] != kNoise) members_[cursor_[std::size_t(db_.labels[i])]++] = std::uint32_t(i);
      for (std::size_t i = 0; i < frame.points_m.size(); ++i) out.raw.point_labels[i] = db_.labels[voxel_of_[i]];
    } else {
      stats_.clusters = 1;
      offsets_ = {0, std::uint32_t(pts_.size())};
      members_.resize(pts_.size());
      for (std::size_t i = 0; i < pts_.size(); ++i) members_[i] = std::uint32_t(i);
      std::fill(out.raw.point_labels.begin(), out.raw.point_labels.end(), 0);
    }
    stats_.cluster_ms = ms_since(t0);
    t0 = Clock::now();
    for (std::size_t c = 0; c + 1 < offsets_.size(); ++c) {
      rem_.assign(members_.begin() + offsets_[c], members_.begin() + offsets_[c + 1]);
      // A compact cluster is a column unless it is a straight stretch long
      // enough for a wall (a piece of wall seen between parked cars, or a
      // square column seen on one face only). Either way it is also fitted:
      // a compact L is as often the corner of two walls as a column.
      if (cfg_.use_clustering && int(rem_.size()) >= cfg_.min_object_points) {
        const Eigen::AlignedBox2d box = box_of(rem_);
        if (is_compact(box) && !is_wall_stretch(rem_, box)) out.columns.push_back(object_of(box, rem_.size()));
      }
      fit_cluster(out);
    }
    stats_.fit_ms = ms_since(t0);
    return out;
  }

 private:
  // --- 1. voxel reduction (open addressing on the 64-bit cell key) -----------
  template <class T>
  void reduce(std::span<const Vec2<T>> in) {
    pts_.clear();
    voxel_of_.resize(in.size());
    for (std::size_t i = 0; i < in.size(); ++i) {
      BEVSTRUCT_CHECK(in[i].allFinite(), "RansacDetector: points_m[" << i << "] is not finite (" << in[i].x() << ", "
                                                                     << in[i].y() << ")");
      // Voxel keys hold 32 bits per axis.
      BEVSTRUCT_CHECK(cfg_.voxel_m <= 0.0 || std::max(std::abs(double(in[i].x())), std::abs(double(in[i].y()))) <
                                                 cfg_.voxel_m * 2.0e9,
                      "RansacDetector: points_m[" << i << "] = (" << in[i].x() << ", " << in[i].y()
                                                  << ") is too far from the sensor for voxel_m = " << cfg_.voxel_m);
    }
    if (cfg_.voxel_m <= 0.0) {
      for (std::size_t i = 0; i < in.size(); ++i) {
        pts_.emplace_back(double(in[i].x()), double(in[i].y()));
        voxel_of_[i] = std::uint32_t(i);
      }
      return;
    }
    std::size_t cap = 16;
    while (cap < 2 * in.size()) cap <<= 1;
    keys_.resize(cap);
    slot_.assign(cap, kEmpty);
    cnt_.clear();
    const double inv = 1.0 / cfg_.voxel_m;
    for (std::size_t i = 0; i < in.size(); ++i) {
      const std::int64_t cx = std::int64_t(std::floor(double(in[i].x()) * inv));
      const std::int64_t cy = std::int64_t(std::floor(double(in[i].y()) * inv));
      const std::uint64_t key = (std::uint64_t(cx) << 32) ^ (std::uint64_t(cy) & 0xffffffffULL);
      std::size_t h = std::size_t(mix(key)) & (cap - 1);
      while (slot_[h] != kEmpty && keys_[h] != key) h = (h + 1) & (cap - 1);
      if (slot_[h] == kEmpty) {
        keys_[h] = key;
        slot_[h] = std::uint32_t(pts_.size());
        pts_.emplace_back(0.0, 0.0);
        cnt_.push_back(0);
      }
      const std::uint32_t v = slot_[h];
      pts_[v] += Vec2d(double(in[i].x()), double(in[i].y()));
      ++cnt_[v];
      voxel_of_[i] = v;
    }
    for (std::size_t v = 0; v < pts_.size(); ++v) pts_[v] /= double(cnt_[v]);
  }
  static std::uint64_t mix(std::uint64_t z) {  // splitmix64 finaliser
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }

  // --- small objects -----------------------------------------------------------
  Eigen::AlignedBox2d box_of(const std::vector<std::uint32_t>& idx) const {
    Eigen::AlignedBox2d box;
    for (auto i : idx) box.extend(pts_[i]);
    return box;
  }
  bool is_compact(const Eigen::AlignedBox2d& box) const {
    return box.sizes().maxCoeff() <= 2.0 * cfg_.max_object_radius_m;
  }
  /// A straight stretch long enough for a wall: TLS rms orthogonal residual
  /// ≤ inlier_threshold_m / 2, box diagonal ≥ min_wall_length_m, ≥ min_inliers points.
  bool is_wall_stretch(const std::vector<std::uint32_t>& idx, const Eigen::AlignedBox2d& box) const {
    if (box.diagonal().norm() < cfg_.min_wall_length_m || int(idx.size()) < cfg_.min_inliers) return false;
    detail::Moments2 mo;
    const Vec2d ref = pts_[idx[0]];
    for (auto i : idx) mo.add(pts_[i].x() - ref.x(), pts_[i].y() - ref.y());
    const detail::TlsLine L = detail::fit_tls(mo);
    return L.ok && L.rms_m <= 0.5 * cfg_.inlier_threshold_m;
  }
  /// Centre and radius from the points' bounding box with the view-ray
  /// correction of column_from_box (a scan sees the near arc of a column).
  ColumnDetection object_of(const Eigen::AlignedBox2d& box, std::size_t n_points) const {
    const detail::ColumnBox cb = detail::column_from_box(box.min(), box.max(), 0.5 * cfg_.voxel_m);
    ColumnDetection c;
    c.center_m = cb.center_m;
    c.radius_m = cb.radius_m;
    c.score = std::min(1.0, double(n_points) / double(std::max(cfg_.min_object_points, 1) * 2));
    return c;
  }

  // --- 4–6. sequential RANSAC on rem_ ----------------------------------------------
  void fit_cluster(Detections& out) {
    const double thr = cfg_.inlier_threshold_m;
    const double log_fail = std::log(1.0 - cfg_.confidence);
    for (int line = 0; line < cfg_.max_lines_per_cluster && int(rem_.size()) >= cfg_.min_inliers; ++line) {
      const std::size_t m = rem_.size();
      std::uniform_int_distribution<std::size_t> pick(0, m - 1);
      int best = 0;
      Vec2d best_n(0, 1);
      double best_c = 0.0;
      long long needed = cfg_.max_iterations;
      for (long long it = 0; it < std::min<long long>(needed, cfg_.max_iterations); ++it) {
        const Vec2d& a = pts_[rem_[pick(rng_)]];
        const Vec2d& b = pts_[rem_[pick(rng_)]];
        const Vec2d d = b - a;
        const double len = d.norm();
        if (!(len > 1e-9)) continue;  // same point twice: a wasted draw, still counted
        const Vec2d n(-d.y() / len, d.x() / len);
        const double c = n.dot(a);
        int count = 0;
        for (auto i : rem_) count += std::abs(n.dot(pts_[i]) - c) <= thr;
        ++stats_.hypotheses;
        stats_.distance_evals += (long long)m;
        if (count > best) {
          best = count;
          best_n = n;
          best_c = c;
          const double w = double(best) / double(m);
          needed = w >= 1.0 ? 0
                            : (long long)std::min(double(cfg_.max_iterations), std::ceil(log_fail / std::log1p(-w * w)));
        }
      }
      if (best < cfg_.min_inliers) break;
      // TLS refinement: fit, re-select on the refined line, fit again.
      Vec2d n = best_n;
      double c = best_c;
      for (int pass = 0; pass < 2; ++pass) {
        detail::Moments2 mo;
        const Vec2d ref = pts_[rem_[0]];
        for (auto i : rem_)
          if (std::abs(n.dot(pts_[i]) - c) <= thr) mo.add(pts_[i].x() - ref.x(), pts_[i].y() - ref.y());
        const detail::TlsLine L = detail::fit_tls(mo);
        if (!L.ok) break;
        n = L.normal;
        c = n.dot(L.centroid + ref);
      }
      inl_.clear();
      keep_.clear();
      for (auto i : rem_) (std::abs(n.dot(pts_[i]) - c) <= thr ? inl_ : keep_).push_back(i);
      if (int(inl_.size()) < cfg_.min_inliers) {  // refinement drifted: take the hypothesis
        n = best_n;
        c = best_c;
        inl_.clear();
        keep_.clear();
        for (auto i : rem_) (std::abs(n.dot(pts_[i]) - c) <= thr ? inl_ : keep_).push_back(i);
      }
      emit_runs(n, out);
      rem_.swap(keep_);
    }
  }

  /// Splits inl_ along the line direction at gaps > max_gap_m; each run
  /// becomes a wall (refit by TLS) or, when short, is dropped.
  void emit_runs(const Vec2d& n, Detections& out) {
    const Vec2d t(n.y(), -n.x());
    proj_.clear();
    for (auto i : inl_) proj_.emplace_back(t.dot(pts_[i]), i);
    std::sort(proj_.begin(), proj_.end());
    std::size_t a = 0;
    for (std::size_t b = 1; b <= proj_.size(); ++b) {
      if (b < proj_.size() && proj_[b].first - proj_[b - 1].first <= cfg_.max_gap_m) continue;
      run_.clear();
      for (std::size_t k = a; k < b; ++k) run_.push_back(proj_[k].second);
      const double length = proj_[b - 1].first - proj_[a].first;
      a = b;
      if (length < cfg_.min_wall_length_m || int(run_.size()) < cfg_.min_inliers) continue;
      detail::Moments2 mo;
      const Vec2d ref = pts_[run_[0]];
      for (auto i : run_) mo.add(pts_[i].x() - ref.x(), pts_[i].y() - ref.y());
      const detail::TlsLine L = detail::fit_tls(mo);
      if (!L.ok) continue;
      const Vec2d c = L.centroid + ref;
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (auto i : run_) {
        const double s = L.direction.dot(pts_[i] - c);
        lo = std::min(lo, s);
        hi = std::max(hi, s);
      }
      WallDetection w;
      w.segment = Segment2d(c + lo * L.direction, c + hi * L.direction);
      w.support = int(run_.size());
      // Score: fraction of fill_bin_m bins along the wall that hold a point.
      const int nb = std::max(1, int(std::ceil((hi - lo) / cfg_.fill_bin_m)));
      bins_.assign(std::size_t(nb), 0);
      for (auto i : run_) {
        const int k = std::clamp(int((L.direction.dot(pts_[i] - c) - lo) / cfg_.fill_bin_m), 0, nb - 1);
        bins_[std::size_t(k)] = 1;
      }
      int occ = 0;
      for (auto v : bins_) occ += v;
      w.score = double(occ) / double(nb);
      out.walls.push_back(w);
    }
  }

  static constexpr std::uint32_t kEmpty = std::numeric_limits<std::uint32_t>::max();
  Config cfg_;
  Dbscan<Vec2d, L2Metric, PointGridQuery> dbscan_;
  DbscanResult db_;
  std::mt19937 rng_;
  RansacStats stats_;
  std::vector<Vec2d> pts_;
  std::vector<std::uint32_t> voxel_of_, slot_, cnt_, offsets_, cursor_, members_, rem_, inl_, keep_, run_;
  std::vector<std::uint64_t> keys_;
  std::vector<std::pair<double, std::uint32_t>> proj_;
  std::vector<std::uint8_t> bins_;
};

static_assert(Detector<RansacDetector>);

}  // namespace bevstruct
