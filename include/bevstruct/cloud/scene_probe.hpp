#pragma once
/// @file What the first frames of an input say about the sensor and the
/// building: the measurements that the automatic configuration rests on.
///
/// Input: a few frames, each a 3D cloud in its sensor frame, with the frame's
/// T_map_sensor when it has one. Measured:
///  - **planar**: every |z| ≤ planar_z_m, i.e. a 2D scan written as 3D;
///  - **rings**, in the sensor frame (tilt moves a ring's elevation with the
///    azimuth, so no levelling here): the elevations φ = atan2(z, ‖(x, y)‖)
///    of the returns with ‖(x, y)‖ ≥ ring_min_range_m in bins of
///    elevation_bin_rad; a ring is a run of occupied bins (≥ ring_min_fraction
///    of the returns, and ≥ 2), runs one empty bin apart joined. A beam's
///    returns share its elevation whatever they hit, so a spinning sensor
///    gives one narrow run a beam. A pattern is **non-repetitive** (a Livox
///    rosette) when its occupied bins fill more than half of [φ_min, φ_max];
///  - **top gap**: the elevation step below the highest ring [rad]: how far
///    under the top of what the sensor can see a wall's highest return can
///    sit, per metre of range (one bin for a non-repetitive pattern);
///  - **floor and ceiling**, in the levelled sensor frame (z up; levelled with
///    the pose's roll and pitch when there is one): the fullest floor_bin_m
///    bin of the z histogram below −min_clearance_m (floor) and above
///    +min_clearance_m (ceiling) that is a peak: it holds ≥ min_surface_fraction
///    of the returns and ≥ 3 times the mean of the bins 5–10 bins away on
///    both sides. A floor or a ceiling is a plane of returns at one height;
///    walls spread their returns over many bins, thinning with the height, a
///    slope and not a peak. Rings meeting the walls where they are nearest
///    make narrow peaks too, so a surface must also end the view: at most 5 %
///    of the returns on its side of the sensor lie more than 0.1 m beyond it.
///    The
///    height is the median of the returns within one bin of the peak;
///  - **azimuth coverage** [rad]: 2π minus the widest azimuth gap without
///    returns, in 1° bins (a 2D scanner that sees a half-plane gives ≈ π);
///  - **azimuth step** [rad]: the median gap between azimuth-neighbouring
///    returns of a frame (gaps under 1e-5 rad, a ring's repeats, skipped): a
///    2D scanner's beam spacing, whatever share of its beams returned;
///  - **scale**: the median and 90th percentile of the planar range.
/// Histograms are fixed arrays, the per-frame buffers are members: probing
/// allocates once.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "bevstruct/cloud/level.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Parameters of the scene probe.
struct SceneProbeConfig {
  double planar_z_m = 1e-3;           ///< a cloud whose every |z| is at most this is a 2D scan [m], ≥ 0
  double ring_min_range_m = 3.0;      ///< returns nearer than this do not measure rings [m], ≥ 0 (an origin
                                      ///< offset of a few cm blurs a ring at short range)
  double elevation_bin_rad = 0.0005;  ///< elevation histogram bin [rad] (0.03°), > 0
  double ring_min_fraction = 2e-4;    ///< a bin is occupied with this fraction of the ring returns, in [0, 1)
  double floor_bin_m = 0.02;          ///< z histogram bin [m], > 0
  double min_clearance_m = 0.15;      ///< floor below −this, ceiling above +this [m], ≥ 0
  double min_surface_fraction = 0.002;  ///< a floor or ceiling bin holds at least this fraction of the returns, in (0, 1)
  int min_surface_returns = 50;       ///< … and at least this many returns, ≥ 1

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_non_negative(planar_z_m, "SceneProbeConfig.planar_z_m");
    check_non_negative(ring_min_range_m, "SceneProbeConfig.ring_min_range_m");
    BEVSTRUCT_CHECK(std::isfinite(elevation_bin_rad) && elevation_bin_rad > 1e-6 && elevation_bin_rad < 0.1,
                    "SceneProbeConfig.elevation_bin_rad must be in (1e-6, 0.1), got " << elevation_bin_rad);
    BEVSTRUCT_CHECK(ring_min_fraction >= 0 && ring_min_fraction < 1,
                    "SceneProbeConfig.ring_min_fraction must be in [0, 1), got " << ring_min_fraction);
    BEVSTRUCT_CHECK(std::isfinite(floor_bin_m) && floor_bin_m >= 0.005 && floor_bin_m <= 1.0,
                    "SceneProbeConfig.floor_bin_m must be in [0.005, 1], got " << floor_bin_m);
    check_non_negative(min_clearance_m, "SceneProbeConfig.min_clearance_m");
    BEVSTRUCT_CHECK(min_surface_fraction > 0 && min_surface_fraction < 1,
                    "SceneProbeConfig.min_surface_fraction must be in (0, 1), got " << min_surface_fraction);
    BEVSTRUCT_CHECK(min_surface_returns >= 1, "SceneProbeConfig.min_surface_returns must be >= 1");
  }
};

/// What the probe measured. Heights are in the levelled sensor frame [m].
struct SceneProbeResult {
  std::size_t frames = 0;        ///< frames probed
  std::size_t returns = 0;       ///< returns probed
  bool posed = false;            ///< every frame had a pose
  bool planar = false;           ///< every |z| ≤ planar_z_m: a 2D scan
  int rings = 0;                 ///< rings found (0 when planar or without returns ≥ ring_min_range_m)
  bool non_repetitive = false;   ///< the elevations fill the field of view (no rings)
  double elevation_min_rad = 0;  ///< lowest ring (or elevation) [rad]
  double elevation_max_rad = 0;  ///< highest ring (or elevation) φ_up [rad]
  double top_gap_rad = 0;        ///< elevation step under the highest ring [rad] (0 with one ring)
  double mean_gap_rad = 0;       ///< (φ_max − φ_min) / (rings − 1) [rad] (0 with one ring)
  std::optional<double> floor_z_m;    ///< the floor's height, levelled sensor frame (< 0) [m]
  double floor_fraction = 0;          ///< fraction of the returns in the floor's bins
  std::optional<double> ceiling_z_m;  ///< the ceiling's height, levelled sensor frame (> 0) [m]
  double ceiling_fraction = 0;        ///< fraction of the returns in the ceiling's bins
  double azimuth_coverage_rad = 0;    ///< 2π minus the widest azimuth gap [rad]
  double azimuth_step_rad = 0;        ///< median azimuth gap between neighbouring returns of a frame [rad]
  double range_median_m = 0;          ///< median planar range [m]
  double range_p90_m = 0;             ///< 90th percentile of the planar range [m]
};

/// The scene probe (see the file comment). Reusable: run() clears its state.
class SceneProbe {
 public:
  explicit SceneProbe(SceneProbeConfig cfg = {}) : cfg_(cfg) { cfg_.validate(); }
  const SceneProbeConfig& config() const { return cfg_; }

  /// Probes the frames; `poses[i]` (T_map_sensor) levels frame i for the floor
  /// and the ceiling, and may be empty (no poses) or one a frame. Throws
  /// bevstruct::Error on a non-finite point, a bad pose or mismatched sizes.
  SceneProbeResult run(std::span<const std::span<const Vec3f>> frames,
                       std::span<const std::optional<Mat4<double>>> poses = {}) {
    BEVSTRUCT_CHECK(poses.empty() || poses.size() == frames.size(),
                    "SceneProbe: " << poses.size() << " poses for " << frames.size() << " frames");
    SceneProbeResult r;
    r.frames = frames.size();
    r.posed = !frames.empty() && !poses.empty() &&
              std::all_of(poses.begin(), poses.end(), [](const auto& p) { return p.has_value(); });
    elev_.fill(0);
    zhist_.fill(0);
    az_.fill(0);
    z_.clear();
    range_.clear();
    steps_.clear();
    double max_abs_z = 0;
    std::size_t ring_returns = 0;
    for (std::size_t f = 0; f < frames.size(); ++f) {
      Mat3<float> R = Mat3<float>::Identity();
      if (!poses.empty() && poses[f]) R = level_pose(*poses[f]).R_level.cast<float>();
      const std::span<const Vec3f> pts = frames[f];
      frame_az_.clear();
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const Vec3f& p = pts[i];
        BEVSTRUCT_CHECK(p.allFinite(), "SceneProbe: frame " << f << " point " << i << " is not finite");
        const double rr = std::hypot(double(p.x()), double(p.y()));
        if (!(rr > 1e-6)) continue;
        ++r.returns;
        max_abs_z = std::max(max_abs_z, double(std::abs(p.z())));
        range_.push_back(float(rr));
        const double azimuth = std::atan2(double(p.y()), double(p.x()));
        az_[std::size_t(std::clamp(int((azimuth + kPi<double>) * (180.0 / kPi<double>)), 0, 359))]++;
        frame_az_.push_back(float(azimuth));
        if (rr >= cfg_.ring_min_range_m) {
          const int b = int(std::floor((std::atan2(double(p.z()), rr) + kHalfPi) / cfg_.elevation_bin_rad));
          elev_[std::size_t(std::clamp(b, 0, kElev - 1))]++;
          ++ring_returns;
        }
        z_.push_back((R * p).z());
      }
      std::sort(frame_az_.begin(), frame_az_.end());
      for (std::size_t i = 1; i < frame_az_.size(); ++i)
        if (frame_az_[i] - frame_az_[i - 1] > 1e-5f) steps_.push_back(frame_az_[i] - frame_az_[i - 1]);
    }
    if (r.returns == 0) return r;
    r.planar = max_abs_z <= cfg_.planar_z_m;
    measure_rings(r, ring_returns);
    if (!r.planar) measure_surfaces(r);
    r.azimuth_coverage_rad = coverage();
    if (!steps_.empty()) {
      const auto ms = steps_.begin() + std::ptrdiff_t(steps_.size() / 2);
      std::nth_element(steps_.begin(), ms, steps_.end());
      r.azimuth_step_rad = *ms;
    }
    const auto mid = range_.begin() + std::ptrdiff_t(range_.size() / 2);
    std::nth_element(range_.begin(), mid, range_.end());
    r.range_median_m = *mid;
    const auto p90 = range_.begin() + std::ptrdiff_t(std::min(range_.size() - 1, range_.size() * 9 / 10));
    std::nth_element(range_.begin(), p90, range_.end());
    r.range_p90_m = *p90;
    return r;
  }

 private:
  static constexpr double kHalfPi = 1.5707963267948966;
  static constexpr int kElev = 6400;  // bins of ≥ 0.5 mrad over [−π/2, π/2]
  static constexpr int kZ = 1000;     // z bins over [−10, 10) m at ≥ 2 cm
  static constexpr double kPeak = 3.0;
  static constexpr double kMaxBeyond = 0.05;

  void measure_rings(SceneProbeResult& r, std::size_t ring_returns) {
    if (r.planar || ring_returns == 0) return;
    const int nb = std::min(kElev, int(std::ceil(kPi<double> / cfg_.elevation_bin_rad)));
    const double need = std::max(2.0, cfg_.ring_min_fraction * double(ring_returns));
    int first = -1, last = -1, occupied = 0;
    std::vector<std::pair<double, double>>& rings = rings_;  // (sum φ·n, n) per ring
    rings.clear();
    int gap = 2;  // empty bins since the last occupied one
    for (int b = 0; b < nb; ++b) {
      const double n = double(elev_[std::size_t(b)]);
      if (n < need) {
        ++gap;
        continue;
      }
      const double phi = (b + 0.5) * cfg_.elevation_bin_rad - kHalfPi;
      if (gap > 1) rings.emplace_back(0.0, 0.0);
      rings.back().first += phi * n;
      rings.back().second += n;
      gap = 0;
      ++occupied;
      if (first < 0) first = b;
      last = b;
    }
    if (rings.empty()) return;
    r.elevation_min_rad = (first + 0.5) * cfg_.elevation_bin_rad - kHalfPi;
    r.elevation_max_rad = (last + 0.5) * cfg_.elevation_bin_rad - kHalfPi;
    const int span = last - first + 1;
    r.non_repetitive = span >= 8 && occupied * 2 > span;
    if (r.non_repetitive) {
      r.rings = 0;
      r.top_gap_rad = r.mean_gap_rad = cfg_.elevation_bin_rad;
      return;
    }
    r.rings = int(rings.size());
    if (r.rings >= 2) {
      const double top = rings[rings.size() - 1].first / rings[rings.size() - 1].second;
      const double below = rings[rings.size() - 2].first / rings[rings.size() - 2].second;
      const double bottom = rings[0].first / rings[0].second;
      r.elevation_max_rad = top;
      r.elevation_min_rad = bottom;
      r.top_gap_rad = top - below;
      r.mean_gap_rad = (top - bottom) / (r.rings - 1);
    } else {
      r.elevation_min_rad = r.elevation_max_rad = rings[0].first / rings[0].second;
    }
  }

  void measure_surfaces(SceneProbeResult& r) {
    const double bin = cfg_.floor_bin_m;
    for (float z : z_) {
      const int b = int(std::floor((double(z) + 10.0) / bin));
      if (b >= 0 && b < kZ) zhist_[std::size_t(b)]++;
    }
    const int nb = std::min(kZ, int(20.0 / bin));
    const double need = std::max(double(cfg_.min_surface_returns), cfg_.min_surface_fraction * double(z_.size()));
    // A surface is a peak: its bin holds at least kPeak times the mean of the
    // bins 5-10 away on both sides (walls give a slope, not a peak).
    auto background = [&](int b) {
      double sum = 0;
      int n = 0;
      for (int o = 5; o <= 10; ++o)
        for (int j : {b - o, b + o})
          if (j >= 0 && j < nb) {
            sum += zhist_[std::size_t(j)];
            ++n;
          }
      return n ? sum / n : 0.0;
    };
    // ... and nothing lies beyond it: at most kMaxBeyond of the returns on its
    // side of the sensor lie more than 0.1 m past it (a ceiling or a floor
    // ends the view; rings meeting the walls where they are nearest also make
    // narrow z peaks, but the walls go on past them).
    std::size_t n_above = 0, n_below = 0;
    for (float z : z_) {
      n_above += double(z) >= cfg_.min_clearance_m;
      n_below += double(z) <= -cfg_.min_clearance_m;
    }
    auto nothing_beyond = [&](int b, bool is_floor) {
      const double lo = (b - 1) * bin - 10.0 - 0.1, hi = (b + 2) * bin - 10.0 + 0.1;
      std::size_t beyond = 0;
      for (float z : z_) beyond += is_floor ? double(z) < lo : double(z) > hi;
      return double(beyond) <= kMaxBeyond * double(is_floor ? n_below : n_above);
    };
    auto fullest = [&](bool below) -> int {
      candidates_.clear();
      for (int b = 0; b < nb; ++b) {
        const double lo = b * bin - 10.0, hi = lo + bin;
        if (below ? !(hi <= -cfg_.min_clearance_m) : !(lo >= cfg_.min_clearance_m)) continue;
        const double c = zhist_[std::size_t(b)];
        if (c >= need && c >= kPeak * background(b)) candidates_.push_back(b);
      }
      std::sort(candidates_.begin(), candidates_.end(),
                [&](int a, int b) { return zhist_[std::size_t(a)] > zhist_[std::size_t(b)]; });
      for (std::size_t k = 0; k < std::min<std::size_t>(candidates_.size(), 4); ++k)
        if (nothing_beyond(candidates_[k], below)) return candidates_[k];
      return -1;
    };
    auto surface = [&](int b, std::optional<double>& z_out, double& fraction) {
      if (b < 0) return;
      const double lo = (b - 1) * bin - 10.0, hi = (b + 2) * bin - 10.0;
      near_.clear();
      for (float z : z_)
        if (z >= lo && z < hi) near_.push_back(z);
      const auto mid = near_.begin() + std::ptrdiff_t(near_.size() / 2);
      std::nth_element(near_.begin(), mid, near_.end());
      z_out = double(*mid);
      fraction = double(near_.size()) / double(z_.size());
    };
    surface(fullest(true), r.floor_z_m, r.floor_fraction);
    surface(fullest(false), r.ceiling_z_m, r.ceiling_fraction);
  }

  double coverage() const {
    int widest = 0;
    for (int s = 0; s < 360; ++s) {  // widest circular run of empty 1° bins
      if (az_[std::size_t(s)] != 0 || az_[std::size_t((s + 359) % 360)] == 0) continue;
      int n = 0;
      while (n < 360 && az_[std::size_t((s + n) % 360)] == 0) ++n;
      widest = std::max(widest, n);
    }
    if (widest == 0 && az_[0] == 0) widest = 360;  // every bin empty
    return double(360 - widest) * kPi<double> / 180.0;
  }

  SceneProbeConfig cfg_;
  std::array<std::uint32_t, kElev> elev_{};
  std::array<std::uint32_t, kZ> zhist_{};
  std::array<std::uint32_t, 360> az_{};
  std::vector<float> z_, range_, near_, frame_az_, steps_;
  std::vector<int> candidates_;
  std::vector<std::pair<double, double>> rings_;
};

}  // namespace bevstruct
