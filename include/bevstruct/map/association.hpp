#pragma once
/// @file Data association between one frame's walls (already in the map
/// frame) and the map's walls: a gated matching score and two assignment
/// policies.
///
/// Score of a measured segment m against a map wall w (both polar, map frame):
///   e_d = max(|n_w·p1(m) − ρ_w|, |n_w·p2(m) − ρ_w|) / τ_d      perpendicular distance, endpoints → line
///   e_θ = Δθ(m, w) / τ_θ                                         undirected angle, line_angle_diff
///   o   = |[a, b] ∩ [d1_w, d2_w]| / min(b − a, d2_w − d1_w)      overlap ratio along w, [a, b] = m projected on w
///   e_o = (1 − o) / (1 − τ_o)
/// The pair is gated out unless e_d ≤ 1, e_θ ≤ 1 and o ≥ τ_o. Its cost is
///   C = (e_d + e_θ + e_o) / 3 ∈ [0, 1].
///
/// Policies, over a cost matrix whose gated entries are +∞, with a per-row
/// "no match" cost c₀:
///  - greedy (the method's): take the cheapest remaining pair (C < c₀) while
///    both ends are free — fast, but a cheap pair can steal the only partner
///    of another row;
///  - optimal: the assignment minimising Σ matched C + c₀ · #unmatched rows,
///    solved exactly by the Hungarian algorithm on the n × (k + n) matrix
///    [C | c₀ I] (the extra columns are "no match" slots, one per row).

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// How measured elements are paired with map elements.
enum class AssociationPolicy {
  kGreedy = 0,     ///< cheapest pair first (the method's)
  kHungarian = 1,  ///< optimal one-to-one assignment with "no match" costs
};

/// "greedy" / "hungarian".
inline const char* to_string(AssociationPolicy p) { return p == AssociationPolicy::kGreedy ? "greedy" : "hungarian"; }

/// Gates and policy of wall association.
struct AssociationConfig {
  double max_perpendicular_m = 0.30;  ///< τ_d: gate on the endpoint → line distance [m]
  double max_angle_rad = deg2rad(10.0);  ///< τ_θ: gate on the undirected angle [rad]
  double min_overlap_ratio = 0.10;    ///< τ_o: gate on the overlap ratio, in [0, 1)
  double no_match_cost = 1.0;         ///< c₀: cost of leaving a measurement unmatched (C ∈ [0, 1])
  AssociationPolicy policy = AssociationPolicy::kHungarian;  ///< assignment policy
  double column_max_distance_m = 0.30;  ///< gate on the column centre distance [m]

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(max_perpendicular_m, "AssociationConfig.max_perpendicular_m");
    BEVSTRUCT_CHECK(std::isfinite(max_angle_rad) && max_angle_rad > 0 && max_angle_rad <= kPi<double> / 2,
                    "AssociationConfig.max_angle_rad must be in (0, pi/2], got " << max_angle_rad);
    BEVSTRUCT_CHECK(std::isfinite(min_overlap_ratio) && min_overlap_ratio >= 0 && min_overlap_ratio < 1,
                    "AssociationConfig.min_overlap_ratio must be in [0, 1), got " << min_overlap_ratio);
    check_positive(no_match_cost, "AssociationConfig.no_match_cost");
    check_positive(column_max_distance_m, "AssociationConfig.column_max_distance_m");
  }
};

/// The parts of a wall matching score.
struct WallMatchScore {
  double perpendicular_m = 0;  ///< max endpoint → line distance [m]
  double angle_rad = 0;        ///< undirected angle [rad], [0, π/2]
  double overlap_ratio = 0;    ///< overlap along the map wall, [0, 1]
  double cost = std::numeric_limits<double>::infinity();  ///< C ∈ [0, 1], +∞ when gated
  bool gated() const { return !std::isfinite(cost); }     ///< true when a gate rejected the pair
};

namespace detail {
/// overlap_ratio of the endpoints e of m on w, whose direction is t_w.
inline double overlap_ratio(const Segment2d& e, const Vec2d& t_w, const PolarSegmentd& w) {
  double a = t_w.dot(e.p1), b = t_w.dot(e.p2);
  if (a > b) std::swap(a, b);
  const double inter = std::min(b, w.d2) - std::max(a, w.d1);
  const double shortest = std::min(b - a, w.d2 - w.d1);
  if (inter <= 0 || shortest <= 0) return 0.0;
  return std::min(1.0, inter / shortest);
}
}  // namespace detail

/// Overlap ratio of segment m projected on the line of w: |[a,b] ∩ [d1,d2]| / min lengths, in [0, 1].
inline double overlap_ratio(const PolarSegmentd& m, const PolarSegmentd& w) {
  return detail::overlap_ratio(m.to_segment(), w.direction(), w);
}

/// Gated matching score of a measured wall `m`, whose endpoints `e` are
/// m.to_segment() (computed once by a caller that scores m against many map
/// walls), against a map wall `w` (map frame).
inline WallMatchScore wall_match_score(const PolarSegmentd& m, const Segment2d& e, const PolarSegmentd& w,
                                       const AssociationConfig& cfg) {
  WallMatchScore s;
  s.angle_rad = line_angle_diff(m.alpha, w.alpha);
  const Vec2d n_w = w.normal(), t_w(-n_w.y(), n_w.x());  // w.direction(); the trigonometry once per pair
  s.perpendicular_m = std::max(std::abs(n_w.dot(e.p1) - w.rho), std::abs(n_w.dot(e.p2) - w.rho));
  s.overlap_ratio = detail::overlap_ratio(e, t_w, w);
  const double ed = s.perpendicular_m / cfg.max_perpendicular_m;
  const double et = s.angle_rad / cfg.max_angle_rad;
  if (ed > 1.0 || et > 1.0 || s.overlap_ratio < cfg.min_overlap_ratio) return s;  // cost stays +∞
  const double eo = (1.0 - s.overlap_ratio) / (1.0 - cfg.min_overlap_ratio);
  s.cost = (ed + et + eo) / 3.0;
  return s;
}

/// Gated matching score of a measured wall `m` against a map wall `w` (map frame).
inline WallMatchScore wall_match_score(const PolarSegmentd& m, const PolarSegmentd& w, const AssociationConfig& cfg) {
  return wall_match_score(m, m.to_segment(), w, cfg);
}

/// A dense row-major cost matrix (rows = measurements, cols = map elements);
/// +∞ marks a gated pair. The buffer is kept between frames.
struct CostMatrix {
  int rows = 0, cols = 0;
  std::vector<double> data;
  /// Resizes to r × c filled with +∞ (keeps capacity).
  void reset(int r, int c) {
    BEVSTRUCT_ASSERT(r >= 0 && c >= 0);
    rows = r;
    cols = c;
    data.assign(std::size_t(r) * std::size_t(c), std::numeric_limits<double>::infinity());
  }
  double& operator()(int r, int c) { return data[std::size_t(r) * cols + c]; }
  double operator()(int r, int c) const { return data[std::size_t(r) * cols + c]; }
};

/// Result of an assignment: row → column (−1 = no match) and the objective
/// Σ matched C + c₀ · #unmatched rows.
struct Assignment {
  std::vector<int> row_to_col;
  double total_cost = 0.0;
  int matched = 0;
};

/// Greedy and Hungarian assignment with reusable work buffers.
class Assigner {
 public:
  /// Cheapest-first greedy assignment (pairs with C ≥ c₀ are never taken).
  const Assignment& greedy(const CostMatrix& C, double no_match_cost) {
    pairs_.clear();
    for (int r = 0; r < C.rows; ++r)
      for (int c = 0; c < C.cols; ++c)
        if (C(r, c) < no_match_cost) pairs_.push_back({C(r, c), r, c});
    std::sort(pairs_.begin(), pairs_.end(), [](const Pair& a, const Pair& b) {
      return a.cost != b.cost ? a.cost < b.cost : (a.r != b.r ? a.r < b.r : a.c < b.c);
    });
    out_.row_to_col.assign(C.rows, -1);
    col_used_.assign(C.cols, 0);
    for (const Pair& p : pairs_) {
      if (out_.row_to_col[p.r] >= 0 || col_used_[p.c]) continue;
      out_.row_to_col[p.r] = p.c;
      col_used_[p.c] = 1;
    }
    finish(C, no_match_cost);
    return out_;
  }

  /// Optimal assignment (Hungarian / Kuhn–Munkres with potentials, O(n²(k+n)))
  /// of the n × (k + n) matrix [C | c₀ I]; gated entries are never chosen.
  const Assignment& hungarian(const CostMatrix& C, double no_match_cost) {
    const int n = C.rows, k = C.cols, m = k + n;
    out_.row_to_col.assign(n, -1);
    if (n == 0) {
      finish(C, no_match_cost);
      return out_;
    }
    // A finite stand-in for +∞ that no feasible assignment reaches.
    const double big = (no_match_cost + 1.0) * double(n + 1) * 4.0;
    auto a = [&](int i, int j) -> double {  // 1-based
      if (j <= k) {
        const double v = C(i - 1, j - 1);
        return std::isfinite(v) ? v : big;
      }
      return (j - k == i) ? no_match_cost : big;
    };
    const double inf = std::numeric_limits<double>::infinity();
    u_.assign(n + 1, 0.0);
    v_.assign(m + 1, 0.0);
    p_.assign(m + 1, 0);
    way_.assign(m + 1, 0);
    for (int i = 1; i <= n; ++i) {
      p_[0] = i;
      int j0 = 0;
      minv_.assign(m + 1, inf);
      used_.assign(m + 1, 0);
      do {
        used_[j0] = 1;
        const int i0 = p_[j0];
        double delta = inf;
        int j1 = 0;
        for (int j = 1; j <= m; ++j) {
          if (used_[j]) continue;
          const double cur = a(i0, j) - u_[i0] - v_[j];
          if (cur < minv_[j]) {
            minv_[j] = cur;
            way_[j] = j0;
          }
          if (minv_[j] < delta) {
            delta = minv_[j];
            j1 = j;
          }
        }
        for (int j = 0; j <= m; ++j) {
          if (used_[j]) {
            u_[p_[j]] += delta;
            v_[j] -= delta;
          } else {
            minv_[j] -= delta;
          }
        }
        j0 = j1;
      } while (p_[j0] != 0);
      do {
        const int j1 = way_[j0];
        p_[j0] = p_[j1];
        j0 = j1;
      } while (j0);
    }
    for (int j = 1; j <= k; ++j)
      if (p_[j] != 0 && std::isfinite(C(p_[j] - 1, j - 1))) out_.row_to_col[p_[j] - 1] = j - 1;
    finish(C, no_match_cost);
    return out_;
  }

  /// Dispatches on the policy.
  const Assignment& assign(AssociationPolicy policy, const CostMatrix& C, double no_match_cost) {
    return policy == AssociationPolicy::kGreedy ? greedy(C, no_match_cost) : hungarian(C, no_match_cost);
  }

 private:
  struct Pair {
    double cost;
    int r, c;
  };
  void finish(const CostMatrix& C, double no_match_cost) {
    out_.total_cost = 0;
    out_.matched = 0;
    for (int r = 0; r < C.rows; ++r) {
      const int c = out_.row_to_col[r];
      if (c >= 0) {
        out_.total_cost += C(r, c);
        ++out_.matched;
      } else {
        out_.total_cost += no_match_cost;
      }
    }
  }
  Assignment out_;
  std::vector<Pair> pairs_;
  std::vector<char> col_used_, used_;
  std::vector<double> u_, v_, minv_;
  std::vector<int> p_, way_;
};

}  // namespace bevstruct
