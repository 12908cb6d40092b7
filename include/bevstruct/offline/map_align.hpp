#pragma once
/// @file SE(2) between two maps of one place from their walls alone (the
/// offset of two scans of a room, each mapped on its own): a point p of map 2
/// is R(yaw)·p + (x, y) in map 1.
///
///  1. **Yaw**: θ₁, θ₂ = the length-weighted dominant Manhattan direction of
///     each map, dominant_direction() of postprocess/manhattan.hpp (the
///     pipeline's one definition: histogram of α mod π/2, then the circular
///     mean of 4α near the peak; θ ∈ [0, π/2)). Since the directions are only
///     known mod π/2, the four candidates yaw_k = wrap_π(θ₁ − θ₂ + k·π/2),
///     k = 0..3, are all tried and the best score wins (the first on a tie).
///  2. **Shift** for one candidate: map 2's walls rotated by yaw_k; for each of
///     the two dominant normals n of map 1 (cos θ₁, sin θ₁) and (−sin θ₁,
///     cos θ₁), the walls of both maps whose direction is within
///     angle_tol_rad of ⟂ n (|d·n| / |d| < sin angle_tol_rad) are reduced to
///     their offsets o = n·midpoint. Every pair (i of map 1, j of map 2)
///     proposes δ = o1_i − o2_j; its score is the length of map 2's walls j'
///     with some o1 within tol_m of o2_j' + δ. The best δ (the first in
///     (i, j) order on a tie) adds δ·n to the shift and its score to the
///     candidate's. Along a normal without such walls in both maps the shift
///     stays 0 (unobservable: a corridor's walls say nothing along it).
///  3. **Score** = matched length / total wall length of map 2, in [0, 2]
///     (a wall can match along both normals only when angle_tol is wide).
/// Cost: O(K1·K2·K2·log K1) per normal for K1, K2 walls along it.

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/postprocess/manhattan.hpp"

namespace bevstruct {

/// Parameters of WallAligner.
struct WallAlignConfig {
  double tol_m = 0.05;                          ///< offsets this close match [m], > 0
  double angle_tol_rad = deg2rad(5.0);          ///< a wall this close to ⟂ n counts along n [rad], in (0, π/4]
  int histogram_bins = 90;                      ///< bins of dominant_direction over [0, π/2), ≥ 4
  double refine_window_rad = deg2rad(5.0);      ///< its refinement window [rad], in (0, π/4]
  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(tol_m, "WallAlignConfig.tol_m");
    BEVSTRUCT_CHECK(std::isfinite(angle_tol_rad) && angle_tol_rad > 0 && angle_tol_rad <= kPi<double> / 4,
                    "WallAlignConfig.angle_tol_rad must be in (0, pi/4], got " << angle_tol_rad);
    BEVSTRUCT_CHECK(histogram_bins >= 4 && histogram_bins <= 100000,
                    "WallAlignConfig.histogram_bins must be in [4, 100000], got " << histogram_bins);
    BEVSTRUCT_CHECK(std::isfinite(refine_window_rad) && refine_window_rad > 0 && refine_window_rad <= kPi<double> / 4,
                    "WallAlignConfig.refine_window_rad must be in (0, pi/4], got " << refine_window_rad);
  }
};

/// SE(2) of map 2 in map 1's frame and how much of map 2 it explains.
struct WallOffset {
  double x_m = 0, y_m = 0;  ///< translation [m]
  double yaw_rad = 0;       ///< rotation [rad], in (−π, π]
  double score = 0;         ///< matched length share of map 2 (see the file comment)
};

/// Length-weighted dominant Manhattan direction of segments, θ ∈ [0, π/2)
/// (dominant_direction of their direction angles, weights = lengths); NaN
/// when every segment has zero length.
inline double dominant_wall_direction(std::span<const Segment2d> walls, int bins = 90,
                                      double refine_window_rad = deg2rad(5.0)) {
  std::vector<double> a, w;
  a.reserve(walls.size());
  w.reserve(walls.size());
  for (const auto& s : walls) {
    const Vec2d d = s.p2 - s.p1;
    a.push_back(std::atan2(d.y(), d.x()));
    w.push_back(s.length());
  }
  return dominant_direction(a, w, bins, refine_window_rad);
}

/// Estimates the SE(2) between two maps (see the file comment). Reuses its
/// buffers; one per thread.
class WallAligner {
 public:
  explicit WallAligner(const WallAlignConfig& cfg = {}) : cfg_(cfg) { cfg_.validate(); }
  const WallAlignConfig& config() const { return cfg_; }

  /// Throws bevstruct::Error when a map has no walls, a non-finite end, or
  /// only zero-length walls.
  WallOffset run(std::span<const Segment2d> w1, std::span<const Segment2d> w2) {
    BEVSTRUCT_CHECK(!w1.empty() && !w2.empty(), "wall_offset: both maps need walls");
    check_map(w1, 1);
    const double th1 = dominant_wall_direction(w1, cfg_.histogram_bins, cfg_.refine_window_rad);
    const double th2 = dominant_wall_direction(w2, cfg_.histogram_bins, cfg_.refine_window_rad);
    const double total = check_map(w2, 2);
    const Vec2d normals[2] = {Vec2d(std::cos(th1), std::sin(th1)), Vec2d(-std::sin(th1), std::cos(th1))};
    const double sin_tol = std::sin(cfg_.angle_tol_rad);
    // Map 1's offsets along each normal do not depend on the yaw candidate.
    for (int i = 0; i < 2; ++i) {
      offsets(w1, normals[i], sin_tol, o1_[i], nullptr);
      sorted1_[i] = o1_[i];
      std::sort(sorted1_[i].begin(), sorted1_[i].end());
    }
    WallOffset best;
    bool have = false;
    for (int k = 0; k < 4; ++k) {
      const double yaw = wrap_to_pi(th1 - th2 + k * kPi<double> / 2);
      const SE2d R(0.0, 0.0, yaw);
      rotated_.clear();
      for (const auto& w : w2) rotated_.push_back(transform(R, w));
      Vec2d t = Vec2d::Zero();
      double score = 0;
      for (int i = 0; i < 2; ++i) {
        const Vec2d& n = normals[i];
        offsets(rotated_, n, sin_tol, o2_, &l2_);
        if (o1_[i].empty() || o2_.empty()) continue;
        double best_sc = -1, best_d = 0;
        for (double oi : o1_[i])
          for (double oj : o2_) {
            const double dlt = oi - oj;
            const double sc = matched_length(sorted1_[i], dlt);
            if (sc > best_sc) {
              best_sc = sc;
              best_d = dlt;
            }
          }
        t += best_d * n;
        score += best_sc;
      }
      const WallOffset r{t.x(), t.y(), yaw, score / total};
      if (!have || r.score > best.score) {
        best = r;
        have = true;
      }
    }
    return best;
  }

 private:
  // Checks a map; returns its total wall length.
  static double check_map(std::span<const Segment2d> w, int which) {
    double total = 0;
    for (std::size_t i = 0; i < w.size(); ++i) {
      BEVSTRUCT_CHECK(w[i].p1.allFinite() && w[i].p2.allFinite(),
                      "wall_offset: wall " << i << " of map " << which << " has a non-finite end");
      total += w[i].length();
    }
    BEVSTRUCT_CHECK(total > 0, "wall_offset: every wall of map " << which << " has zero length");
    return total;
  }
  /// Offsets n·midpoint (and, when `len` is given, lengths) of the walls
  /// whose direction is within the tolerance of ⟂ n.
  static void offsets(std::span<const Segment2d> walls, const Vec2d& n, double sin_tol, std::vector<double>& o,
                      std::vector<double>* len) {
    o.clear();
    if (len) len->clear();
    for (const auto& w : walls) {
      const Vec2d d = w.p2 - w.p1;
      const double L = w.length();
      if (std::abs(d.dot(n)) / std::max(L, 1e-9) >= sin_tol) continue;
      o.push_back(w.midpoint().dot(n));
      if (len) len->push_back(L);
    }
  }
  /// Length of map 2's walls j with some map-1 offset (`sorted1`, ascending)
  /// within tol_m of o2_j + dlt.
  double matched_length(const std::vector<double>& sorted1, double dlt) const {
    double sum = 0;
    for (std::size_t j = 0; j < o2_.size(); ++j) {
      const double x = o2_[j] + dlt;
      // |x − o| is monotone on either side of x, so the nearest offset is a neighbour in sorted order
      const auto it = std::lower_bound(sorted1.begin(), sorted1.end(), x);
      bool hit = it != sorted1.end() && std::abs(x - *it) <= cfg_.tol_m;
      if (!hit && it != sorted1.begin()) hit = std::abs(x - *(it - 1)) <= cfg_.tol_m;
      if (hit) sum += l2_[j];
    }
    return sum;
  }

  WallAlignConfig cfg_;
  std::vector<Segment2d> rotated_;
  std::vector<double> o1_[2], sorted1_[2];  // map 1's offsets along each normal, as found and sorted
  std::vector<double> o2_, l2_;             // map 2's (rotated) offsets and lengths along the current normal
};

/// One-shot form of WallAligner::run.
inline WallOffset wall_offset(std::span<const Segment2d> w1, std::span<const Segment2d> w2,
                              const WallAlignConfig& cfg = {}) {
  WallAligner a(cfg);
  return a.run(w1, w2);
}

}  // namespace bevstruct
