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
/// above the cell's highest return, v is capped there (Flattener::
/// collect_height_cells): a wall seen through a door under its lintel is not
/// "low" because the lintel hid its top.
/// GlobalMapper::add_height_evidence sums the tall and low lengths over the
/// frames (MapWall::tall_m, low_m), whether or not the frame's detector found
/// the wall: a car that the reach-top filter removed from a far frame's BEV is
/// still measured in that frame. The clutter filter (postprocess/clutter_filter.hpp)
/// withholds a wall whose low length outweighs its tall length (StructuralMap::clutter_ids).
///
/// A wall first mapped from close up has no far view after it was created,
/// although the sensor may have seen that object from far before: the
/// reach-top filter dropped it from those frames, so no wall existed there to
/// measure. HeightMemory keeps those views: a map-frame grid (10 cm) of the
/// highest return ever seen per place and the highest visible top of its
/// dense views; the pipeline records it (HeightEvidenceConfig::memory). The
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
#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <span>
#include <unordered_map>
#include <vector>

#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// Parameters of HeightMemory (HeightEvidenceConfig::memory).
struct HeightMemoryConfig {
  bool enabled = true;            ///< keep the memory while height evidence is measured (the clutter filter reads it)
  double cell_m = 0.10;           ///< map-frame cell [m], > 0
  int min_cell_returns = 5;       ///< a frame's height cell with this many returns is a dense view, ≥ 1
  double min_visible_m = 0.30;    ///< height cells whose visible top is lower are not recorded [m]: close views
                                  ///< (r·tan φ_up below it) cannot make a place low (0.3 m: r ≥ 1.5 m for the OS2;
                                  ///< a place can then be low once seen from ≥ 3 m; 0.6 kept the laboratory's
                                  ///< island and bench faces, seen from 3–4 m, laboratory RANSAC F1 0.871 → 0.898, seed 0)
  double min_below_m = 0.30;      ///< a place is low when its highest return ever is this far under the highest
                                  ///< visible top of its dense views [m], ≥ 0 (and that top is ≥ min_visible_m + this)
  int min_frames = 2;             ///< dense views a place needs before it can be low, ≥ 1
  int every_n_frames = 4;         ///< frames recorded: every n-th (static places are seen in many), ≥ 1
  std::size_t max_cells = 1u << 21;  ///< cells kept at most, in 64² tiles (2M ≈ 2·10⁴ m² at 0.1 m, 32 MB);
                                     ///< a cell in a new tile beyond it is not recorded
  void validate() const {
    check_positive(cell_m, "HeightMemoryConfig.cell_m");
    BEVSTRUCT_CHECK(min_cell_returns >= 1, "HeightMemoryConfig.min_cell_returns must be >= 1, got " << min_cell_returns);
    check_finite(min_visible_m, "HeightMemoryConfig.min_visible_m");
    check_non_negative(min_below_m, "HeightMemoryConfig.min_below_m");
    BEVSTRUCT_CHECK(min_frames >= 1 && min_frames <= 65535,
                    "HeightMemoryConfig.min_frames must be in [1, 65535], got " << min_frames);
    BEVSTRUCT_CHECK(every_n_frames >= 1 && every_n_frames <= 1000,
                    "HeightMemoryConfig.every_n_frames must be in [1, 1000], got " << every_n_frames);
    BEVSTRUCT_CHECK(max_cells >= 1, "HeightMemoryConfig.max_cells must be >= 1");
  }
};

/// Parameters of the height-evidence measurement.
struct HeightEvidenceConfig {
  bool enabled = false;     ///< measure LocalWall::tall_m / low_m (costs a per-cell sort in flatten)
  double z_top_m = 1.6;     ///< top of the height band, sensor frame [m]: above clutter, below the ceiling
  double tolerance_m = 0.05;  ///< slack of "reaches the top" [m]
  double tolerance_per_m = 0.0;  ///< more slack per metre of the sample's range [m/m], ≥ 0: one ring step
                                 ///< (≈ r·Δφ) for sparse rings (the scene probe's top gap)
  double margin_m = 0.05;   ///< a stretch is low when its top is this far below the visible top, beyond the tolerance [m]
  double step_m = 0.20;     ///< sampling step along a wall [m]
  double window_m = 0.50;   ///< length of the stretch whose highest return is tested [m]
  int min_returns = 25;     ///< a stretch is low only with this many returns in its cells (not a sparse glass pane)
  int every_n_frames = 2;   ///< each wall is measured in every n-th frame (staggered by wall), 1 = every frame
  /// > 0: occlusion-aware visible top (Flattener::collect_height_cells): a cell's
  /// visible top is also capped where, in its azimuth, something at least this
  /// much nearer returned above the cell's top (a door lintel in front of a
  /// wall seen through the door). 0 = off: v = min(z_top, r·tan φ_up) [m], ≥ 0
  double occluder_gap_m = 0.2;
  HeightMemoryConfig memory{};  ///< the map-frame height memory (HeightMemory) kept beside the per-wall sums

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


/// Measures one segment. Cells must be sorted by key (Flattener::height_cells()).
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
    const std::int64_t cx = Flattener<float>::cell_of(p.x(), inv), cy = Flattener<float>::cell_of(p.y(), inv);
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
      const std::uint64_t lo = Flattener<float>::pack(std::int32_t(x), ylo), hi = Flattener<float>::pack(std::int32_t(x), yhi);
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


/// Map-frame height memory (see the file comment): per place, the highest
/// return ever recorded there and the highest visible top of its dense views.
/// A place is low when the first stays more than min_below_m under the second:
/// the sensor could see higher there and nothing ever reached it. Unlike a
/// per-frame test this is not fooled by a frame's sparse glass returns or by a
/// wall face whose range noise puts its top rings in the next cell: any return
/// that reaches high in any frame makes the place not low. Cells live in
/// 64 × 64 tiles allocated where something was recorded (a tile is 64 KB;
/// consecutive cells of a frame mostly share one). The tile map's order is
/// never read, so results are deterministic.
class HeightMemory {
 public:
  HeightMemory() = default;
  explicit HeightMemory(const HeightMemoryConfig& cfg) : cfg_(cfg) { cfg_.validate(); }
  const HeightMemoryConfig& config() const { return cfg_; }
  void clear() {
    tiles_.clear();
    index_.clear();
    cache_.fill(CacheSlot{});
  }
  /// Cells held (tiles × 64²).
  std::size_t size() const { return tiles_.size() * kTileCells; }

  /// Records one frame's height cells `grid` (sensor frame, cells of `cell_m`)
  /// seen from T_map_sensor. A frame index counts once per cell; call with
  /// increasing frame indices.
  void add(const HeightCells& grid, double cell_m, const SE2d& T_map_sensor, int frame) {
    BEVSTRUCT_CHECK(std::isfinite(cell_m) && cell_m > 0, "HeightMemory.add: cell_m must be > 0");
    const double inv = 1.0 / cfg_.cell_m;
    const float vmin = float(cfg_.min_visible_m);
    const Mat2<double> R = T_map_sensor.rotation();
    const Vec2d t = T_map_sensor.translation();
    for (const HeightCell& c : grid.cells) {
      if (!(c.visible_top_m >= vmin)) continue;
      const double x = (double(std::int64_t(c.key >> 32) - 2147483648LL) + 0.5) * cell_m;
      const double y = (double(std::int64_t(c.key & 0xffffffffu) - 2147483648LL) + 0.5) * cell_m;
      const Vec2d q = R * Vec2d(x, y) + t;
      Cell* m = cell(fast_cell_of(q.x() * inv), fast_cell_of(q.y() * inv));
      if (m == nullptr) continue;
      m->max_top = std::max(m->max_top, c.top_m);  // any return, sparse ones too
      if (c.count >= std::uint32_t(cfg_.min_cell_returns)) {
        m->max_visible = std::max(m->max_visible, c.visible_top_m);
        if (m->last_frame != frame) {
          m->last_frame = frame;
          if (m->frames < 65535) ++m->frames;
        }
      }
    }
  }

  /// Length of `seg` (map frame) over low places: sampled every cell_m, a
  /// sample is low when, over the cells within one cell across the line, the
  /// highest return is more than min_below_m under the highest visible top
  /// of the dense views, that top is ≥ min_visible_m + min_below_m, and one
  /// of the cells had ≥ min_frames dense views.
  double low_length(const Segment2d& seg) const {
    const double len = seg.length();
    if (tiles_.empty() || !(len > 0) || !std::isfinite(len)) return 0.0;
    const double inv = 1.0 / cfg_.cell_m;
    const int n = std::max(1, int(std::min(std::ceil(len * inv), 1e6)));
    const Vec2d d = seg.p2 - seg.p1;
    const bool along_x = std::abs(d.x()) >= std::abs(d.y());
    double out = 0.0;
    for (int k = 0; k < n; ++k) {
      const Vec2d p = seg.p1 + d * ((k + 0.5) / n);
      const std::int64_t cx = Flattener<float>::cell_of(p.x(), inv), cy = Flattener<float>::cell_of(p.y(), inv);
      float top = -std::numeric_limits<float>::infinity(), vis = top;
      int frames = 0;
      for (int j = -1; j <= 1; ++j) {
        const Cell* m = find(along_x ? cx : cx + j, along_x ? cy + j : cy);
        if (m == nullptr) continue;
        top = std::max(top, m->max_top);
        vis = std::max(vis, m->max_visible);
        frames = std::max(frames, int(m->frames));
      }
      if (frames >= cfg_.min_frames && double(vis) >= cfg_.min_visible_m + cfg_.min_below_m &&
          double(top) < double(vis) - cfg_.min_below_m)
        out += len / n;
    }
    return out;
  }

 private:
  static constexpr int kTileBits = 6, kTile = 1 << kTileBits;
  static constexpr std::size_t kTileCells = std::size_t(kTile) * kTile;
  struct Cell {
    float max_top = -std::numeric_limits<float>::infinity();      // highest return ever [m]
    float max_visible = -std::numeric_limits<float>::infinity();  // highest visible top of a dense view [m]
    int last_frame = std::numeric_limits<int>::min();
    std::uint16_t frames = 0;  // dense views
  };
  struct Tile {
    std::vector<Cell> c = std::vector<Cell>(kTileCells);
  };
  static std::uint64_t tile_key(std::int64_t tx, std::int64_t ty) {
    return (std::uint64_t(std::uint32_t(tx)) << 32) | std::uint64_t(std::uint32_t(ty));
  }
  static std::size_t in_tile(std::int64_t cx, std::int64_t cy) {
    return std::size_t((cy & (kTile - 1)) * kTile + (cx & (kTile - 1)));
  }
  // Flattener<float>::cell_of for a finite scaled coordinate, without the
  // libm floor call (the hot loop of add()): truncate, step down for negative
  // fractions, clamp to the int32 range like cell_of.
  static std::int64_t fast_cell_of(double v) {
    v = std::clamp(v, -2147483648.0, 2147483647.0);
    const std::int64_t i = static_cast<std::int64_t>(v);
    return i - std::int64_t(v < double(i));
  }
  // The cell (cx, cy), its tile created on demand (tile = floor division by
  // an arithmetic shift); nullptr when a new tile would exceed max_cells. A
  // direct-mapped cache of recent tiles spares most hash lookups (a frame's
  // cells come column by column, alternating between a few tiles).
  Cell* cell(std::int64_t cx, std::int64_t cy) {
    const std::int64_t tx = cx >> kTileBits, ty = cy >> kTileBits;
    const std::uint64_t key = tile_key(tx, ty);
    CacheSlot& slot = cache_[std::size_t((tx * 3 + ty) & (kCache - 1))];
    if (slot.tile == kNoSlot || slot.key != key) {  // every key is a valid tile key: (−1, −1) is all ones
      auto it = index_.find(key);
      if (it == index_.end()) {
        if (size() + kTileCells > std::max<std::size_t>(cfg_.max_cells, kTileCells)) return nullptr;
        it = index_.emplace(key, tiles_.size()).first;
        tiles_.emplace_back();
      }
      slot.key = key;
      slot.tile = it->second;
    }
    return &tiles_[slot.tile].c[in_tile(cx, cy)];
  }
  const Cell* find(std::int64_t cx, std::int64_t cy) const {
    const auto it = index_.find(tile_key(cx >> kTileBits, cy >> kTileBits));
    return it == index_.end() ? nullptr : &tiles_[it->second].c[in_tile(cx, cy)];
  }
  static constexpr std::size_t kCache = 16;
  static constexpr std::size_t kNoSlot = ~std::size_t(0);
  struct CacheSlot {  // indices, not pointers: a copied memory stays valid
    std::uint64_t key = 0;
    std::size_t tile = kNoSlot;  // empty
  };
  HeightMemoryConfig cfg_;
  std::deque<Tile> tiles_;
  std::unordered_map<std::uint64_t, std::size_t> index_;
  std::array<CacheSlot, kCache> cache_{};
};

/// Measures one segment (allocates its scratch space).
inline HeightEvidence measure_height_evidence(const HeightCells& grid, double cell_m, const Segment2d& seg,
                                              const HeightEvidenceConfig& cfg) {
  std::vector<Vec2f> work;
  std::vector<std::uint32_t> counts;
  return measure_height_evidence(grid, cell_m, seg, cfg, work, counts);
}

}  // namespace bevstruct
