#pragma once
/// @file Mirror phantoms behind glass: finds the map walls that are reflections
/// of other map walls in a glass pane, so the output map can withhold them.
///
/// A LiDAR ray that a glass pane G mirrors specularly and that then hits a real
/// wall W returns at the full path length along the *original* direction: the
/// point lands at W's mirror image across G's plane, behind the glass. Such
/// points form a phantom wall P that is as straight, stable and tall as W, so
/// no single-frame detector or life-cycle rule rejects it. The geometry does:
///
///   P is a reflection when there are map walls G and W (≠ P, ≠ each other) with
///   1. G between the sensor and P: the sight line from o (a sensor position
///      from which P was seen) to P's midpoint crosses G's
///      line within G's extent (± glass_margin_m), and P's midpoint lies more
///      than distance_m behind G's line — something seen through G, so G is
///      transparent; and G is the *first* such wall along the sight line (a
///      ray is mirrored by the first pane it meets; a wall behind the glass
///      is not a mirror for the walls behind it);
///   2. W on the sensor's side of G;
///   3. P's mirror image P' = reflect_G(P) lies on W: line angle within
///      angle_rad, P' midpoint within distance_m of W's line, and at least
///      min_overlap of P' length overlapping W along W;
///   4. P is not on W's own line (same angle and distance gates). A wall
///      perpendicular to the glass mirrors onto its own line, so a real wall
///      that runs on past the pane would otherwise look like the phantom of
///      its other part.
///
/// A wall may come with several observers (global fusion passes the mean sensor
/// position of its frames and the one from which it was seen closest); it is a
/// phantom only when the test holds from each of them. A real wall is usually
/// seen directly from somewhere (its closest view), a phantom never is.
///
/// A real wall behind glass that happens to lie exactly on the mirror image of
/// a wall in front (a perfectly symmetric layout) is withheld too: that is the
/// price of the test, and why it can be switched off (ReflectionConfig::enabled).
/// Walls without an observer (inserted with GlobalMapper::insert_wall, or read
/// from a map.json without observer fields) are never judged.
///
/// Cost: one SegmentGrid over the walls; per wall and observer one query along
/// its sight line and one around its mirror image in the first pane. O(n·k) for
/// n walls with k neighbours per query, not O(n³).

#include <cmath>
#include <limits>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/detail/segment_grid.hpp"
#include "bevstruct/map/structural_map.hpp"
#include "bevstruct/postprocess/detail/withhold.hpp"

namespace bevstruct {

/// Parameters of the mirror-phantom test (see the file comment).
struct ReflectionConfig {
  bool enabled = true;                  ///< withhold walls that mirror another wall in a glass pane
  double angle_rad = deg2rad(3.0);      ///< P' ↔ W line angle gate [rad], in (0, π/4)
  double distance_m = 0.15;             ///< P' midpoint ↔ W line gate, and the least depth of P behind G [m], > 0
  double min_overlap = 0.5;             ///< least share of P' length overlapping W along W, in (0, 1]
  double glass_margin_m = 0.30;         ///< the sight line may cross G's line this far beyond G's ends [m], ≥ 0
  double index_cell_m = 2.0;            ///< cell of the spatial index [m], > 0

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(angle_rad) && angle_rad > 0 && angle_rad < kPi<double> / 4,
                    "ReflectionConfig.angle_rad must be in (0, pi/4), got " << angle_rad);
    BEVSTRUCT_CHECK(std::isfinite(distance_m) && distance_m > 0, "ReflectionConfig.distance_m must be > 0, got " << distance_m);
    BEVSTRUCT_CHECK(std::isfinite(min_overlap) && min_overlap > 0 && min_overlap <= 1,
                    "ReflectionConfig.min_overlap must be in (0, 1], got " << min_overlap);
    BEVSTRUCT_CHECK(std::isfinite(glass_margin_m) && glass_margin_m >= 0,
                    "ReflectionConfig.glass_margin_m must be >= 0, got " << glass_margin_m);
    BEVSTRUCT_CHECK(std::isfinite(index_cell_m) && index_cell_m > 0,
                    "ReflectionConfig.index_cell_m must be > 0, got " << index_cell_m);
  }
};

/// One wall withheld as a mirror image.
struct ReflectionMatch {
  int phantom = -1;  ///< index of P in the input
  int glass = -1;    ///< index of G
  int source = -1;   ///< index of W
};

/// Finds mirror phantoms among `walls` (map frame) seen from `observer_m`
/// (one per wall; a non-finite observer = unknown, never judged) and, when
/// `second_observer_m` is not empty (one per wall), also from there (a
/// non-finite second observer is skipped). Reusable buffers live in the
/// object; not thread-safe, one per thread.
class ReflectionFilter {
 public:
  using Config = ReflectionConfig;
  explicit ReflectionFilter(const ReflectionConfig& cfg = {}) : cfg_(cfg) { cfg_.validate(); }
  const ReflectionConfig& config() const { return cfg_; }

  /// The phantoms, in input order (each phantom once). Returns nothing when disabled.
  std::vector<ReflectionMatch> run(const std::vector<PolarSegmentd>& walls, const std::vector<Vec2d>& observer_m,
                                   const std::vector<Vec2d>& second_observer_m = {}) {
    BEVSTRUCT_CHECK(walls.size() == observer_m.size(), "ReflectionFilter.run: " << walls.size() << " walls but "
                                                                                 << observer_m.size() << " observers");
    BEVSTRUCT_CHECK(second_observer_m.empty() || second_observer_m.size() == walls.size(),
                    "ReflectionFilter.run: " << walls.size() << " walls but " << second_observer_m.size()
                                             << " second observers");
    std::vector<ReflectionMatch> out;
    if (!cfg_.enabled || walls.size() < 3) return out;
    grid_.reset(cfg_.index_cell_m);
    segs_.resize(walls.size());
    for (std::size_t i = 0; i < walls.size(); ++i) {
      segs_[i] = walls[i].to_segment();
      if (segs_[i].is_finite()) grid_.set(int(i), segs_[i]);
    }
    for (std::size_t p = 0; p < walls.size(); ++p) {
      if (!observer_m[p].allFinite() || !segs_[p].is_finite()) continue;
      const ReflectionMatch r = test(walls, int(p), observer_m[p]);
      if (r.phantom < 0) continue;
      if (!second_observer_m.empty() && second_observer_m[p].allFinite() &&
          test(walls, int(p), second_observer_m[p]).phantom < 0)
        continue;
      out.push_back(r);
    }
    return out;
  }

  /// The map stage: moves the walls of `m` that mirror another wall in a glass
  /// pane (seen from their mean and nearest observers) to m.reflection_ids.
  StructuralMap run(StructuralMap m) {
    if (!cfg_.enabled || m.walls.size() < 3) return m;
    lines_.clear();
    observers_.clear();
    nearest_.clear();
    for (const auto& w : m.walls) {
      lines_.push_back(w.line);
      observers_.push_back(w.observer_m);
      nearest_.push_back(w.nearest_observer_m);
    }
    const auto found = run(lines_, observers_, nearest_);
    if (found.empty()) return m;
    drop_.assign(m.walls.size(), 0);
    for (const auto& r : found) drop_[r.phantom] = 1;
    detail::withhold_walls(m.walls, m.reflection_ids, [&](std::size_t i, const MapWall&) { return drop_[i] != 0; });
    return m;
  }

  /// Conditions 1–3 for wall p seen from o: the match, or phantom = −1.
  ReflectionMatch test(const std::vector<PolarSegmentd>& walls, int p, const Vec2d& o) {
    const Vec2d mp = segs_[p].midpoint();
    glass_.clear();
    grid_.query_segment(Segment2d(o, mp), cfg_.glass_margin_m, glass_);
    int first = -1;
    double u_first = std::numeric_limits<double>::infinity();
    for (int g : glass_) {
      if (g == p) continue;
      const double u = crossing(walls[g], o, mp);
      if (u < u_first || (u == u_first && g < first)) {
        u_first = u;
        first = g;
      }
    }
    if (first < 0) return {};
    const int w = source_of(walls, p, first, observer_side(walls[first], o));
    return w >= 0 ? ReflectionMatch{p, first, w} : ReflectionMatch{};
  }

  /// Where the sight line o → m crosses the line of g, as a fraction u ∈ (0, 1) of
  /// the way, when condition 1 holds for g (m more than distance_m behind g, the
  /// crossing within g's extent ± glass_margin_m); +∞ otherwise.
  double crossing(const PolarSegmentd& g, const Vec2d& o, const Vec2d& m) const {
    const double so = g.signed_distance(o), sm = g.signed_distance(m);
    if (!(so * sm < 0) || std::abs(sm) <= cfg_.distance_m) return std::numeric_limits<double>::infinity();
    const double u = so / (so - sm);
    const double t = g.project(o + u * (m - o));
    if (t < g.d1 - cfg_.glass_margin_m || t > g.d2 + cfg_.glass_margin_m) return std::numeric_limits<double>::infinity();
    return u;
  }

  /// Mirror image of point q across the line of `g`: q − 2 (n·q − ρ) n.
  static Vec2d mirror(const PolarSegmentd& g, const Vec2d& q) { return q - 2.0 * g.signed_distance(q) * g.normal(); }

 private:
  std::vector<PolarSegmentd> lines_;  // run(StructuralMap)'s inputs (reused)
  std::vector<Vec2d> observers_, nearest_;
  std::vector<char> drop_;
  static double observer_side(const PolarSegmentd& g, const Vec2d& o) { return g.signed_distance(o); }

  // Index of the wall W that P mirrors in G, or −1 (conditions 2–4 of the file comment);
  // `so` is the observer's signed distance to G.
  int source_of(const std::vector<PolarSegmentd>& walls, int p, int g, double so) {
    const PolarSegmentd& G = walls[g];
    const Segment2d img(mirror(G, segs_[p].p1), mirror(G, segs_[p].p2));
    const double len = img.length();
    if (!(len > 0)) return -1;
    const Vec2d mi = img.midpoint();
    src_.clear();
    grid_.query_segment(img, cfg_.distance_m, src_);
    for (int w : src_) {
      if (w == p || w == g) continue;
      const PolarSegmentd& W = walls[w];
      if (G.signed_distance(segs_[w].midpoint()) * so <= 0) continue;  // W must be on the sensor's side
      if (line_angle_diff(img, segs_[w]) > cfg_.angle_rad) continue;
      if (point_line_distance(mi, W) > cfg_.distance_m) continue;
      if (line_angle_diff(segs_[p], segs_[w]) <= cfg_.angle_rad &&
          point_line_distance(segs_[p].midpoint(), W) <= cfg_.distance_m)
        continue;  // condition 4: P is collinear with W
      const double a = W.project(img.p1), b = W.project(img.p2);
      const double ov = std::min(std::max(a, b), W.d2) - std::max(std::min(a, b), W.d1);
      if (ov >= cfg_.min_overlap * len) return w;
    }
    return -1;
  }

  ReflectionConfig cfg_{};
  detail::SegmentGrid grid_;
  std::vector<Segment2d> segs_;
  std::vector<int> glass_, src_;
};

}  // namespace bevstruct
