#pragma once
/// @file The hidden-stretch trimmer: cuts from the output map the end
/// stretches of walls that no place the sensor has been could see directly.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/structural_map.hpp"
#include "bevstruct/postprocess/detail/withhold.hpp"
#include "bevstruct/map/evidence.hpp"

namespace bevstruct {

/// Trims from the output map the stretches of a wall that could only have been
/// seen through several other mapped walls (a mirror image in a glass pane that
/// continues a real wall beyond the building's outer wall, collinear with it,
/// so the whole-wall glass-mirror test cannot take it apart). The tracker keeps
/// the places the sensor has been (MapEvidence::observers, one per
/// GlobalMapConfig::observer_cell_m cell). From a wall's
/// end inwards, every step_m, a stretch is hidden when the sight line from
/// every kept place within the visibility range crosses ≥ min_walls_crossed
/// other mapped walls (one may be the glass itself: a room seen through glass
/// crosses one). A crossing closer than end_margin_m to an end of the crossed
/// wall (a corner) or than near_margin_m to the stretch does not count. Only
/// the ends are trimmed (a wall is never split); a wall left shorter than
/// min_length_m is withheld with the mirror images (StructuralMap::reflection_ids).
/// Cost per run(): per wall end, samples × kept places × walls until a
/// sample is seen (usually the first).
struct HiddenStretchConfig {
  bool enabled = true;          ///< false = keep every stretch
  int min_walls_crossed = 2;    ///< mapped walls a sight line must cross to hide a stretch, ≥ 1
  double step_m = 0.10;         ///< sampling step from each end [m], > 0
  double end_margin_m = 0.10;   ///< crossings this close to the crossed wall's ends do not count [m], ≥ 0
  double near_margin_m = 0.20;  ///< crossings this close to the stretch do not count [m], ≥ 0
  double min_length_m = 0.30;   ///< a wall trimmed below this is withheld [m], ≥ 0
  void validate() const {
    BEVSTRUCT_CHECK(min_walls_crossed >= 1 && min_walls_crossed <= 100,
                    "HiddenStretchConfig.min_walls_crossed must be in [1, 100], got " << min_walls_crossed);
    check_positive(step_m, "HiddenStretchConfig.step_m");
    check_non_negative(end_margin_m, "HiddenStretchConfig.end_margin_m");
    check_non_negative(near_margin_m, "HiddenStretchConfig.near_margin_m");
    check_non_negative(min_length_m, "HiddenStretchConfig.min_length_m");
  }
};

/// The hidden-stretch trimmer stage.
class HiddenStretchTrimmer {
 public:
  using Config = HiddenStretchConfig;
  HiddenStretchTrimmer() = default;
  /// Validates and keeps the config.
  explicit HiddenStretchTrimmer(const HiddenStretchConfig& cfg) : cfg_(cfg) { cfg_.validate(); }
  const HiddenStretchConfig& config() const { return cfg_; }

  /// Trims the hidden end stretches of m.walls, seen from ev.observers within
  /// ev.visibility_range_m; a wall left shorter than min_length_m moves to
  /// m.reflection_ids (sorted).
  StructuralMap run(StructuralMap m, const MapEvidence& ev) {
    const HiddenStretchConfig& h = cfg_;
    if (!h.enabled || ev.observers.empty() || int(m.walls.size()) < h.min_walls_crossed + 1) return m;
    // Walls the sight line from o to p crosses, not counting crossings near an end of the crossed
    // wall or near p, nor wall `self`.
    auto crossings = [&](const Vec2d& o, const Vec2d& p, std::size_t self) {
      const Vec2d r = p - o;
      const double rl = r.norm();
      int n = 0;
      for (std::size_t j = 0; j < m.walls.size() && n < h.min_walls_crossed; ++j) {
        if (j == self) continue;
        const Segment2d& v = m.walls[j].segment;
        const Vec2d s = v.p2 - v.p1;
        const double sl = s.norm(), den = r.x() * s.y() - r.y() * s.x();
        if (!(sl > 2 * h.end_margin_m) || std::abs(den) < 1e-12 * rl * sl) continue;  // short or parallel
        const Vec2d q = v.p1 - o;
        const double t = (q.x() * s.y() - q.y() * s.x()) / den;  // along the sight line, 0 … 1
        const double u = (q.x() * r.y() - q.y() * r.x()) / den;  // along v, 0 … 1
        if (t > 0 && t * rl < rl - h.near_margin_m && u * sl >= h.end_margin_m && u * sl <= sl - h.end_margin_m) ++n;
      }
      return n;
    };
    const double range2 = ev.visibility_range_m * ev.visibility_range_m;
    auto hidden = [&](const Vec2d& p, std::size_t self) {  // no kept place in range sees p through fewer walls
      bool any = false;  // at least one place within range
      for (const Vec2d& o : ev.observers) {
        if ((o - p).squaredNorm() > range2) continue;
        any = true;
        if (crossings(o, p, self) < h.min_walls_crossed) return false;
      }
      return any;
    };
    // First every wall's kept extent against the untrimmed map, then the edits.
    hidden_extent_.assign(m.walls.size(), Vec2d(0, -1));  // (lo, hi) along p1 → p2; hi < 0 = untouched
    for (std::size_t i = 0; i < m.walls.size(); ++i) {
      const MapWall& w = m.walls[i];
      const double len = w.segment.length();
      if (!(len > 0) || !std::isfinite(len)) continue;
      const int n = int(std::min(std::floor(len / h.step_m), 1e6));
      const Vec2d a = w.segment.p1, d = (w.segment.p2 - w.segment.p1) / len;
      double lo = 0, hi = len;
      for (int s = 0; s <= n && hidden(a + d * (s * h.step_m), i); ++s) lo = std::min(len, (s + 1) * h.step_m);
      for (int s = 0; s <= n && hi > lo && hidden(a + d * (len - s * h.step_m), i); ++s)
        hi = std::max(lo, len - (s + 1) * h.step_m);
      if (lo > 0 || hi < len) hidden_extent_[i] = Vec2d(lo, hi);
    }
    detail::withhold_walls(m.walls, m.reflection_ids, [&](std::size_t i, MapWall& w) {
      const Vec2d e = hidden_extent_[i];
      if (e.y() < 0) return false;
      if (e.y() - e.x() < std::max(h.min_length_m, 1e-9)) return true;
      detail::keep_extent(w, w.segment.p1, (w.segment.p2 - w.segment.p1) / w.segment.length(), e.x(), e.y());
      return false;
    });
    std::sort(m.reflection_ids.begin(), m.reflection_ids.end());
    return m;
  }

 private:
  HiddenStretchConfig cfg_{};
  std::vector<Vec2d> hidden_extent_;  // per wall (lo, hi) kept along p1 → p2 (reused)
};

}  // namespace bevstruct
