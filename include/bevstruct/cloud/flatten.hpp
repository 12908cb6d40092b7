#pragma once
/// @file Stage 1, flatten: range image or 3D cloud → 2D points in a z band.
///
/// Steps, all in the sensor frame (metres):
///  1. range image + BeamLut → 3D points (0 or non-finite range = no return);
///  2. keep min_range ≤ ‖(x, y)‖ ≤ max_range and z_min ≤ z ≤ z_max
///     (drops the floor and ceiling);
///  3. optionally keep only tall vertical structure, per cell of a fine XY grid
///     (within the band):
///       - span filter: keep a cell whose z span is ≥ min_vertical_span_m;
///       - reach-top filter: keep a cell whose highest return reaches the top
///         of what the sensor can see there, z_max(c) ≥ min(z_max_m, r·tan φ_up)
///         − top_tolerance_m − r·top_tolerance_per_m, with r the cell's range
///         (the second slack: a ring step under the band's top, which sparse
///         rings leave at range; the scene probe measures it) and φ_up the highest
///         beam's elevation. Low furniture and parked cars seen from far
///         enough stop short of it; walls and columns reach it. φ_up is
///         sensor_fov_up_rad when set (> 0); when 0 (auto) it is the sensor's
///         own: the range-image path takes the beam table's highest beam, the
///         cloud path the highest elevation among the frame's returns,
///         tan φ_up = max z / ‖(x, y)‖ over returns with ‖(x, y)‖ ≥ min_range_m
///         (a return's elevation is its beam's, whatever it hit; a top beam that
///         sees only sky makes the estimate lower, i.e. the test more lenient;
///         a levelled tilted sensor makes it up to the tilt higher, which the
///         tolerance absorbs at short range). Close up (r·tan φ_up below a low
///         object's top) the test cannot tell clutter from walls and keeps both;
///         global fusion sees such clutter again from farther away;
///       - overhang filter: drop a cell whose lowest band return lies at least
///         overhang_clear_m above z_min_m when the sensor saw through the band
///         under it. In the cell's direction (1024 azimuth bins: the cell's
///         and its two neighbours) the elevation bins are read downward from
///         that return to the beam that crosses the cell's range r at z_min_m;
///         each holds the nearest return of the frame, of any height (the
///         floor beyond included). A bin within overhang_gap_m of r is the same
///         surface further down and the walk goes on; a nearer one (something
///         stands under it) keeps the cell; one only farther drops it (the
///         sensor saw through). A door's lintel, a shelf's top board and a duct
///         hang over free space; a wall reaches the band's bottom, or stands
///         behind something nearer. A cell with nothing seen under it is kept.
///         A glass pane that some beams pass is cut where they pass;
///  4. project to (x, y).
/// Height cells (HeightCellsConfig, cloud/height_cells.hpp; read by the height
/// stage, height/height_stage.hpp): the same XY grid, over a taller band
/// [z_min_m, max(z_max_m, z_top)], records per cell its highest return and the
/// visible top min(z_top, r·tan φ_up), lowered where something nearer returned
/// above the cell in its direction (occluder_gap_m > 0); it changes nothing in
/// the 2D output.
/// Buffers are members and reused, so a steady stream allocates nothing.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "bevstruct/cloud/height_cells.hpp"
#include "bevstruct/cloud/sensor_model.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Parameters of the flatten stage.
struct FlattenConfig {
  double z_min_m = -0.3;   ///< lower edge of the kept band, sensor frame [m]
  double z_max_m = 1.2;    ///< upper edge of the kept band, sensor frame [m]; default suits a
                           ///< sensor 0.5–1.0 m above the floor under a ≥ 2.4 m ceiling
  double min_range_m = 0.3;   ///< drop returns closer than this (robot body) [m]
  double max_range_m = 60.0;  ///< drop returns farther than this [m]
  bool vertical_filter = false;       ///< keep only cells with tall vertical structure
  double vertical_cell_m = 0.05;      ///< XY cell of the vertical filter [m]
  double min_vertical_span_m = 0.6;   ///< z span a cell needs to be kept [m]
  bool reach_top_filter = false;      ///< keep only cells whose top reaches the visible top (see file comment)
  double sensor_fov_up_rad = 0.0;     ///< elevation of the highest beam φ_up [rad] in (0, π/2) (OS2: 0.19635 = 11.25°);
                                      ///< 0 = auto, from the beam table or the frame's returns (see file comment)
  double top_tolerance_m = 0.10;      ///< slack of the reach-top test [m], ≥ 0
  double top_tolerance_per_m = 0.0;   ///< more slack per metre of range [m/m], ≥ 0: a wall's highest return in
                                      ///< the band can sit one ring step (≈ r·Δφ) under the band's top
  bool overhang_filter = false;       ///< drop cells with free space seen under them (see file comment)
  double overhang_clear_m = 0.3;      ///< a cell is tested when its lowest band return is this far above z_min_m [m]
  double overhang_gap_m = 0.3;        ///< how much farther the returns under it must be [m], > 0

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_finite(z_min_m, "FlattenConfig.z_min_m");
    check_finite(z_max_m, "FlattenConfig.z_max_m");
    BEVSTRUCT_CHECK(z_min_m < z_max_m, "FlattenConfig: z_min_m (" << z_min_m << ") must be < z_max_m (" << z_max_m << ")");
    check_non_negative(min_range_m, "FlattenConfig.min_range_m");
    check_positive(max_range_m, "FlattenConfig.max_range_m");
    BEVSTRUCT_CHECK(min_range_m < max_range_m,
                    "FlattenConfig: min_range_m (" << min_range_m << ") must be < max_range_m (" << max_range_m << ")");
    check_positive(vertical_cell_m, "FlattenConfig.vertical_cell_m");
    check_non_negative(min_vertical_span_m, "FlattenConfig.min_vertical_span_m");
    BEVSTRUCT_CHECK(std::isfinite(sensor_fov_up_rad) && sensor_fov_up_rad >= 0 && sensor_fov_up_rad < 1.5707963,
                    "FlattenConfig.sensor_fov_up_rad must be 0 (auto) or in (0, pi/2), got " << sensor_fov_up_rad);
    check_non_negative(top_tolerance_m, "FlattenConfig.top_tolerance_m");
    BEVSTRUCT_CHECK(std::isfinite(top_tolerance_per_m) && top_tolerance_per_m >= 0 && top_tolerance_per_m <= 1,
                    "FlattenConfig.top_tolerance_per_m must be in [0, 1], got " << top_tolerance_per_m);
    check_non_negative(overhang_clear_m, "FlattenConfig.overhang_clear_m");
    check_positive(overhang_gap_m, "FlattenConfig.overhang_gap_m");
  }
  /// True when any per-cell filter is on.
  bool cell_filter() const { return vertical_filter || reach_top_filter || overhang_filter; }
};

/// The first index e in [e0, e1] with bins[e] < near, or -1. blocks[b] is the
/// minimum of bins[b·block, (b+1)·block): a block whose minimum is not below
/// `near` is skipped whole (the occlusion grid's upward scan).
inline int first_below(const float* bins, const float* blocks, int block, int e0, int e1, float near) {
  for (int e = e0; e <= e1;) {
    if (e % block == 0 && !(blocks[e / block] < near)) {
      e += block;
      continue;
    }
    if (bins[e] < near) return e;
    ++e;
  }
  return -1;
}

/// What one flatten run yields: the 2D points (a view of the caller's `out`)
/// and the frame's height cells (a view of the Flattener's buffers, empty
/// unless it collects them). Both are valid until the next run.
template <class T>
struct FlattenOutput {
  std::span<const Vec2<T>> points;
  HeightCells cells;
  double tan_up = 0.0;  ///< tan φ_up used (the reach-top / height test's highest beam); 0 when neither ran
};

/// The flatten stage. T is the point scalar (float for sensor data).
template <class T = float>
class Flattener {
 public:
  Flattener() = default;
  /// `cells`: what to record for the height stage (off by default). Its
  /// z_top_m must be > cfg.z_min_m. With occluder_gap_m > 0 the visible top
  /// is occlusion-aware: in the cell's azimuth (1024 bins), the lowest
  /// elevation bin (tan φ in steps of 1/128) above the cell's highest return
  /// that holds a return at least occluder_gap_m nearer caps it (r · tan of
  /// that bin's lower edge): the sensor did not see higher there.
  explicit Flattener(const FlattenConfig& cfg, const HeightCellsConfig& cells = {}) : cfg_(cfg), hc_(cells) {
    cfg_.validate();
    hc_.validate();
    if (hc_.enabled)
      BEVSTRUCT_CHECK(hc_.z_top_m > cfg_.z_min_m, "flatten: height-cell top " << hc_.z_top_m
                                                     << " must be finite and > z_min_m (" << cfg_.z_min_m << ")");
    collect_ = hc_.enabled;
  }
  const FlattenConfig& config() const { return cfg_; }
  const HeightCellsConfig& height_cells_config() const { return hc_; }

  /// Key of the cell that holds (x, y) [m] (the grid of vertical_cell_m).
  std::uint64_t cell_key(double x, double y) const { return grid_cell_key(x, y, 1.0 / cfg_.vertical_cell_m); }

  /// 3D points (sensor frame) → 2D points in `out` (cleared first), and the
  /// frame's height cells when collected. Throws bevstruct::Error on a
  /// non-finite point (it names the index). An empty cloud gives an empty result.
  FlattenOutput<T> run(std::span<const Vec3<T>> points, std::vector<Vec2<T>>& out) {
    out.clear();
    cells_.clear();
    col_start_.clear();
    if (!cfg_.cell_filter() && !collect_) {
      out.reserve(points.size());
      for (std::size_t i = 0; i < points.size(); ++i) {
        const Vec3<T>& p = points[i];
        BEVSTRUCT_CHECK(p.allFinite(), "flatten: point " << i << " is not finite (" << p.x() << ", " << p.y()
                                                         << ", " << p.z() << ")");
        if (keep(p)) out.emplace_back(p.x(), p.y());
      }
      last_tan_up_ = 0.0;
      return output(out);
    }
    band_.clear();
    const bool auto_up = (cfg_.reach_top_filter || collect_) && cfg_.sensor_fov_up_rad == 0.0;
    const double rmin2 = std::max(cfg_.min_range_m * cfg_.min_range_m, 1e-6);
    double tan_up = auto_up ? 0.0 : std::tan(cfg_.sensor_fov_up_rad);
    const double zhi = band_top();
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Vec3<T>& p = points[i];
      BEVSTRUCT_CHECK(p.allFinite(), "flatten: point " << i << " is not finite");
      if (keep(p, zhi)) band_.push_back(p);
      if (auto_up) {  // highest elevation: z / r > tan_up  ⇔  z > tan_up · r (no division, r > 0)
        const double rr = double(p.x()) * p.x() + double(p.y()) * p.y();
        if (rr >= rmin2 && double(p.z()) > 0.0 && double(p.z()) * double(p.z()) > tan_up * tan_up * rr)
          tan_up = double(p.z()) / std::sqrt(rr);
      }
    }
    vertical_filter(out, tan_up, [&](auto&& sink) {
      for (const Vec3<T>& p : points) sink(p);
    });
    return output(out);
  }

  /// Range image (rows × cols, row-major, `range_scale` metres per unit; 0 or
  /// non-finite = no return) + LUT → 2D points. `Range` may be float, double,
  /// uint16_t or uint32_t.
  template <class Range>
  FlattenOutput<T> run_range_image(const BeamLut<T>& lut, std::span<const Range> range, int rows, int cols,
                                   double range_scale, std::vector<Vec2<T>>& out) {
    BEVSTRUCT_CHECK(rows == lut.rows(), "flatten: range image has " << rows << " rows but the beam table has "
                                                                     << lut.rows() << " beams");
    BEVSTRUCT_CHECK(cols == lut.cols(), "flatten: range image has " << cols << " columns but the sensor model has "
                                                                     << lut.cols());
    BEVSTRUCT_CHECK(range.size() == std::size_t(rows) * std::size_t(cols),
                    "flatten: range buffer holds " << range.size() << " values, expected rows*cols = "
                                                   << std::size_t(rows) * cols);
    BEVSTRUCT_CHECK(std::isfinite(range_scale) && range_scale > 0, "flatten: range_scale must be > 0, got " << range_scale);
    out.clear();
    band_.clear();
    cells_.clear();
    col_start_.clear();
    const T scale = T(range_scale);
    const T zmin = T(cfg_.z_min_m), zmax = T(band_top());
    const T rmin2 = T(cfg_.min_range_m * cfg_.min_range_m), rmax2 = T(cfg_.max_range_m * cfg_.max_range_m);
    const bool vf = cfg_.cell_filter() || collect_;
    if (!vf) out.reserve(range.size());
    for (std::size_t k = 0; k < range.size(); ++k) {
      const T r = T(range[k]) * scale;
      if (!(r > T(0)) || !std::isfinite(r)) continue;  // no return
      const Vec3<T> p = r * lut.dir(k) + lut.offset(k);
      const T rr = p.x() * p.x() + p.y() * p.y();
      if (p.z() < zmin || p.z() > zmax || rr < rmin2 || rr > rmax2) continue;
      if (vf)
        band_.push_back(p);
      else
        out.emplace_back(p.x(), p.y());
    }
    if (vf) {
      double tan_up = std::tan(cfg_.sensor_fov_up_rad);
      // auto: the table's highest beam (computed once, when the table is built)
      if ((cfg_.reach_top_filter || collect_) && cfg_.sensor_fov_up_rad == 0.0) tan_up = lut.max_tan_up();
      vertical_filter(out, tan_up, [&](auto&& sink) {  // every return again, for the overhang filter
        for (std::size_t k = 0; k < range.size(); ++k) {
          const T r = T(range[k]) * scale;
          if (r > T(0) && std::isfinite(r)) sink(Vec3<T>(r * lut.dir(k) + lut.offset(k)));
        }
      });
    } else {
      last_tan_up_ = 0.0;
    }
    return output(out);
  }

  /// Range image → 3D points (no band, no range limits), for inspection.
  template <class Range>
  static void unproject(const BeamLut<T>& lut, std::span<const Range> range, double range_scale,
                        std::vector<Vec3<T>>& out) {
    BEVSTRUCT_CHECK(range.size() == std::size_t(lut.rows()) * std::size_t(lut.cols()),
                    "unproject: range buffer holds " << range.size() << " values, expected "
                                                     << std::size_t(lut.rows()) * lut.cols());
    out.clear();
    for (std::size_t k = 0; k < range.size(); ++k) {
      const T r = T(range[k]) * T(range_scale);
      if (!(r > T(0)) || !std::isfinite(r)) continue;
      out.push_back(r * lut.dir(k) + lut.offset(k));
    }
  }

 private:
  FlattenOutput<T> output(const std::vector<Vec2<T>>& out) const {
    return {std::span<const Vec2<T>>(out),
            HeightCells(std::span<const HeightCell>(cells_), col_x0_, std::span<const std::uint32_t>(col_start_)),
            last_tan_up_};
  }
  bool keep(const Vec3<T>& p) const { return keep(p, cfg_.z_max_m); }
  bool keep(const Vec3<T>& p, double zhi) const {
    const double rr = double(p.x()) * p.x() + double(p.y()) * p.y();
    return p.z() >= cfg_.z_min_m && p.z() <= zhi && rr >= cfg_.min_range_m * cfg_.min_range_m &&
           rr <= cfg_.max_range_m * cfg_.max_range_m;
  }
  // Top of the collected band: the 2D band, or the taller height band.
  double band_top() const { return collect_ ? std::max(cfg_.z_max_m, hc_.z_top_m) : cfg_.z_max_m; }

  // Sort the band points by XY cell; keep the cells that pass the filters.
  // tan_up = tan φ_up of the reach-top test (≤ 0: no beam looks up, the
  // visible top is the sensor's height, every cell reaches it).
  // `each_point(sink)` calls sink(p) for every return of the frame, in the
  // band or not (the overhang filter's view under a cell).
  template <class EachPoint>
  void vertical_filter(std::vector<Vec2<T>>& out, double tan_up, EachPoint&& each_point) {
    last_tan_up_ = tan_up;
    const double inv = 1.0 / cfg_.vertical_cell_m;
    sort_by_cell(inv);
    const bool occl = collect_ && hc_.occluder_gap_m > 0.0;
    if (occl) fill_occluders();
    if (cfg_.overhang_filter) fill_under(each_point);
    const T zmax = T(cfg_.z_max_m);
    for (std::size_t a = 0; a < keyed_.size();) {
      std::size_t b = a;
      // lo / hi over the 2D band (the filters), top over the height band.
      T lo = std::numeric_limits<T>::infinity(), hi = -lo, top = -lo;
      while (b < keyed_.size() && keyed_[b].first == keyed_[a].first) {
        const T z = band_[keyed_[b].second].z();
        top = std::max(top, z);
        if (z <= zmax) {
          lo = std::min(lo, z);
          hi = std::max(hi, z);
        }
        ++b;
      }
      const Vec3<T>& q = band_[keyed_[a].second];
      const double r = planar_range(q);
      if (collect_) {
        double vis = std::min(hc_.z_top_m, r * tan_up);
        if (occl && r > 1e-6) vis = std::min(vis, occluded_top(q, double(top), r, std::min(tan_up, vis / r)));
        cells_.push_back({keyed_[a].first, float(top), float(vis), std::uint32_t(b - a)});
      }
      bool keep_cell = hi >= lo;  // the cell has 2D-band returns
      if (keep_cell && cfg_.vertical_filter) keep_cell = double(hi - lo) >= cfg_.min_vertical_span_m;
      if (keep_cell && cfg_.reach_top_filter)
        keep_cell = double(hi) >= std::min(cfg_.z_max_m, r * tan_up) - cfg_.top_tolerance_m - r * cfg_.top_tolerance_per_m;
      if (keep_cell && cfg_.overhang_filter) keep_cell = !overhang(q, double(lo), r);
      if (keep_cell)
        for (std::size_t k = a; k < b; ++k) {
          const Vec3<T>& p = band_[keyed_[k].second];
          if (p.z() <= zmax) out.emplace_back(p.x(), p.y());
        }
      a = b;
    }
    if (collect_) index_columns();
  }

  // Occlusion grid: nearest range per (azimuth, elevation) bin of the band points.
  static constexpr int kAzBins = 1024, kElBins = 192;
  static constexpr double kTanLo = -0.5, kTanStep = 1.0 / 128.0;  // tan φ over [−0.5, 1.0)
  static int az_bin(double x, double y) {  // diamond angle in [0, 4): monotonic in the azimuth, no trig
    double d;
    if (y >= 0)
      d = x >= 0 ? y / (x + y) : 1.0 - x / (-x + y);
    else
      d = x < 0 ? 2.0 - y / (-x - y) : 3.0 + x / (x - y);
    return std::clamp(int(d * (kAzBins / 4.0)), 0, kAzBins - 1);
  }
  // −1 below the grid, kElBins above it (clamped before the cast: a point
  // 1e15 m up at 1 µm range, found by tests/fuzz/fuzz_pipeline, is no UB).
  static int el_bin(double tan_el) {
    const double v = std::floor((tan_el - kTanLo) / kTanStep);
    if (!(v >= 0.0)) return -1;
    return v >= double(kElBins) ? kElBins : int(v);
  }
  // Blocks of kBlock elevation bins keep their minimum too, so that a cell's
  // upward scan skips the blocks with nothing near enough.
  static constexpr int kBlock = 8, kBlocks = kElBins / kBlock;
  static_assert(kElBins % kBlock == 0);
  // Range in the sensor's xy plane: sqrt in double of float coordinates (no
  // overflow, so std::hypot's guards are not needed on this per-point path).
  static double planar_range(const Vec3<T>& p) {
    return std::sqrt(double(p.x()) * double(p.x()) + double(p.y()) * double(p.y()));
  }
  void fill_occluders() {
    constexpr float inf = std::numeric_limits<float>::infinity();
    occ_.assign(std::size_t(kAzBins) * kElBins, inf);  // reuses capacity
    occ_blk_.assign(std::size_t(kAzBins) * kBlocks, inf);
    for (const Vec3<T>& p : band_) {
      const double r = planar_range(p);
      if (r <= 1e-6) continue;
      const int e = el_bin(double(p.z()) / r);
      if (e < 0 || e >= kElBins) continue;
      const std::size_t az = std::size_t(az_bin(p.x(), p.y()));
      float& slot = occ_[az * kElBins + e];
      slot = std::min(slot, float(r));
      float& blk = occ_blk_[az * kBlocks + e / kBlock];
      blk = std::min(blk, float(r));
    }
  }
  // The visible top of a cell at range r whose highest return is `top`, capped
  // by the lowest occluded elevation bin above it (up to tan_vis, the top the
  // sensor could see there): r · tan of that bin's lower edge.
  double occluded_top(const Vec3<T>& q, double top, double r, double tan_vis) const {
    const std::size_t az = std::size_t(az_bin(q.x(), q.y()));
    const std::size_t row = az * kElBins, brow = az * kBlocks;
    const int e0 = std::max(0, el_bin(top / r) + 1), e1 = std::min(kElBins - 1, el_bin(tan_vis));
    const int e = first_below(occ_.data() + row, occ_blk_.data() + brow, kBlock, e0, e1, float(r - hc_.occluder_gap_m));
    return e < 0 ? std::numeric_limits<double>::infinity() : r * (kTanLo + e * kTanStep);
  }

  // The overhang filter's view: the nearest planar range per (azimuth,
  // elevation) bin over every return of the frame, in or out of the band,
  // kept only in the azimuths of the cells the filter will test (a cell's
  // lowest band return at least overhang_clear_m above z_min_m) and their
  // neighbours: the walk reads nothing else, and most returns are skipped
  // after one azimuth bin.
  template <class EachPoint>
  void fill_under(EachPoint&& each_point) {
    need_az_.assign(std::size_t(kAzBins), 0);  // reuses capacity
    const double clear = cfg_.z_min_m + cfg_.overhang_clear_m;
    const T zmax = T(cfg_.z_max_m);  // lo as vertical_filter computes it, so the tested cells are the same
    bool any = false;
    for (std::size_t a = 0; a < keyed_.size();) {
      std::size_t b = a;
      T lo = std::numeric_limits<T>::infinity();
      while (b < keyed_.size() && keyed_[b].first == keyed_[a].first) {
        const T z = band_[keyed_[b].second].z();
        if (z <= zmax) lo = std::min(lo, z);
        ++b;
      }
      if (std::isfinite(lo) && double(lo) >= clear) {
        const Vec3<T>& q = band_[keyed_[a].second];
        const int az = az_bin(q.x(), q.y());
        for (int d = -1; d <= 1; ++d) need_az_[std::size_t((az + d + kAzBins) % kAzBins)] = 1;
        any = true;
      }
      a = b;
    }
    if (under_.size() != std::size_t(kAzBins) * kElBins) under_.resize(std::size_t(kAzBins) * kElBins);
    constexpr float inf = std::numeric_limits<float>::infinity();
    for (int az = 0; az < kAzBins; ++az)
      if (need_az_[std::size_t(az)]) std::fill_n(under_.begin() + std::ptrdiff_t(az) * kElBins, kElBins, inf);
    if (!any) return;
    each_point([&](const Vec3<T>& p) {
      const std::size_t az = std::size_t(az_bin(p.x(), p.y()));
      if (!need_az_[az]) return;
      const double r = planar_range(p);
      if (!(r > 1e-6) || r > cfg_.max_range_m) return;
      const int e = el_bin(double(p.z()) / r);
      if (e < 0 || e >= kElBins) return;
      float& slot = under_[az * kElBins + std::size_t(e)];
      slot = std::min(slot, float(r));
    });
  }
  // True when the band under a cell at range r, whose lowest band return is
  // `lo`, was seen through (the walk down the elevation bins of the file
  // comment). The cell's azimuth bin and its two neighbours are read
  // together: a sensor's columns can sit on the bins' edges (1024 columns,
  // 1024 bins), so a beam and the one under it may fall in adjacent bins.
  bool overhang(const Vec3<T>& q, double lo, double r) const {
    if (lo < cfg_.z_min_m + cfg_.overhang_clear_m || !(r > 1e-6)) return false;
    const int az = az_bin(q.x(), q.y());
    const std::size_t rows[3] = {std::size_t((az + kAzBins - 1) % kAzBins) * kElBins, std::size_t(az) * kElBins,
                                 std::size_t((az + 1) % kAzBins) * kElBins};
    const int top = std::min(el_bin(lo / r) - 1, kElBins - 1), bottom = std::max(0, el_bin(cfg_.z_min_m / r));
    for (int e = top; e >= bottom; --e) {
      const float n = std::min({under_[rows[0] + std::size_t(e)], under_[rows[1] + std::size_t(e)],
                                under_[rows[2] + std::size_t(e)]});
      if (!(n < std::numeric_limits<float>::infinity())) continue;  // no return in this bin
      if (double(n) <= r - cfg_.overhang_gap_m) return false;         // something nearer stands under it
      if (double(n) < r + cfg_.overhang_gap_m) continue;              // the same surface, lower down
      return true;                                                    // only farther returns: seen through
    }
    return false;  // the surface reaches the band's bottom (or nothing was seen under it)
  }

  // Column index of cells_ (skipped for absurd spans: lookups then search all cells).
  void index_columns() {
    col_start_.clear();
    if (cells_.empty()) return;
    auto cx_of = [](std::uint64_t key) { return std::int64_t(key >> 32) - 2147483648LL; };
    const std::int64_t x0 = cx_of(cells_.front().key), x1 = cx_of(cells_.back().key);
    if (x1 - x0 > (1 << 20)) return;
    col_x0_ = std::int32_t(x0);
    col_start_.assign(std::size_t(x1 - x0 + 2), 0u);
    std::size_t c = 0;
    for (std::int64_t x = x0; x <= x1 + 1; ++x) {
      while (c < cells_.size() && cx_of(cells_[c].key) < x) ++c;
      col_start_[std::size_t(x - x0)] = std::uint32_t(c);
    }
  }

  // keyed_ = (cell key, band index) sorted by key, then index. A frame whose
  // cells span fewer than 2^32 (the usual case: a 60 m range is 2400 cells a
  // side) is sorted by a two-pass LSD radix sort on the compact index
  // (cx − min)·H + (cy − min), which orders like the key; otherwise std::sort.
  void sort_by_cell(double inv) {
    const std::size_t n = band_.size();
    keyed_.resize(n);
    cxy_.resize(n);
    std::int32_t x0 = std::numeric_limits<std::int32_t>::max(), y0 = x0, x1 = std::numeric_limits<std::int32_t>::min(),
                 y1 = x1;
    for (std::size_t i = 0; i < n; ++i) {
      const std::int32_t cx = grid_cell_of(double(band_[i].x()), inv), cy = grid_cell_of(double(band_[i].y()), inv);
      cxy_[i] = {cx, cy};
      x0 = std::min(x0, cx);
      x1 = std::max(x1, cx);
      y0 = std::min(y0, cy);
      y1 = std::max(y1, cy);
      keyed_[i] = {grid_cell_pack(cx, cy), static_cast<std::uint32_t>(i)};
    }
    if (n == 0) return;
    const std::uint64_t W = std::uint64_t(std::int64_t(x1) - x0) + 1, H = std::uint64_t(std::int64_t(y1) - y0) + 1;
    if (n < 4096 || W > 0xffffffffull || H > 0xffffffffull || W * H > 0xffffffffull) {  // W, H ≤ 2^32 first: no wrap
      std::sort(keyed_.begin(), keyed_.end());
      return;
    }
    // Stable LSD radix on the compact index, 16 bits per pass; ties keep the band order.
    compact_.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      compact_[i] = std::uint32_t(std::uint64_t(std::int64_t(cxy_[i].first) - x0) * H +
                                  std::uint64_t(std::int64_t(cxy_[i].second) - y0));
    order_.resize(n);
    tmp_.resize(n);
    for (std::size_t i = 0; i < n; ++i) order_[i] = std::uint32_t(i);
    hist_.resize(65536);
    for (int pass = 0; pass < 2; ++pass) {
      const int shift = 16 * pass;
      std::fill(hist_.begin(), hist_.end(), 0u);
      for (std::size_t i = 0; i < n; ++i) ++hist_[(compact_[order_[i]] >> shift) & 0xffff];
      std::uint32_t sum = 0;
      for (auto& h : hist_) {
        const std::uint32_t c = h;
        h = sum;
        sum += c;
      }
      for (std::size_t i = 0; i < n; ++i) tmp_[hist_[(compact_[order_[i]] >> shift) & 0xffff]++] = order_[i];
      order_.swap(tmp_);
    }
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t j = order_[i];
      keyed_[i] = {grid_cell_pack(cxy_[j].first, cxy_[j].second), j};
    }
  }

  FlattenConfig cfg_{};
  HeightCellsConfig hc_{};
  bool collect_ = false;
  std::vector<float> occ_;  // kAzBins × kElBins nearest ranges (fill_occluders)
  std::vector<float> occ_blk_;  // kAzBins × kBlocks: the minimum of each block of occ_
  std::vector<float> under_;    // kAzBins × kElBins nearest ranges of every return (overhang filter)
  std::vector<std::uint8_t> need_az_;  // the azimuth bins under_ holds this frame
  double last_tan_up_ = 0.0;
  std::vector<HeightCell> cells_;
  std::int32_t col_x0_ = 0;
  std::vector<std::uint32_t> col_start_;
  std::vector<Vec3<T>> band_;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed_;
  std::vector<std::pair<std::int32_t, std::int32_t>> cxy_;
  std::vector<std::uint32_t> compact_, order_, tmp_, hist_;
};

}  // namespace bevstruct
