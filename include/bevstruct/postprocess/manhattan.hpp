#pragma once
/// @file Manhattan optimiser: dominant direction, snapping and corner closure.
/// Works on the map's output, or on any vector of elements with a
/// `PolarSegmentd line` (ManhattanElement): the optional members hits and
/// segment are used and kept up to date when the element has them. Can be
/// switched off. It merges nothing: duplicate walls are merged once, by the
/// tracker (GlobalMapConfig.merge_*), and snapping never adds walls.
///
/// 1. Dominant direction θ₀ ∈ [0, π/2): histogram of α mod π/2 weighted by
///    wᵢ = lengthᵢ · hitsᵢ (smoothed [1 2 1], circular), then refined by the
///    circular mean of 4α over the walls within the window of the peak:
///      θ₀ = ¼ atan2(Σ wᵢ sin 4αᵢ, Σ wᵢ cos 4αᵢ)   (mod π/2)
/// 2. Snapping: δ = wrap₉₀(α − θ₀) ∈ (−π/4, π/4]; a wall with |δ| ≤ τ_snap is
///    rotated by −δ about its midpoint (length and midpoint kept). Walls with
///    |δ| > τ_snap (a 45° wall, the facets of a curved façade) keep their angle.
/// 3. Corner closure: for near-perpendicular pairs (|Δθ − π/2| ≤ τ_c) whose
///    endpoints are within g_c, both endpoints move to the lines' intersection;
///    an endpoint within g_c of the other wall's interior is moved onto it (T).

#include <algorithm>
#include <concepts>
#include <cmath>
#include <limits>
#include <span>
#include <utility>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/collinear.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/detail/segment_grid.hpp"
#include "bevstruct/map/structural_map.hpp"

namespace bevstruct {

/// Parameters of the Manhattan optimiser.
struct ManhattanConfig {
  bool enabled = true;                            ///< false = leave the walls untouched
  int histogram_bins = 90;                        ///< bins over [0, π/2)
  double snap_tolerance_rad = deg2rad(5.0);       ///< τ_snap: walls within this of an axis are snapped [rad]
  double refine_window_rad = deg2rad(5.0);        ///< walls within this of the peak refine θ₀ [rad]
  bool close_corners = true;                      ///< move near-corner endpoints onto the intersection
  double corner_max_gap_m = 0.40;                 ///< g_c: endpoint distance for a corner [m]
  double corner_angle_tolerance_rad = deg2rad(10.0);  ///< τ_c: allowed deviation from perpendicular [rad]

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(histogram_bins >= 4 && histogram_bins <= 100000,
                    "ManhattanConfig.histogram_bins must be in [4, 100000], got " << histogram_bins);
    BEVSTRUCT_CHECK(std::isfinite(snap_tolerance_rad) && snap_tolerance_rad >= 0 && snap_tolerance_rad < kPi<double> / 4,
                    "ManhattanConfig.snap_tolerance_rad must be in [0, pi/4), got " << snap_tolerance_rad);
    BEVSTRUCT_CHECK(std::isfinite(refine_window_rad) && refine_window_rad > 0 && refine_window_rad <= kPi<double> / 4,
                    "ManhattanConfig.refine_window_rad must be in (0, pi/4], got " << refine_window_rad);
    check_non_negative(corner_max_gap_m, "ManhattanConfig.corner_max_gap_m");
    BEVSTRUCT_CHECK(std::isfinite(corner_angle_tolerance_rad) && corner_angle_tolerance_rad >= 0 &&
                        corner_angle_tolerance_rad < kPi<double> / 4,
                    "ManhattanConfig.corner_angle_tolerance_rad must be in [0, pi/4), got " << corner_angle_tolerance_rad);
  }
};

/// What the optimiser did.
struct ManhattanResult {
  double dominant_angle_rad = std::numeric_limits<double>::quiet_NaN();  ///< θ₀ ∈ [0, π/2), NaN without walls
  int snapped = 0;          ///< walls rotated onto an axis
  int corners_closed = 0;   ///< endpoints moved onto an intersection
};

/// Wraps an angle to (−π/4, π/4] (the residual to the nearest axis of a Manhattan frame).
inline double wrap_to_quarter(double a) {
  const double q = kPi<double> / 2;
  double r = a - q * std::round(a / q);
  if (r <= -q / 2) r += q;
  if (r > q / 2) r -= q;
  return r;
}

/// Dominant Manhattan direction θ₀ ∈ [0, π/2) of walls (α, weight); NaN when the weights sum to 0.
inline double dominant_direction(std::span<const double> alpha_rad, std::span<const double> weight, int bins,
                                 double refine_window_rad) {
  BEVSTRUCT_CHECK(alpha_rad.size() == weight.size(), "dominant_direction: " << alpha_rad.size() << " angles but "
                                                                             << weight.size() << " weights");
  BEVSTRUCT_CHECK(bins >= 4, "dominant_direction: bins must be >= 4, got " << bins);
  const double q = kPi<double> / 2;
  std::vector<double> h(bins, 0.0);
  double total = 0;
  for (std::size_t i = 0; i < alpha_rad.size(); ++i) {
    if (!(weight[i] > 0)) continue;
    double m = std::fmod(alpha_rad[i], q);
    if (m < 0) m += q;
    int b = std::min(bins - 1, int(m / q * bins));
    h[b] += weight[i];
    total += weight[i];
  }
  if (!(total > 0)) return std::numeric_limits<double>::quiet_NaN();
  int best = 0;
  double best_v = -1;
  for (int b = 0; b < bins; ++b) {
    const double v = h[(b + bins - 1) % bins] + 2 * h[b] + h[(b + 1) % bins];
    if (v > best_v) {
      best_v = v;
      best = b;
    }
  }
  const double peak = (best + 0.5) * q / bins;
  const double window = std::max(refine_window_rad, q / bins);
  double s = 0, c = 0;
  for (std::size_t i = 0; i < alpha_rad.size(); ++i) {
    if (!(weight[i] > 0) || std::abs(wrap_to_quarter(alpha_rad[i] - peak)) > window) continue;
    s += weight[i] * std::sin(4 * alpha_rad[i]);
    c += weight[i] * std::cos(4 * alpha_rad[i]);
  }
  double th = (s == 0 && c == 0) ? peak : 0.25 * std::atan2(s, c);
  th = std::fmod(th, q);
  if (th < 0) th += q;
  if (th >= q) th -= q;
  return th;
}

/// Rotates a segment by −wrap₉₀(α − θ₀) about its midpoint when that residual is
/// within `tol_rad`; returns true when it snapped.
inline bool snap_to_axes(PolarSegmentd& line, double theta0_rad, double tol_rad) {
  const double delta = wrap_to_quarter(line.alpha - theta0_rad);
  if (std::abs(delta) > tol_rad) return false;
  const Segment2d e = line.to_segment();
  const Vec2d mid = e.midpoint();
  const double half = 0.5 * e.length();
  const double a = line.alpha - delta;
  const Vec2d t(-std::sin(a), std::cos(a)), n(std::cos(a), std::sin(a));
  const double dm = t.dot(mid);
  line = PolarSegmentd::canonical(a, n.dot(mid), dm - half, dm + half);
  return true;
}

/// An element the optimiser can work on: a wall with its map-frame line.
template <class W>
concept ManhattanElement = std::movable<W> && requires(W w) {
  { w.line } -> std::convertible_to<PolarSegmentd>;
};

namespace detail {
// The optional members of a ManhattanElement, with what an element without them means.
template <class W>
int manhattan_hits(const W& w) {
  if constexpr (requires { w.hits; }) return std::max(1, int(w.hits));
  else return 1;
}
}  // namespace detail

/// The Manhattan optimiser stage.
class ManhattanOptimizer {
 public:
  using Config = ManhattanConfig;
  ManhattanOptimizer() = default;
  explicit ManhattanOptimizer(const ManhattanConfig& cfg) : cfg_(cfg) { cfg_.validate(); }
  const ManhattanConfig& config() const { return cfg_; }

  /// Optimises `walls` in place (map frame). Keeps `segment` = `line.to_segment()`
  /// where the element has one. With `enabled == false` only θ₀ is computed.
  /// A wall's weight is its length × max(1, hits) (hits = 1 without that member).
  template <ManhattanElement W>
  ManhattanResult run(std::vector<W>& walls) {
    ManhattanResult res;
    alpha_.clear();
    weight_.clear();
    for (const auto& w : walls) {
      alpha_.push_back(w.line.alpha);
      weight_.push_back(w.line.length() * detail::manhattan_hits(w));
    }
    res.dominant_angle_rad = dominant_direction(alpha_, weight_, cfg_.histogram_bins, cfg_.refine_window_rad);
    if (!cfg_.enabled || walls.empty()) return res;
    for (auto& w : walls)
      if (snap_to_axes(w.line, res.dominant_angle_rad, cfg_.snap_tolerance_rad)) ++res.snapped;
    if (cfg_.close_corners) close_corners(walls, res);
    if constexpr (requires(W w) { w.segment = w.line.to_segment(); })
      for (auto& w : walls) w.segment = w.line.to_segment();
    return res;
  }

 private:
  // Moves endpoint e (0 = d1, 1 = d2) of `w` to point x on its line; false if it would flip the extent.
  static bool move_end(PolarSegmentd& w, int e, const Vec2d& x) {
    const double d = w.project(x);
    if (e == 0 ? d >= w.d2 : d <= w.d1) return false;
    (e == 0 ? w.d1 : w.d2) = d;
    return true;
  }

  template <class W>
  void close_corners(std::vector<W>& walls, ManhattanResult& res) {
    const int n = int(walls.size());
    const double g = cfg_.corner_max_gap_m;
    const double perp_tol = cfg_.corner_angle_tolerance_rad;
    grid_.reset(std::max(1.0, 2 * g));
    for (int i = 0; i < n; ++i) grid_.set(i, walls[i].line.to_segment());
    for (int i = 0; i < n; ++i) {
      for (int e = 0; e < 2; ++e) {
        const Segment2d si = walls[i].line.to_segment();
        const Vec2d pe = e == 0 ? si.p1 : si.p2;
        near_.clear();
        grid_.query(pe - Vec2d::Constant(g), pe + Vec2d::Constant(g), near_);
        for (int j : near_) {
          if (j == i) continue;
          PolarSegmentd& a = walls[i].line;
          PolarSegmentd& b = walls[j].line;
          if (std::abs(line_angle_diff(a.alpha, b.alpha) - kPi<double> / 2) > perp_tol) continue;
          const Segment2d sj = b.to_segment();
          if (point_segment_distance(pe, sj) > g) continue;
          Vec2d x;
          if (!intersect_lines(a, b, x) || (x - pe).norm() > g) continue;
          // The other wall's nearest endpoint moves too when it is within g of x (an L corner);
          // otherwise x must lie on its interior (a T junction) and only pe moves.
          const double dq1 = (sj.p1 - x).norm(), dq2 = (sj.p2 - x).norm();
          const int f = dq1 <= dq2 ? 0 : 1;
          const double dq = std::min(dq1, dq2);
          const double u = b.project(x);
          if (dq > g && (u < b.d1 || u > b.d2)) continue;
          if ((x - pe).norm() < 1e-12 && (dq > g || dq < 1e-12)) continue;  // already closed
          PolarSegmentd a2 = a, b2 = b;
          if (!move_end(a2, e, x)) continue;
          if (dq <= g && !move_end(b2, f, x)) continue;
          a = a2;
          b = b2;
          ++res.corners_closed;
          grid_.set(i, a.to_segment());
          grid_.set(j, b.to_segment());
          break;
        }
      }
    }
  }

  ManhattanConfig cfg_{};
  detail::SegmentGrid grid_;
  std::vector<double> alpha_, weight_;
  std::vector<int> near_;
};

}  // namespace bevstruct
