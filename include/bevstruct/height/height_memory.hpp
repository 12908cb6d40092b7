#pragma once
/// @file The map-frame height memory: per place, the highest return ever
/// seen there and the highest visible top of its dense views (see
/// height/height_evidence.hpp for why it is kept). The height stage
/// (height/height_stage.hpp) records it; the clutter filter reads it.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <unordered_map>
#include <vector>

#include "bevstruct/cloud/height_cells.hpp"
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
      const std::int64_t cx = grid_cell_of(p.x(), inv), cy = grid_cell_of(p.y(), inv);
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
  // grid_cell_of for a finite scaled coordinate, without the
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

}  // namespace bevstruct
