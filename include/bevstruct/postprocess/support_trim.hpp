#pragma once
/// @file The support trimmer: cuts from the output map the end stretches of
/// walls that no return lies beside.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/grid_key.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/evidence.hpp"
#include "bevstruct/map/free_space.hpp"
#include "bevstruct/map/structural_map.hpp"
#include "bevstruct/postprocess/detail/withhold.hpp"

namespace bevstruct {

/// Trims each wall's ends back to where returns lie beside it. The evidence
/// is the free-space grid's hit cells (map/free_space.hpp, FreeSpaceGrid::hit:
/// the cells the nearest return of a bearing bin landed in, whether or not a
/// later frame saw them free, so that a wall's cells that pose jitter put
/// inside a later frame's free polygon still count), accumulated over the
/// whole run in the map frame. From each end inwards, every step_m, a sample
/// is supported when the centre of a hit cell
/// lies within tol_m of one of the wall's faces (the line, or the faces at
/// ±thickness/2 of a wall seen from both sides) and within along_m of the
/// sample along the wall; the end moves to the first supported sample. A wall
/// is never split, and without a free-space grid nothing is trimmed. A wall
/// left shorter than min_length_m is withheld (StructuralMap::unsupported_ids),
/// and so is one whose supported samples between its new ends make up less
/// than min_supported_share of them (a chord across a curved wall touches the
/// returns only where it crosses them; 0 = off, the default).
///
/// What it removes: the overshoot of a wall whose tracked extent a few
/// detections carried past the structure (a chord across a curved wall, a line
/// continued through a doorway to a stub), which the real-log measure counts
/// as unsupported length. What it can cost: a wall end hidden behind
/// something nearer in every frame (the occupied cells are the nearest return
/// per bearing), such as a wall behind a desk.
/// Cost per run(): per wall end, the samples walked × the cells within
/// (along_m, tol_m) of a sample; one hash lookup per cell.
struct SupportTrimConfig {
  bool enabled = true;           ///< false = keep every stretch
  double tol_m = 0.05;           ///< a hit cell's centre this close to a face [m], > 0
  double along_m = 0.15;         ///< ... and this close to the sample along the wall [m], ≥ 0
  double step_m = 0.05;          ///< sampling step from each end [m], > 0
  double min_length_m = 0.30;    ///< a wall trimmed below this is withheld [m], ≥ 0
  double min_supported_share = 0.0;  ///< a wall with fewer supported samples than this share is withheld, [0, 1]; 0 = off
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(tol_m) && tol_m > 0 && tol_m <= 1,
                    "SupportTrimConfig.tol_m must be in (0, 1] m, got " << tol_m);
    BEVSTRUCT_CHECK(std::isfinite(along_m) && along_m >= 0 && along_m <= 2,
                    "SupportTrimConfig.along_m must be in [0, 2] m, got " << along_m);
    BEVSTRUCT_CHECK(std::isfinite(step_m) && step_m >= 0.005 && step_m <= 1,
                    "SupportTrimConfig.step_m must be in [0.005, 1] m, got " << step_m);
    check_non_negative(min_length_m, "SupportTrimConfig.min_length_m");
    BEVSTRUCT_CHECK(std::isfinite(min_supported_share) && min_supported_share >= 0 && min_supported_share <= 1,
                    "SupportTrimConfig.min_supported_share must be in [0, 1], got " << min_supported_share);
  }
};

/// The support trimmer stage.
class SupportTrimmer {
 public:
  using Config = SupportTrimConfig;
  SupportTrimmer() = default;
  /// Validates and keeps the config.
  explicit SupportTrimmer(const SupportTrimConfig& cfg) : cfg_(cfg) { cfg_.validate(); }
  const SupportTrimConfig& config() const { return cfg_; }

  /// Whether the sample at `c` on a wall of unit direction `u` and half
  /// thickness `half_t` has a hit cell of `fs` beside it (see the file doc).
  bool supported(const FreeSpaceGrid& fs, const Vec2d& c, const Vec2d& u, double half_t) const {
    const double cell = fs.config().cell_m, inv = 1.0 / cell;
    const Vec2d n(-u.y(), u.x());
    const double reach_n = half_t + cfg_.tol_m, reach_u = cfg_.along_m;
    // The axis-aligned box of the rotated window, in cells.
    const double ex = std::abs(u.x()) * reach_u + std::abs(n.x()) * reach_n;
    const double ey = std::abs(u.y()) * reach_u + std::abs(n.y()) * reach_n;
    const std::int32_t x0 = grid_cell_of(c.x() - ex, inv), x1 = grid_cell_of(c.x() + ex, inv);
    const std::int32_t y0 = grid_cell_of(c.y() - ey, inv), y1 = grid_cell_of(c.y() + ey, inv);
    for (std::int32_t cy = y0; cy <= y1; ++cy)
      for (std::int32_t cx = x0; cx <= x1; ++cx) {
        const Vec2d q((double(cx) + 0.5) * cell, (double(cy) + 0.5) * cell);
        const Vec2d r = q - c;
        if (std::abs(r.dot(u)) > reach_u) continue;
        const double d = std::abs(r.dot(n));
        // Beside the line (one face) or beside a face at ±half_t (a wall seen from both sides).
        if (d > cfg_.tol_m && std::abs(d - half_t) > cfg_.tol_m) continue;
        if (fs.hit(q)) return true;
      }
    return false;
  }

  /// Trims the unsupported end stretches of m.walls against ev.free_space's
  /// hit cells; a wall with no return beside it, left shorter than
  /// min_length_m, or under min_supported_share moves to m.unsupported_ids
  /// (sorted).
  StructuralMap run(StructuralMap m, const MapEvidence& ev) {
    if (!cfg_.enabled || ev.free_space == nullptr || ev.free_space->tiles() == 0) return m;
    const FreeSpaceGrid& fs = *ev.free_space;
    const double step = cfg_.step_m;
    detail::withhold_walls(m.walls, m.unsupported_ids, [&](std::size_t, MapWall& w) {
      const double len = w.segment.length();
      if (!(len > 0) || !std::isfinite(len)) return false;
      const Vec2d a = w.segment.p1, u = (w.segment.p2 - w.segment.p1) / len;
      const double half_t = std::isfinite(w.thickness_m) && w.thickness_m > 0 ? 0.5 * w.thickness_m : 0.0;
      const int n = int(std::min(std::floor(len / step), 1e6));
      // From p1 inwards: lo = the first supported sample; from p2 inwards: hi.
      double lo = -1, hi = -1;
      for (int s = 0; s <= n; ++s) {
        const double t = std::min(len, s * step);
        if (supported(fs, a + u * t, u, half_t)) {
          lo = t;
          break;
        }
      }
      if (lo < 0) return true;  // no return beside it anywhere
      for (int s = 0; s <= n; ++s) {
        const double t = std::max(lo, len - s * step);
        if (supported(fs, a + u * t, u, half_t)) {
          hi = t;
          break;
        }
        if (t <= lo) break;
      }
      if (hi < 0) hi = lo;
      if (hi - lo < std::max(cfg_.min_length_m, 1e-9)) return true;
      if (cfg_.min_supported_share > 0) {  // the samples between the new ends, both ends included
        const int k = int(std::min(std::floor((hi - lo) / step), 1e6));
        int sup = 0;
        for (int s = 0; s <= k; ++s) sup += supported(fs, a + u * std::min(hi, lo + s * step), u, half_t) ? 1 : 0;
        if (double(sup) < cfg_.min_supported_share * double(k + 1)) return true;
      }
      if (lo <= 0 && hi >= len) return false;
      detail::keep_extent(w, a, u, lo, hi);
      return false;
    });
    std::sort(m.unsupported_ids.begin(), m.unsupported_ids.end());
    return m;
  }

 private:
  SupportTrimConfig cfg_{};
};

}  // namespace bevstruct
