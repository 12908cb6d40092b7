#pragma once
/// @file The clutter filter: withholds walls whose height evidence says they
/// are furniture or vehicles (the structure stops short of what the sensor
/// could see there), and spreads that verdict to an object's flanks.

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/structural_map.hpp"
#include "bevstruct/postprocess/detail/withhold.hpp"
#include "bevstruct/map/evidence.hpp"

namespace bevstruct {

/// Withholds low clutter (parked cars, benches, desks) from the output map
/// using the walls' summed height evidence (height/height_stage.hpp): a wall
/// whose low length is ≥ min_low_m and whose tall length is < max_tall_fraction
/// of tall + low goes to StructuralMap::clutter_ids. Without height evidence
/// (PipelineConfig::height off, 2D scans) nothing is withheld: the height
/// stage's switch is the filter's (height.enabled). When the
/// evidence holds a height memory, a wall's low length also counts the length of it that lies
/// over places the height memory (height/height_memory.hpp)
/// holds as low, when that is at least memory_min_fraction of the wall: a parked car seen from far while the reach-top
/// filter dropped it, then mapped as a wall from close up.
struct ClutterConfig {
  double min_low_m = 0.75;          ///< summed low length (over the frames measured) needed to withhold [m]
  double max_tall_fraction = 0.25;  ///< a wall with this share of tall evidence or more is kept
  double memory_min_fraction = 0.5; ///< the remembered low length counts only when it covers this share of
                                    ///< the wall (a car face, not a wall with a bench against part of it)
  /// Spreads the verdict over an object's outline: a wall with no tall
  /// evidence (tall_m == 0), at most corner_max_length_m long, that meets a
  /// wall withheld with a firm verdict (low_m ≥ corner_min_low_m) corner to
  /// corner (an end of each within corner_gap_m) at more than
  /// corner_min_angle_rad is withheld too. It catches the flank of a car
  /// parked in a row: seen only from close into the gap between two cars,
  /// where no view tells a car from a wall, while the car's front, seen from
  /// the aisle, is low. corner_gap_m = 0 turns it off.
  double corner_gap_m = 0.30;          ///< end-to-end distance of a corner [m], ≥ 0 (0 = off)
  double corner_min_low_m = 1.5;       ///< low length a withheld wall needs to spread its verdict [m], ≥ 0
  double corner_max_length_m = 5.0;    ///< longer walls are never withheld this way [m], ≥ 0
  double corner_min_angle_rad = 0.7854;  ///< smallest angle between the two walls at the corner [rad], in [0, π/2]
  void validate() const {
    check_non_negative(corner_gap_m, "ClutterConfig.corner_gap_m");
    check_non_negative(corner_max_length_m, "ClutterConfig.corner_max_length_m");
    check_non_negative(corner_min_low_m, "ClutterConfig.corner_min_low_m");
    BEVSTRUCT_CHECK(std::isfinite(corner_min_angle_rad) && corner_min_angle_rad >= 0 && corner_min_angle_rad <= 1.5707963267948966,
                    "ClutterConfig.corner_min_angle_rad must be in [0, pi/2], got " << corner_min_angle_rad);
    check_non_negative(min_low_m, "ClutterConfig.min_low_m");
    BEVSTRUCT_CHECK(std::isfinite(max_tall_fraction) && max_tall_fraction >= 0 && max_tall_fraction <= 1,
                    "ClutterConfig.max_tall_fraction must be in [0, 1], got " << max_tall_fraction);
    BEVSTRUCT_CHECK(std::isfinite(memory_min_fraction) && memory_min_fraction >= 0 && memory_min_fraction <= 1,
                    "ClutterConfig.memory_min_fraction must be in [0, 1], got " << memory_min_fraction);
  }
};

/// The clutter filter stage.
class ClutterFilter {
 public:
  using Config = ClutterConfig;
  ClutterFilter() = default;
  /// Validates and keeps the config.
  explicit ClutterFilter(const ClutterConfig& cfg) : cfg_(cfg) { cfg_.validate(); }
  const ClutterConfig& config() const { return cfg_; }

  /// Moves the walls of `m` whose height evidence says low clutter to
  /// m.clutter_ids (sorted). With a height memory in `ev`, a wall's low_m first
  /// gains the remembered low length under it (when that covers
  /// memory_min_fraction of the wall); the map's walls carry that sum.
  StructuralMap run(StructuralMap m, const MapEvidence& ev = {}) {
    const ClutterConfig& c = cfg_;
    if (ev.height_memory)
      for (MapWall& w : m.walls) {
        const double mem = ev.height_memory->low_length(w.segment);
        if (mem > 0 && mem >= c.memory_min_fraction * w.segment.length()) w.low_m += mem;
      }
    firm_.clear();
    detail::withhold_walls(m.walls, m.clutter_ids, [&](std::size_t, const MapWall& w) {
      const bool low = w.low_m > 0 && w.low_m >= c.min_low_m && w.tall_m < c.max_tall_fraction * (w.tall_m + w.low_m);
      if (low && w.low_m >= c.corner_min_low_m) firm_.push_back(w.segment);
      return low;
    });
    if (c.corner_gap_m > 0 && !firm_.empty()) {
      // Corner spreading, one pass from the firmly low walls (the walls it
      // withholds do not spread further: O(walls × firm sources)).
      const double gap2 = c.corner_gap_m * c.corner_gap_m, min_sin = std::sin(c.corner_min_angle_rad);
      const auto corner = [&](const Segment2d& a, const Segment2d& b) {
        const double la = a.length(), lb = b.length();
        if (!(la > 0) || !(lb > 0)) return false;
        const Vec2d ta = (a.p2 - a.p1) / la, tb = (b.p2 - b.p1) / lb;
        if (std::abs(ta.x() * tb.y() - ta.y() * tb.x()) < min_sin) return false;
        const std::array<Vec2d, 2> ea{a.p1, a.p2}, eb{b.p1, b.p2};
        for (const Vec2d& p : ea)
          for (const Vec2d& q : eb)
            if ((p - q).squaredNorm() <= gap2) return true;
        return false;
      };
      detail::withhold_walls(m.walls, m.clutter_ids, [&](std::size_t, const MapWall& w) {
        if (w.tall_m > 0 || w.segment.length() > c.corner_max_length_m) return false;
        for (const Segment2d& s : firm_)
          if (corner(w.segment, s)) return true;
        return false;
      });
    }
    std::sort(m.clutter_ids.begin(), m.clutter_ids.end());
    return m;
  }

 private:
  ClutterConfig cfg_{};
  std::vector<Segment2d> firm_;  // the firmly low walls' segments (reused)
};

}  // namespace bevstruct
