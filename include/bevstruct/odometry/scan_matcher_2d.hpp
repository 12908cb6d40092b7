#pragma once
/// @file Poses for 2D laser scans that come without them: scan-to-map
/// point-to-line ICP (the method of Censi's PL-ICP, against a local map
/// rather than the previous scan).
///
/// Each scan (sensor frame, metres) is thinned to one point per voxel_m cell,
/// then registered against the local map, the points of recent keyframes in
/// the map frame (one per voxel_m cell):
///  1. **Prediction**: constant velocity, the last motion applied again.
///  2. **Gauss–Newton** on the point-to-line distances: each scan point, moved
///     by the current estimate, takes the nearest map point within
///     max_correspondence_m (a grid index of that cell size, 3 × 3 cells
///     searched) and the line through that map point's neighbours within
///     normal_radius_m (their principal axis; at least 3 of them, and a
///     neighbourhood that is line-like: smallest / largest scatter
///     eigenvalue ≤ max_planarity). Residual r = n · (R p + t − m), Huber
///     weight beyond huber_m. Small Levenberg damping keeps a corridor, which
///     fixes no position along its axis, from moving along it on noise.
///     Stops when the step is under convergence_m / convergence_rad or after
///     max_iterations.
///     A poor result (unmatched, or an RMS residual over recover_rms_m) is
///     retried from the prediction turned by ±recover_step_rad, ±2·step, …
///     up to ±recover_max_rad, and the start with the most inliers (|r| ≤
///     huber_m) wins: a fast turn that the constant-velocity prediction
///     misses, or a gap in the scans.
///  3. **Map update**: a scan whose pose moved more than keyframe_distance_m
///     or keyframe_angle_rad from the last keyframe is added; map points
///     farther than map_radius_m from the new keyframe are dropped.
/// A scan with fewer than min_correspondences matched points keeps the
/// predicted pose and is reported (ScanMatch2D::matched false); the caller
/// decides whether that is an error.
///
/// The first scan defines the map frame (identity pose). Deterministic: no
/// randomness, the output depends only on the input order. Buffers are
/// members and reused.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include <Eigen/Dense>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/grid_key.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Parameters of the 2D scan matcher.
struct ScanMatcher2DConfig {
  double voxel_m = 0.05;               ///< scan thinning and map cell [m], > 0
  double min_range_m = 0.1;            ///< scan points closer than this are dropped [m], ≥ 0
  double max_range_m = 30.0;           ///< and farther than this [m], > min_range_m
  double max_correspondence_m = 0.5;   ///< a scan point's map neighbour must be this close [m], > voxel_m
  double normal_radius_m = 0.20;       ///< neighbours of a map point that give its line [m], > voxel_m
  double max_planarity = 0.1;          ///< smallest / largest scatter eigenvalue of a usable neighbourhood, in (0, 1]
  double huber_m = 0.05;               ///< Huber threshold of the point-to-line residual [m], > 0
  int max_iterations = 30;             ///< Gauss–Newton iterations per scan, ≥ 1
  double convergence_m = 1e-4;         ///< stop when the translation step is below this [m]
  double convergence_rad = 1e-5;       ///< and the rotation step below this [rad]
  int min_correspondences = 20;        ///< fewer matched points: the scan keeps its prediction, ≥ 3
  double recover_rms_m = 0.05;         ///< an RMS residual over this starts the rotation search [m], > 0
  double recover_step_rad = 0.0873;    ///< the search's step (5°) [rad], > 0
  double recover_max_rad = 0.7854;     ///< and its largest turn (45°) [rad], ≥ 0 (0 = no search)
  double keyframe_distance_m = 0.20;   ///< a scan this far from the last keyframe is added to the map [m], ≥ 0
  double keyframe_angle_rad = 0.087;   ///< or turned this much [rad], ≥ 0
  double map_radius_m = 40.0;          ///< map points farther than this from the newest keyframe are dropped [m], > 0

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(voxel_m, "ScanMatcher2DConfig.voxel_m");
    check_non_negative(min_range_m, "ScanMatcher2DConfig.min_range_m");
    BEVSTRUCT_CHECK(std::isfinite(max_range_m) && max_range_m > min_range_m,
                    "ScanMatcher2DConfig.max_range_m must be > min_range_m, got " << max_range_m);
    BEVSTRUCT_CHECK(std::isfinite(max_correspondence_m) && max_correspondence_m > voxel_m,
                    "ScanMatcher2DConfig.max_correspondence_m must be > voxel_m, got " << max_correspondence_m);
    BEVSTRUCT_CHECK(std::isfinite(normal_radius_m) && normal_radius_m > voxel_m &&
                        normal_radius_m <= max_correspondence_m,
                    "ScanMatcher2DConfig.normal_radius_m must be > voxel_m and <= max_correspondence_m (the "
                    "neighbour index's cell), got " << normal_radius_m);
    BEVSTRUCT_CHECK(std::isfinite(max_planarity) && max_planarity > 0 && max_planarity <= 1,
                    "ScanMatcher2DConfig.max_planarity must be in (0, 1], got " << max_planarity);
    check_positive(huber_m, "ScanMatcher2DConfig.huber_m");
    BEVSTRUCT_CHECK(max_iterations >= 1 && max_iterations <= 1000,
                    "ScanMatcher2DConfig.max_iterations must be in [1, 1000], got " << max_iterations);
    check_non_negative(convergence_m, "ScanMatcher2DConfig.convergence_m");
    check_non_negative(convergence_rad, "ScanMatcher2DConfig.convergence_rad");
    BEVSTRUCT_CHECK(min_correspondences >= 3,
                    "ScanMatcher2DConfig.min_correspondences must be >= 3, got " << min_correspondences);
    check_positive(recover_rms_m, "ScanMatcher2DConfig.recover_rms_m");
    check_positive(recover_step_rad, "ScanMatcher2DConfig.recover_step_rad");
    BEVSTRUCT_CHECK(std::isfinite(recover_max_rad) && recover_max_rad >= 0 && recover_max_rad <= 3.1416,
                    "ScanMatcher2DConfig.recover_max_rad must be in [0, pi], got " << recover_max_rad);
    check_non_negative(keyframe_distance_m, "ScanMatcher2DConfig.keyframe_distance_m");
    check_non_negative(keyframe_angle_rad, "ScanMatcher2DConfig.keyframe_angle_rad");
    check_positive(map_radius_m, "ScanMatcher2DConfig.map_radius_m");
  }
};

/// The result of registering one scan.
struct ScanMatch2D {
  SE2d T_map_sensor;        ///< the scan's pose in the map frame
  bool matched = false;     ///< false: too few correspondences, the pose is the prediction
  bool keyframe = false;    ///< the scan was added to the map
  int iterations = 0;       ///< Gauss–Newton iterations run
  int correspondences = 0;  ///< matched scan points in the last iteration
  int inliers = 0;          ///< of those, the ones with |residual| ≤ huber_m
  bool recovered = false;   ///< the pose came from the rotation search
  double rms_m = 0.0;       ///< RMS point-to-line residual of the matched points [m]
};

/// The 2D scan matcher (see the file comment). Not thread-safe.
class ScanMatcher2D {
 public:
  using Config = ScanMatcher2DConfig;
  ScanMatcher2D() = default;
  explicit ScanMatcher2D(const Config& cfg) : cfg_((cfg.validate(), cfg)) {}
  const Config& config() const { return cfg_; }

  /// Forgets the map and the motion; the next scan is the map frame's origin.
  void reset() {
    voxels_.clear();
    map_.clear();
    index_.clear();
    line_state_.clear();
    scans_ = 0;
    last_ = prev_ = keyframe_ = SE2d();
  }
  /// Scans registered since the last reset.
  int scans() const { return scans_; }
  /// Points in the local map.
  std::size_t map_size() const { return map_.size(); }

  /// Registers one scan (sensor frame [m]). Throws bevstruct::Error on a
  /// non-finite point (naming its index) and on a first scan with fewer than
  /// min_correspondences points in range (no map can be started from it).
  ScanMatch2D run(std::span<const Vec2f> scan) {
    thin(scan);
    ScanMatch2D out;
    if (scans_ == 0) {
      BEVSTRUCT_CHECK(int(pts_.size()) >= cfg_.min_correspondences,
                      "ScanMatcher2D: the first scan has " << pts_.size() << " points in range after thinning, "
                                                           << "fewer than min_correspondences ("
                                                           << cfg_.min_correspondences << "): no map to start from");
      out.T_map_sensor = SE2d();
      out.matched = out.keyframe = true;
      insert(out.T_map_sensor);
      keyframe_ = prev_ = last_ = out.T_map_sensor;
      ++scans_;
      return out;
    }
    // Constant velocity: the last motion, applied again.
    const SE2d motion = prev_.inverse() * last_;
    SE2d T = last_ * motion;  // after the first scan prev_ == last_: no motion yet
    const SE2d predicted = T;
    solve(T, out);
    if ((!out.matched || out.rms_m > cfg_.recover_rms_m) && cfg_.recover_max_rad > 0) {
      const int steps = int(std::floor(cfg_.recover_max_rad / cfg_.recover_step_rad + 1e-9));
      for (int k = 1; k <= steps; ++k)
        for (const int sign : {1, -1}) {
          SE2d Tk(predicted.x_m, predicted.y_m, predicted.yaw_rad + sign * k * cfg_.recover_step_rad);
          ScanMatch2D rk;
          solve(Tk, rk);
          if (rk.matched && (!out.matched || rk.inliers > out.inliers)) {
            rk.recovered = true;
            out = rk;
            T = Tk;
          }
        }
    }
    if (!out.matched) T = predicted;
    out.T_map_sensor = T;
    prev_ = last_;
    last_ = T;
    const SE2d d = keyframe_.inverse() * T;
    if (out.matched && (std::hypot(d.x_m, d.y_m) > cfg_.keyframe_distance_m ||
                        std::abs(d.yaw_rad) > cfg_.keyframe_angle_rad)) {
      insert(T);
      keyframe_ = T;
      out.keyframe = true;
    }
    ++scans_;
    return out;
  }

 private:
  // One point per voxel of the scan, in range (first point of a voxel kept).
  void thin(std::span<const Vec2f> scan) {
    pts_.clear();
    seen_.clear();
    const double inv = 1.0 / cfg_.voxel_m;
    const double r0 = cfg_.min_range_m * cfg_.min_range_m, r1 = cfg_.max_range_m * cfg_.max_range_m;
    for (std::size_t i = 0; i < scan.size(); ++i) {
      const Vec2f& p = scan[i];
      BEVSTRUCT_CHECK(p.allFinite(), "ScanMatcher2D: scan point " << i << " is not finite");
      const double rr = double(p.x()) * p.x() + double(p.y()) * p.y();
      if (rr < r0 || rr > r1) continue;
      if (seen_.insert(grid_cell_key(p.x(), p.y(), inv)).second) pts_.emplace_back(p.x(), p.y());
    }
  }

  // Adds the thinned scan at pose T to the map, drops far points, rebuilds the index.
  void insert(const SE2d& T) {
    const double inv = 1.0 / cfg_.voxel_m;
    for (const Vec2d& p : pts_) {
      const Vec2d q = T * p;
      voxels_.try_emplace(grid_cell_key(q.x(), q.y(), inv), q);
    }
    const Vec2d c = T.translation();
    const double r2 = cfg_.map_radius_m * cfg_.map_radius_m;
    std::erase_if(voxels_, [&](const auto& kv) { return (kv.second - c).squaredNorm() > r2; });
    // The map in key order, so that the index (and so the result) does not
    // depend on the hash map's iteration order.
    keyed_.clear();
    keyed_.reserve(voxels_.size());
    for (const auto& kv : voxels_) keyed_.emplace_back(kv.first, kv.second);
    std::sort(keyed_.begin(), keyed_.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    map_.clear();
    index_.clear();
    const double cinv = 1.0 / cfg_.max_correspondence_m;
    for (const auto& kv : keyed_) {
      index_[grid_cell_key(kv.second.x(), kv.second.y(), cinv)].push_back(std::uint32_t(map_.size()));
      map_.push_back(kv.second);
    }
    line_state_.assign(map_.size(), 0);
    normals_.resize(map_.size());
  }

  // Map points within radius r of q (r ≤ the index cell), into near_.
  void neighbours(const Vec2d& q, double r) {
    near_.clear();
    const double cinv = 1.0 / cfg_.max_correspondence_m;
    const std::int32_t cx = grid_cell_of(q.x(), cinv), cy = grid_cell_of(q.y(), cinv);
    const double r2 = r * r;
    for (std::int32_t dx = -1; dx <= 1; ++dx)
      for (std::int32_t dy = -1; dy <= 1; ++dy) {
        const auto it = index_.find(grid_cell_pack(cx + dx, cy + dy));
        if (it == index_.end()) continue;
        for (const std::uint32_t k : it->second)
          if ((map_[k] - q).squaredNorm() <= r2) near_.push_back(k);
      }
  }

  // The line through map point k's neighbourhood: false when too few or not
  // line-like. Cached per map point until the map changes.
  bool line_at(std::uint32_t k, Vec2d& normal) {
    if (line_state_[k] != 0) {
      normal = normals_[k];
      return line_state_[k] == 1;
    }
    line_state_[k] = 2;
    const Vec2d m = map_[k];
    neighbours(m, cfg_.normal_radius_m);
    if (near_.size() < 3) return false;
    Vec2d mean = Vec2d::Zero();
    for (const std::uint32_t k : near_) mean += map_[k];
    mean /= double(near_.size());
    Mat2<double> C = Mat2<double>::Zero();
    for (const std::uint32_t k : near_) {
      const Vec2d d = map_[k] - mean;
      C += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Mat2<double>> es(C);
    const Vec2d ev = es.eigenvalues();  // ascending
    if (!(ev(1) > 0) || ev(0) > cfg_.max_planarity * ev(1)) return false;
    normal = normals_[k] = es.eigenvectors().col(0);
    line_state_[k] = 1;
    return true;
  }

  void solve(SE2d& T, ScanMatch2D& out) {
    for (int it = 0; it < cfg_.max_iterations; ++it) {
      out.iterations = it + 1;
      const Mat2<double> R = T.rotation();
      const Vec2d t = T.translation();
      Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
      Eigen::Vector3d g = Eigen::Vector3d::Zero();
      int n = 0, inl = 0;
      double sq = 0.0;
      for (const Vec2d& p : pts_) {
        const Vec2d q = R * p + t;
        neighbours(q, cfg_.max_correspondence_m);
        if (near_.empty()) continue;
        std::uint32_t best = near_[0];
        for (const std::uint32_t k : near_)
          if ((map_[k] - q).squaredNorm() < (map_[best] - q).squaredNorm()) best = k;
        const Vec2d m = map_[best];
        Vec2d nrm;
        if (!line_at(best, nrm)) continue;
        const double r = nrm.dot(q - m);
        const Vec2d dq(-(R(1, 0) * p.x() + R(1, 1) * p.y()), R(0, 0) * p.x() + R(0, 1) * p.y());  // ∂q/∂yaw
        const Eigen::Vector3d J(nrm.x(), nrm.y(), nrm.dot(dq));
        const double w = std::abs(r) <= cfg_.huber_m ? 1.0 : cfg_.huber_m / std::abs(r);
        H += w * J * J.transpose();
        g += w * r * J;
        sq += r * r;
        ++n;
        inl += std::abs(r) <= cfg_.huber_m;
      }
      out.correspondences = n;
      out.inliers = inl;
      out.rms_m = n > 0 ? std::sqrt(sq / n) : 0.0;
      if (n < cfg_.min_correspondences) {
        out.matched = false;
        return;
      }
      out.matched = true;
      H.diagonal().array() += 1e-6 * std::max(1.0, H.trace());
      const Eigen::Vector3d step = H.ldlt().solve(-g);
      if (!step.allFinite()) {
        out.matched = false;
        return;
      }
      T = SE2d(T.x_m + step(0), T.y_m + step(1), T.yaw_rad + step(2));
      if (std::hypot(step(0), step(1)) < cfg_.convergence_m && std::abs(step(2)) < cfg_.convergence_rad) return;
    }
  }

  Config cfg_{};
  int scans_ = 0;
  SE2d last_{}, prev_{}, keyframe_{};
  std::unordered_map<std::uint64_t, Vec2d> voxels_;  // the map: one point per voxel
  std::vector<std::pair<std::uint64_t, Vec2d>> keyed_;
  std::vector<Vec2d> map_;
  std::vector<std::uint8_t> line_state_;  // per map point: 0 not computed, 1 line, 2 not line-like
  std::vector<Vec2d> normals_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> index_;  // cells of max_correspondence_m
  std::vector<Vec2d> pts_;
  std::unordered_set<std::uint64_t> seen_;
  std::vector<std::uint32_t> near_;
};

}  // namespace bevstruct
