#pragma once
/// @file Height evidence of the map's walls: does the structure behind a wall
/// reach the top of what the sensor can see there, or does it stop short like
/// a parked car, a bench or a desk?
///
/// The flatten stage records, per XY cell of its fine grid (5 cm), the highest
/// return within a band taller than the 2D band, [z_min_m, z_top_m], and the
/// visible top there, v = min(z_top_m, r·tan φ_up), with r the cell's range and
/// φ_up the highest beam (cloud/flatten.hpp, HeightCell). Each frame, along
/// every map wall within range (brought into the sensor frame), every `step_m`, the cells within one cell of the line give a
/// highest return and a visible top; over the stretch of `window_m` centred
/// there, h is the highest of those returns and v the lowest visible top
/// (sparse returns, e.g. from a glass pane, reach the top somewhere in the
/// stretch). The sample's length is
///  - **tall** when h ≥ z_top_m − tol, tol = tolerance_m + r·tolerance_per_m
///    (r the sample's range): the structure reaches the top of
///    the height band, above any clutter the band is set to exceed;
///  - **low** when h < v − tol − margin_m and the stretch's cells hold
///    at least min_returns returns: the sensor saw higher there and a dense surface stops
///    short of it. A glass pane (a few % of its rays return) or a surface seen
///    at grazing incidence gives too few returns to decide. Seen from close (r·tan φ_up below the
///    object's top) no stretch is low: clutter and walls cannot be told apart;
///  - undecided otherwise (no cell, or in between).
/// With occluder_gap_m > 0 (default 0.2 m) the visible top is occlusion-aware:
/// where, in the cell's azimuth, something at least that much nearer returned
/// above the cell's highest return, v is capped there (Flattener,
/// HeightCellsConfig): a wall seen through a door under its lintel is not
/// "low" because the lintel hid its top.
/// The height stage (height/height_stage.hpp) sums the tall and low lengths
/// of every tracked wall over the frames, whether or not the frame's detector
/// found the wall: a car that the reach-top filter removed from a far frame's
/// BEV is still measured in that frame. It writes the sums into the map's
/// walls (MapWall::tall_m, low_m) before the output stages run. The clutter filter (postprocess/clutter_filter.hpp)
/// withholds a wall whose low length outweighs its tall length (StructuralMap::clutter_ids).
///
/// A wall first mapped from close up has no far view after it was created,
/// although the sensor may have seen that object from far before: the
/// reach-top filter dropped it from those frames, so no wall existed there to
/// measure. HeightMemory (height/height_memory.hpp) keeps those views: a
/// map-frame grid (10 cm) of the highest return ever seen per place and the
/// highest visible top of its dense views; the height stage records it
/// (HeightEvidenceConfig::memory). The
/// clutter filter adds the length of a wall that lies over low places
/// (the first well under the second) to its low length when that covers
/// enough of the wall (ClutterConfig::memory_min_fraction).
///
/// The test needs rings dense enough that the highest ring reaching a wall is
/// within the tolerance of the visible top: true of the simulated OS2-64
/// (64 beams over 22.5°), not of a 16-beam sensor at 10 m (2° ≈ 0.35 m), which is
/// why it is off by default (PipelineConfig::height.enabled). z_top_m must stay
/// below the ceiling (a ceiling in the band makes every cell tall: nothing is
/// withheld, the safe side).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "bevstruct/cloud/height_cells.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/height/height_memory.hpp"

namespace bevstruct {

/// Parameters of the height-evidence measurement.
struct HeightEvidenceConfig {
  bool enabled = false;     ///< run the height stage (costs a per-cell sort in flatten)
  double z_top_m = 1.6;     ///< top of the height band, sensor frame [m]: above clutter, below the ceiling
  double tolerance_m = 0.05;  ///< slack of "reaches the top" [m]
  double tolerance_per_m = 0.0;  ///< more slack per metre of the sample's range [m/m], ≥ 0: one ring step
                                 ///< (≈ r·Δφ) for sparse rings (the scene probe's top gap)
  double margin_m = 0.05;   ///< a stretch is low when its top is this far below the visible top, beyond the tolerance [m]
  double step_m = 0.20;     ///< sampling step along a wall [m]
  double window_m = 0.50;   ///< length of the stretch whose highest return is tested [m]
  int min_returns = 25;     ///< a stretch is low only with this many returns in its cells (not a sparse glass pane)
  int every_n_frames = 2;   ///< each wall is measured in every n-th frame (staggered by wall), 1 = every frame
  /// > 0: occlusion-aware visible top (HeightCellsConfig): a cell's
  /// visible top is also capped where, in its azimuth, something at least this
  /// much nearer returned above the cell's top (a door lintel in front of a
  /// wall seen through the door). 0 = off: v = min(z_top, r·tan φ_up) [m], ≥ 0
  double occluder_gap_m = 0.2;
  HeightMemoryConfig memory{};  ///< the map-frame height memory (HeightMemory) kept beside the per-wall sums

  /// What the flatten stage must record for this config.
  HeightCellsConfig cells() const { return HeightCellsConfig{enabled, z_top_m, occluder_gap_m}; }

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    memory.validate();
    check_finite(z_top_m, "HeightEvidenceConfig.z_top_m");
    check_non_negative(tolerance_m, "HeightEvidenceConfig.tolerance_m");
    check_non_negative(margin_m, "HeightEvidenceConfig.margin_m");
    BEVSTRUCT_CHECK(std::isfinite(tolerance_per_m) && tolerance_per_m >= 0 && tolerance_per_m <= 1,
                    "HeightEvidenceConfig.tolerance_per_m must be in [0, 1], got " << tolerance_per_m);
    check_positive(step_m, "HeightEvidenceConfig.step_m");
    check_non_negative(window_m, "HeightEvidenceConfig.window_m");
    BEVSTRUCT_CHECK(min_returns >= 0, "HeightEvidenceConfig.min_returns must be >= 0, got " << min_returns);
    check_non_negative(occluder_gap_m, "HeightEvidenceConfig.occluder_gap_m");
    BEVSTRUCT_CHECK(every_n_frames >= 1 && every_n_frames <= 1000,
                    "HeightEvidenceConfig.every_n_frames must be in [1, 1000], got " << every_n_frames);
  }
};

/// Tall and low length of one wall segment (sensor frame) against sorted
/// height cells of a grid with cell size `cell_m`.
struct HeightEvidence {
  double tall_m = 0.0;  ///< length of stretches that reach the top of the height band [m]
  double low_m = 0.0;   ///< length of stretches that stop short of the visible top [m]
};


/// Measures one segment. Cells must be sorted by key (as FlattenOutput::cells are).
/// `work` is scratch space (reused between calls).
inline HeightEvidence measure_height_evidence(const HeightCells& grid, double cell_m, const Segment2d& seg,
                                              const HeightEvidenceConfig& cfg, std::vector<Vec2f>& work,
                                              std::vector<std::uint32_t>& counts) {
  HeightEvidence e;
  const double len = seg.length();
  const std::span<const HeightCell> cells = grid.cells;
  if (cells.empty() || !(len > 0) || !std::isfinite(len)) return e;
  const int n = std::max(1, int(std::min(len / cfg.step_m, 1e6)));
  const double w = len / n;  // length each sample stands for
  const double inv = 1.0 / cell_m;
  constexpr float kNone = -std::numeric_limits<float>::infinity();
  // Per sample: (highest return, visible top) of the 3 cells across the line.
  const Vec2d d = seg.p2 - seg.p1;
  work.assign(std::size_t(n), Vec2f(kNone, kNone));
  counts.assign(std::size_t(n), 0u);
  for (int k = 0; k < n; ++k) {
    const Vec2d p = seg.p1 + (seg.p2 - seg.p1) * ((k + 0.5) / n);
    const std::int64_t cx = grid_cell_of(p.x(), inv), cy = grid_cell_of(p.y(), inv);
    // The three cells across the line (the samples cover the cells along it):
    // (cx, cy − 1 … cy + 1) for a wall closer to the x axis, one search and a
    // scan (keys sort by cx then cy); (cx − 1 … cx + 1, cy) otherwise. Clamped
    // at the int32 edge.
    constexpr std::int64_t kMin = std::numeric_limits<std::int32_t>::min(), kMax = std::numeric_limits<std::int32_t>::max();
    const bool along_x = std::abs(d.x()) >= std::abs(d.y());
    const std::int64_t xa = along_x ? cx : std::max(cx - 1, kMin), xb = along_x ? cx : std::min(cx + 1, kMax);
    const std::int32_t ylo = std::int32_t(along_x ? std::max(cy - 1, kMin) : cy);
    const std::int32_t yhi = std::int32_t(along_x ? std::min(cy + 1, kMax) : cy);
    for (std::int64_t x = xa; x <= xb; ++x) {
      const std::uint64_t lo = grid_cell_pack(std::int32_t(x), ylo), hi = grid_cell_pack(std::int32_t(x), yhi);
      const auto [first, last] = grid.column(x);
      const auto end = cells.begin() + std::ptrdiff_t(last);
      auto it = std::lower_bound(cells.begin() + std::ptrdiff_t(first), end, lo,
                                 [](const HeightCell& c, std::uint64_t q) { return c.key < q; });
      for (; it != end && it->key <= hi; ++it) {
        work[k].x() = std::max(work[k].x(), it->top_m);
        work[k].y() = std::max(work[k].y(), it->visible_top_m);
        counts[k] += it->count;
      }
    }
  }
  // A stretch is the window of ±half samples: its highest return against the
  // lowest visible top (sparse returns, e.g. from glass, still reach the top
  // somewhere in it; the lowest visible top keeps the low test conservative).
  const int half = std::max(0, int(std::lround(0.5 * cfg.window_m / w)));
  for (int k = 0; k < n; ++k) {
    if (work[k].x() == kNone) continue;
    float top = kNone, vis = std::numeric_limits<float>::infinity();
    std::uint64_t returns = 0;
    for (int j = std::max(0, k - half); j <= std::min(n - 1, k + half); ++j) {
      if (work[j].x() == kNone) continue;
      top = std::max(top, work[j].x());
      vis = std::min(vis, work[j].y());
      returns += counts[j];
    }
    const double tol = cfg.tolerance_m +
                       (cfg.tolerance_per_m > 0 ? cfg.tolerance_per_m * (seg.p1 + d * ((k + 0.5) / n)).norm() : 0.0);
    if (double(top) >= cfg.z_top_m - tol)
      e.tall_m += w;
    else if (returns >= std::uint64_t(cfg.min_returns) && double(top) < double(vis) - tol - cfg.margin_m)
      e.low_m += w;
  }
  return e;
}


/// Measures one segment (allocates its scratch space).
inline HeightEvidence measure_height_evidence(const HeightCells& grid, double cell_m, const Segment2d& seg,
                                              const HeightEvidenceConfig& cfg) {
  std::vector<Vec2f> work;
  std::vector<std::uint32_t> counts;
  return measure_height_evidence(grid, cell_m, seg, cfg, work, counts);
}

}  // namespace bevstruct
