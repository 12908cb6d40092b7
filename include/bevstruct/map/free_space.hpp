#pragma once
/// @file The free space the sensor saw, in the map frame.
///
/// Each frame's band points are binned by bearing (the nearest point per
/// bin); the polygon through those points, in bearing order, is the region
/// the sensor saw as free: every ray from the sensor to its return crosses
/// free space. Where consecutive returns are more than `max_gap_rad` apart in
/// bearing (no return: an open door into the far field, glass, the back of a
/// 2D laser), the polygon goes back to the sensor, so nothing is claimed
/// there. Each vertex stops half a cell short of its return, so the cell of
/// the wall itself is not marked free.
///
/// The nearest return of each bearing bin also marks its own cell occupied:
/// the walls the sensor hit, mapped or not, so that the rooms on either side
/// of a thin wall stay apart (one cell per bin, not per point: the cost stays
/// flat with the sensor's point count). With `clear_occupied`, a cell that a
/// later frame sees free is no longer occupied (a person who walked on, a
/// return that noise put in front of its wall); the frame's own returns are
/// marked after its free polygon, so a wall the sensor still hits stays. The
/// cell still remembers that a return landed there (hit(): the evidence of
/// the support trimmer, postprocess/support_trim.hpp, which a wall's cells
/// seen free under pose jitter would otherwise lose).
///
/// The polygon is filled with OpenCV (cv::fillPoly) into a reused scratch
/// image and OR-ed into square tiles that are allocated where the sensor
/// looks. Memory is bounded: at most `max_tiles` tiles of 2·`tile_cells`²
/// bytes (free and occupied; the default, 1024 tiles of 128² cells at 5 cm,
/// covers 204.8 × 204.8 m in 32 MiB; a 100 × 100 m building at 5 cm needs
/// 8 MiB). Tiles beyond the cap, or farther than `max_extent_m` from the
/// first tile, are not stored and are counted in refused_tiles(); a frame
/// whose sensor lies too far out for the cell arithmetic is counted in
/// refused_frames().

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/grid_key.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Parameters of the free-space grid.
struct FreeSpaceConfig {
  bool enabled = true;                     ///< false = no free space kept (rooms fall back to the wall graph)
  double cell_m = 0.05;                    ///< cell size [m]
  int bearing_bins = 1440;                 ///< bearing bins per frame (the nearest return of each) [1]
  double max_gap_rad = deg2rad(3.0);       ///< larger bearing gaps between returns claim nothing [rad]
  double max_range_m = 40.0;               ///< returns beyond this claim nothing [m]
  int tile_cells = 128;                    ///< tile side [cells]
  int max_tiles = 1024;                    ///< memory bound: tiles kept at most (2·tile_cells² bytes each)
  double max_extent_m = 300.0;             ///< tiles farther than this from the first one are refused [m]
  bool clear_occupied = true;              ///< a cell a later frame sees free is no longer occupied

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(cell_m) && cell_m >= 0.005 && cell_m <= 1.0,
                    "FreeSpaceConfig.cell_m must be in [0.005, 1] m, got " << cell_m);
    BEVSTRUCT_CHECK(bearing_bins >= 8 && bearing_bins <= 65536,
                    "FreeSpaceConfig.bearing_bins must be in [8, 65536], got " << bearing_bins);
    BEVSTRUCT_CHECK(std::isfinite(max_gap_rad) && max_gap_rad > 0 && max_gap_rad < kPi<double>,
                    "FreeSpaceConfig.max_gap_rad must be in (0, pi), got " << max_gap_rad);
    BEVSTRUCT_CHECK(std::isfinite(max_range_m) && max_range_m > 0 && max_range_m <= 1000,
                    "FreeSpaceConfig.max_range_m must be in (0, 1000] m, got " << max_range_m);
    // A frame's polygon is filled into a scratch image of up to (2·max_range_m / cell_m)² bytes.
    BEVSTRUCT_CHECK(max_range_m / cell_m <= 4096.0, "FreeSpaceConfig.max_range_m / cell_m must be <= 4096 (a "
                                                      << 2 * max_range_m / cell_m << "-cell scratch image a frame), got "
                                                      << max_range_m << " m / " << cell_m << " m");
    BEVSTRUCT_CHECK(tile_cells >= 16 && tile_cells <= 1024,
                    "FreeSpaceConfig.tile_cells must be in [16, 1024], got " << tile_cells);
    BEVSTRUCT_CHECK(max_tiles >= 1 && max_tiles <= 65536, "FreeSpaceConfig.max_tiles must be in [1, 65536], got " << max_tiles);
    BEVSTRUCT_CHECK(std::isfinite(max_extent_m) && max_extent_m > 0 && max_extent_m <= 1e5,
                    "FreeSpaceConfig.max_extent_m must be in (0, 1e5] m, got " << max_extent_m);
  }
};

/// A dense copy of (part of) the free-space grid.
struct FreeRaster {
  cv::Mat free;                        ///< CV_8UC1, 255 = seen free; row v, column u
  cv::Mat occupied;                    ///< CV_8UC1, 255 = a return landed there (same size; may be empty)
  Vec2d origin_m = Vec2d::Zero();      ///< map position of the corner of cell (u, v) = (0, 0) [m]
  double cell_m = 0.0;                 ///< cell size [m]; the centre of (u, v) is origin + (u + ½, v + ½)·cell
  bool empty() const { return free.empty() || cv::countNonZero(free) == 0; }
};

/// The free-space grid: `{Config, integrate(points, pose)}`; raster() reads it.
class FreeSpaceGrid {
 public:
  using Config = FreeSpaceConfig;
  FreeSpaceGrid() = default;
  explicit FreeSpaceGrid(const FreeSpaceConfig& cfg) : cfg_((cfg.validate(), cfg)) {}
  const FreeSpaceConfig& config() const { return cfg_; }

  /// Adds one frame: `points` in the sensor frame, the sensor at `T_map_sensor`.
  void integrate(std::span<const Vec2f> points, const SE2d& T_map_sensor) {
    if (!cfg_.enabled) return;
    BEVSTRUCT_CHECK(std::isfinite(T_map_sensor.x_m) && std::isfinite(T_map_sensor.y_m) &&
                        std::isfinite(T_map_sensor.yaw_rad),
                    "FreeSpaceGrid.integrate: the pose is not finite");
    // Fixed-point cell coordinates must fit an int with room to spare: a sensor farther than
    // 2^27 cells from the map origin (6.7e6 m at 5 cm) is not integrated, and counted.
    const double lim = double(1 << 27) * cfg_.cell_m;
    if (std::abs(T_map_sensor.x_m) > lim || std::abs(T_map_sensor.y_m) > lim) {
      ++refused_frames_;
      return;
    }
    const int nb = cfg_.bearing_bins;
    near_r2_.assign(std::size_t(nb), std::numeric_limits<float>::infinity());
    near_p_.resize(std::size_t(nb));
    const float rmax2 = float(cfg_.max_range_m * cfg_.max_range_m);
    const float rmin2 = float(cfg_.cell_m * cfg_.cell_m);
    const double scale = nb / (2 * kPi<double>);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Vec2f& p = points[i];
      BEVSTRUCT_CHECK(p.allFinite(), "FreeSpaceGrid.integrate: point " << i << " is not finite");
      const float r2 = p.squaredNorm();
      if (r2 > rmax2 || r2 < rmin2) continue;
      int k = int(std::floor((std::atan2(double(p.y()), double(p.x())) + kPi<double>) * scale));
      k = std::clamp(k, 0, nb - 1);
      if (r2 < near_r2_[std::size_t(k)]) {
        near_r2_[std::size_t(k)] = r2;
        near_p_[std::size_t(k)] = p;
      }
    }
    // The polygon, in 1/4-cell fixed point (cv::fillPoly's shift = kShift).
    const double inv = 1.0 / cfg_.cell_m;
    const Vec2d s = T_map_sensor.translation();
    const double c = std::cos(T_map_sensor.yaw_rad), sn = std::sin(T_map_sensor.yaw_rad);
    poly_.clear();
    int first = -1;
    for (int k = 0; k < nb; ++k)
      if (std::isfinite(near_r2_[std::size_t(k)])) {
        first = k;
        break;
      }
    if (first < 0) return;
    // cv::fillPoly's integer coordinates are cell centres: cell u spans [u − ½, u + ½).
    auto to_fixed = [&](double x, double y) {
      return cv::Point(int(std::lround((x * inv - 0.5) * (1 << kShift))), int(std::lround((y * inv - 0.5) * (1 << kShift))));
    };
    const cv::Point origin = to_fixed(s.x(), s.y());
    int prev = -1;
    double prev_bearing = 0;
    for (int step = 0; step <= nb; ++step) {
      const int k = (first + step) % nb;
      if (!std::isfinite(near_r2_[std::size_t(k)])) continue;
      const Vec2f& p = near_p_[std::size_t(k)];
      const double bearing = std::atan2(double(p.y()), double(p.x()));
      if (prev >= 0) {
        double gap = bearing - prev_bearing;
        if (gap < 0) gap += 2 * kPi<double>;
        if (gap > cfg_.max_gap_rad) poly_.push_back(origin);
      }
      if (step == nb) break;  // the first bin again: only its gap matters
      const double r = std::sqrt(double(near_r2_[std::size_t(k)]));
      const double f = std::max(0.0, r - 0.5 * cfg_.cell_m) / r;
      const double x = f * p.x(), y = f * p.y();
      poly_.push_back(to_fixed(s.x() + c * x - sn * y, s.y() + sn * x + c * y));
      prev = k;
      prev_bearing = bearing;
    }
    if (poly_.size() >= 3) fill_polygon();
    mark_occupied(s, c, sn);
  }

 private:
  static constexpr int kShift = 2;  // the polygon's fixed point: 1/4 cell

  void fill_polygon() {
    cv::Point lo(std::numeric_limits<int>::max(), std::numeric_limits<int>::max()),
        hi(std::numeric_limits<int>::min(), std::numeric_limits<int>::min());
    for (const cv::Point& q : poly_) {
      lo.x = std::min(lo.x, q.x >> kShift);
      lo.y = std::min(lo.y, q.y >> kShift);
      hi.x = std::max(hi.x, (q.x >> kShift) + 1);
      hi.y = std::max(hi.y, (q.y >> kShift) + 1);
    }
    const int w = hi.x - lo.x + 1, h = hi.y - lo.y + 1;
    if (scratch_.rows < h || scratch_.cols < w) scratch_.create(std::max(h, scratch_.rows), std::max(w, scratch_.cols), CV_8UC1);
    cv::Mat roi = scratch_(cv::Rect(0, 0, w, h));
    roi.setTo(0);
    const cv::Point* pts = poly_.data();
    const int npts = int(poly_.size());
    // cv::fillPoly's offset is in the same fixed point as the vertices.
    cv::fillPoly(roi, &pts, &npts, 1, cv::Scalar(255), cv::LINE_8, kShift,
                 cv::Point(-lo.x * (1 << kShift), -lo.y * (1 << kShift)));
    // OR into the tiles the box overlaps.
    const int T = cfg_.tile_cells;
    const int tx0 = floor_div(lo.x, T), tx1 = floor_div(hi.x, T), ty0 = floor_div(lo.y, T), ty1 = floor_div(hi.y, T);
    for (int ty = ty0; ty <= ty1; ++ty)
      for (int tx = tx0; tx <= tx1; ++tx) {
        const int x0 = std::max(lo.x, tx * T), x1 = std::min(hi.x, tx * T + T - 1);
        const int y0 = std::max(lo.y, ty * T), y1 = std::min(hi.y, ty * T + T - 1);
        if (x0 > x1 || y0 > y1) continue;
        const cv::Rect src(x0 - lo.x, y0 - lo.y, x1 - x0 + 1, y1 - y0 + 1);
        cv::Mat part = roi(src);
        if (cv::countNonZero(part) == 0) continue;
        const std::ptrdiff_t t = tile_at(tx, ty);
        if (t < 0) continue;
        const cv::Rect at(x0 - tx * T, y0 - ty * T, src.width, src.height);
        cv::Mat dst(T, T, CV_8UC1, cells_.data() + std::size_t(t) * std::size_t(T) * T);
        cv::Mat d = dst(at);
        cv::bitwise_or(d, part, d);
        if (cfg_.clear_occupied) {  // occupied (kOccupied) → hit once, seen free since (kHit)
          cv::Mat occ(T, T, CV_8UC1, occ_.data() + std::size_t(t) * std::size_t(T) * T);
          cv::Mat o = occ(at);
          cv::min(o, double(kHit), clear_scratch_);
          clear_scratch_.copyTo(o, part);
        }
      }
  }

 public:
  /// The seen-free and the occupied cells over the bounding box of all
  /// tiles, pooled to cells of `factor` × `factor` grid cells: a pooled cell
  /// is free when at least half of its cells are, occupied when any is.
  /// Empty when nothing was seen. `factor` must divide tile_cells. Memory:
  /// the output only (tiles are pooled one by one), at most
  /// (2·max_extent_m / (cell_m·factor))² cells per plane.
  FreeRaster raster(int factor = 1) const {
    BEVSTRUCT_CHECK(factor >= 1 && factor <= 64, "FreeSpaceGrid.raster: factor must be in [1, 64], got " << factor);
    FreeRaster out;
    out.cell_m = cfg_.cell_m * factor;
    if (tiles_.empty()) return out;
    const int T = cfg_.tile_cells;
    int tx0 = std::numeric_limits<int>::max(), ty0 = tx0, tx1 = std::numeric_limits<int>::min(), ty1 = tx1;
    for (const Tile& t : tiles_) {
      tx0 = std::min(tx0, t.tx);
      ty0 = std::min(ty0, t.ty);
      tx1 = std::max(tx1, t.tx);
      ty1 = std::max(ty1, t.ty);
    }
    BEVSTRUCT_CHECK(T % factor == 0, "FreeSpaceGrid.raster: factor " << factor << " must divide tile_cells ("
                                                                    << T << ")");
    const int B = T / factor;  // a tile's side in output cells
    out.free = cv::Mat::zeros((ty1 - ty0 + 1) * B, (tx1 - tx0 + 1) * B, CV_8UC1);
    out.occupied = cv::Mat::zeros(out.free.size(), CV_8UC1);
    out.origin_m = Vec2d(double(tx0) * T * cfg_.cell_m, double(ty0) * T * cfg_.cell_m);
    const cv::Mat block = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(factor, factor));
    cv::Mat pooled, grown;
    for (std::size_t i = 0; i < tiles_.size(); ++i) {
      const Tile& t = tiles_[i];
      const cv::Rect at((t.tx - tx0) * B, (t.ty - ty0) * B, B, B);
      const cv::Mat f(T, T, CV_8UC1, const_cast<std::uint8_t*>(cells_.data() + i * std::size_t(T) * T));
      const cv::Mat o(T, T, CV_8UC1, const_cast<std::uint8_t*>(occ_.data() + i * std::size_t(T) * T));
      if (factor == 1) {
        f.copyTo(out.free(at));
        cv::Mat dst_o = out.occupied(at);
        cv::threshold(o, dst_o, kHit, 255, cv::THRESH_BINARY);  // occupied now, not hit and cleared
        continue;
      }
      cv::resize(f, pooled, cv::Size(B, B), 0, 0, cv::INTER_AREA);
      cv::Mat dst = out.free(at);
      cv::threshold(pooled, dst, 127, 255, cv::THRESH_BINARY);
      // Occupied when any of its cells is: dilate by the block, then take each block's corner.
      cv::dilate(o, grown, block, cv::Point(0, 0));
      cv::Mat dst_o = out.occupied(at);
      cv::resize(grown, dst_o, cv::Size(B, B), 0, 0, cv::INTER_NEAREST);
      cv::threshold(dst_o, dst_o, kHit, 255, cv::THRESH_BINARY);
    }
    return out;
  }

  /// Whether the cell that holds `p` (map frame) was seen free and, with
  /// clear_occupied, holds no return since (without it: no return ever);
  /// false in cells no kept tile covers. O(1): one hash lookup.
  bool seen_free(const Vec2d& p) const {
    const std::ptrdiff_t at = cell_index(p);
    return at >= 0 && cells_[std::size_t(at)] != 0 && occ_[std::size_t(at)] != kOccupied;
  }
  /// Whether the cell that holds `p` is occupied (a return landed there and,
  /// with clear_occupied, no later frame saw it free); false in cells no kept
  /// tile covers. O(1).
  bool occupied(const Vec2d& p) const {
    const std::ptrdiff_t at = cell_index(p);
    return at >= 0 && occ_[std::size_t(at)] == kOccupied;
  }
  /// Whether a return ever landed in the cell that holds `p`, whether or not
  /// a later frame saw it free (clear_occupied does not forget it here); false
  /// in cells no kept tile covers. O(1).
  bool hit(const Vec2d& p) const {
    const std::ptrdiff_t at = cell_index(p);
    return at >= 0 && occ_[std::size_t(at)] != 0;
  }

  /// Seen-free area [m²].
  double free_area_m2() const {
    std::size_t n = 0;
    for (std::uint8_t v : cells_) n += v != 0;
    return double(n) * cfg_.cell_m * cfg_.cell_m;
  }
  /// Tiles kept, and their memory [bytes].
  std::size_t tiles() const { return tiles_.size(); }
  std::size_t memory_bytes() const { return cells_.size() + occ_.size(); }
  /// Tiles the sensor looked into but that the max_tiles cap or max_extent_m did not keep.
  std::size_t refused_tiles() const { return refused_; }
  /// Frames not integrated: the sensor beyond 2^27 cells of the map origin.
  std::size_t refused_frames() const { return refused_frames_; }
  /// Forgets everything seen; keeps the config and buffers.
  void reset() {
    tiles_.clear();
    cells_.clear();
    occ_.clear();
    index_.clear();
    refused_keys_.clear();
    refused_ = 0;
    refused_frames_ = 0;
  }

 private:
  // The nearest return of each bearing bin marks its cell occupied (`s`, `c`, `sn`: the sensor's
  // position, cos and sin of its yaw).
  void mark_occupied(const Vec2d& s, double c, double sn) {
    const int nb = cfg_.bearing_bins, T = cfg_.tile_cells;
    const double inv = 1.0 / cfg_.cell_m;
    // The last tile is cached: neighbouring bins land in one tile.
    std::uint64_t last_key = 0;
    std::ptrdiff_t last = -1;
    for (int k = 0; k < nb; ++k) {
      if (!std::isfinite(near_r2_[std::size_t(k)])) continue;
      const Vec2f& p = near_p_[std::size_t(k)];
      const double x = s.x() + c * p.x() - sn * p.y(), y = s.y() + sn * p.x() + c * p.y();
      const std::int32_t cx = grid_cell_of(x, inv), cy = grid_cell_of(y, inv);
      const int tx = floor_div(cx, T), ty = floor_div(cy, T);
      const std::uint64_t key = grid_cell_pack(tx, ty);
      if (last < 0 || key != last_key) {
        last = tile_at(tx, ty);
        last_key = key;
        if (last < 0) continue;
      }
      occ_[std::size_t(last) * std::size_t(T) * T + std::size_t(cy - ty * T) * T + std::size_t(cx - tx * T)] = kOccupied;
    }
  }

  struct Tile {
    int tx, ty;
  };
  // The index into cells_ / occ_ of the cell that holds `p`, or −1 outside the kept tiles.
  std::ptrdiff_t cell_index(const Vec2d& p) const {
    if (!p.allFinite() || tiles_.empty()) return -1;
    const double inv = 1.0 / cfg_.cell_m, lim = double(1 << 30);
    if (std::abs(p.x() * inv) > lim || std::abs(p.y() * inv) > lim) return -1;
    const int T = cfg_.tile_cells;
    const std::int32_t cx = grid_cell_of(p.x(), inv), cy = grid_cell_of(p.y(), inv);
    const int tx = floor_div(cx, T), ty = floor_div(cy, T);
    const auto it = index_.find(grid_cell_pack(tx, ty));
    if (it == index_.end()) return -1;
    return std::ptrdiff_t(it->second * std::size_t(T) * T + std::size_t(cy - ty * T) * T + std::size_t(cx - tx * T));
  }
  static int floor_div(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

  // The tile's index (allocated on first use), or −1 when the cap refuses it.
  std::ptrdiff_t tile_at(int tx, int ty) {
    const std::uint64_t key = grid_cell_pack(tx, ty);
    const std::size_t TT = std::size_t(cfg_.tile_cells) * std::size_t(cfg_.tile_cells);
    if (auto it = index_.find(key); it != index_.end()) return std::ptrdiff_t(it->second);
    const double reach = cfg_.max_extent_m / (cfg_.cell_m * cfg_.tile_cells);  // [tiles]
    const bool far = !tiles_.empty() && (std::abs(double(tx - tiles_[0].tx)) > reach || std::abs(double(ty - tiles_[0].ty)) > reach);
    if (int(tiles_.size()) >= cfg_.max_tiles || far) {
      if (refused_keys_.insert({key, 0}).second) ++refused_;
      return -1;
    }
    index_.emplace(key, tiles_.size());
    tiles_.push_back({tx, ty});
    cells_.resize(cells_.size() + TT, 0);
    occ_.resize(occ_.size() + TT, 0);
    return std::ptrdiff_t(tiles_.size() - 1);
  }

  FreeSpaceConfig cfg_{};
  std::vector<Tile> tiles_;
  std::vector<std::uint8_t> cells_;  // seen free: tiles_.size() tiles of tile_cells² cells, row-major
  // Per cell: 0 = no return, kOccupied = a return and not seen free since, kHit = a return, seen
  // free since (clear_occupied).
  static constexpr std::uint8_t kOccupied = 255, kHit = 1;
  cv::Mat clear_scratch_;            // integrate(): the cleared values of one tile's part (reused)
  std::vector<std::uint8_t> occ_;    // a return landed there: the same layout
  std::unordered_map<std::uint64_t, std::size_t> index_;
  std::unordered_map<std::uint64_t, char> refused_keys_;
  std::size_t refused_ = 0;
  std::size_t refused_frames_ = 0;
  std::vector<float> near_r2_;
  std::vector<Vec2f> near_p_;
  std::vector<cv::Point> poly_;
  cv::Mat scratch_;
};

}  // namespace bevstruct
