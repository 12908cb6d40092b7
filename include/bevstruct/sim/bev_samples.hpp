#pragma once
/// @file YOLO-OBB training samples rendered from simulated scans, and the
/// dataset writer (Ultralytics layout).
///
/// One sample = one simulated scan → flatten z band → (optional) rotation
/// about the sensor → Rasterizer at bev_resolution_m_per_px on a square BEV
/// of S = round(2E / res) px with the sensor at its centre → speckle →
/// cv::INTER_AREA resize to image_size_px N (grey levels; exactly the crop +
/// area resize of the YOLO preprocessing with crop half extent E).
///
/// Pixel mapping (edge coordinates, pixel k spans [k, k+1)): the BEV grid is
/// BevGrid(res, S, S, S/2 − 0.5, S/2 − 0.5), so a sensor-frame point (x, y)
/// (after the rotation) has BEV edge coordinates (S/2 − y/res, S/2 − x/res)
/// and output coordinates q = that · N/S. Labels are q / N (0..1).
///
/// Labels (class 0 = wall, 1 = column), from the returns of this very scan:
///  - wall: the direct returns on one face line (FaceLineIndex) inside the
///    crop, sorted along the line and split at gaps > max_gap_m; a piece with
///    ≥ min_wall_points and ≥ min_wall_length_m gives one box whose long axis
///    runs along the face from the first to the last return and whose short
///    side is the band the returns occupy: 2·(max |d − d̄| + res/2 +
///    dilation·res), d the signed distance to the face, floored at min_box_px
///    output pixels; the centre line is clipped to the crop square;
///  - column: ≥ min_column_points direct returns → its footprint (radius or
///    half side, + res/2 + dilation·res), square boxes oriented like the
///    column (round ones axis-aligned in the image);
///  - everything else is background: furniture, cars, pedestrians, speckle,
///    and glass phantoms (kRayReflected). Glass panes are labelled walls when
///    label_glass and their sparse returns pass the same gap/length rule.
/// With a per-cell filter in `flatten` (the reach-top filter), the image and
/// the labels take only the returns of the cells that the Flattener keeps:
/// the image the pipeline's own flatten stage gives.

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <array>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <unordered_set>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/sim/floorplan.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scenarios.hpp"
#include "bevstruct/sim/visibility.hpp"

namespace bevstruct::sim {

/// How one sample is rendered and labelled.
struct BevSampleConfig {
  int image_size_px = 320;                ///< output side N [px], 16..4096
  double crop_half_extent_m = 8.0;        ///< half side E of the square crop around the sensor [m]
  double bev_resolution_m_per_px = 0.02;  ///< rasterisation resolution before the resize [m/px]
  double rotation_rad = 0.0;              ///< rotation of the scan about the sensor [rad]
  int dilation_px = 0;                    ///< Rasterizer dilation [BEV px] (thick bands), 0..4
  FlattenConfig flatten{};                ///< z band and range limits (sensor frame)
  double speckle_per_m2 = 0.0;            ///< isolated random BEV pixels per m² of crop
  int sector_dropouts = 0;                ///< azimuth sectors without returns (missing data), 0..16
  double sector_width_rad = 0.35;         ///< width of each such sector [rad]
  double max_gap_m = 0.3;                 ///< a wall box splits at gaps longer than this [m]
  int min_wall_points = 6;                ///< returns a wall piece needs
  double min_wall_length_m = 0.3;         ///< shorter wall pieces are not labelled [m]
  int min_column_points = 8;              ///< returns a column needs
  double min_box_px = 2.0;                ///< smallest short side of a box [output px]
  bool label_glass = true;                ///< label glass panes (phantoms are never labelled)

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(image_size_px >= 16 && image_size_px <= 4096,
                    "BevSampleConfig.image_size_px must be in [16, 4096], got " << image_size_px);
    check_positive(crop_half_extent_m, "BevSampleConfig.crop_half_extent_m");
    check_positive(bev_resolution_m_per_px, "BevSampleConfig.bev_resolution_m_per_px");
    BEVSTRUCT_CHECK(2 * crop_half_extent_m / bev_resolution_m_per_px <= kMaxBevSize,
                    "BevSampleConfig: crop of ±" << crop_half_extent_m << " m at " << bev_resolution_m_per_px
                                                << " m/px exceeds " << kMaxBevSize << " px");
    check_finite(rotation_rad, "BevSampleConfig.rotation_rad");
    BEVSTRUCT_CHECK(dilation_px >= 0 && dilation_px <= 4, "BevSampleConfig.dilation_px must be in [0, 4], got " << dilation_px);
    flatten.validate();
    check_non_negative(speckle_per_m2, "BevSampleConfig.speckle_per_m2");
    BEVSTRUCT_CHECK(sector_dropouts >= 0 && sector_dropouts <= 16, "BevSampleConfig.sector_dropouts must be in [0, 16]");
    check_positive(sector_width_rad, "BevSampleConfig.sector_width_rad");
    check_positive(max_gap_m, "BevSampleConfig.max_gap_m");
    BEVSTRUCT_CHECK(min_wall_points >= 2, "BevSampleConfig.min_wall_points must be >= 2");
    check_non_negative(min_wall_length_m, "BevSampleConfig.min_wall_length_m");
    BEVSTRUCT_CHECK(min_column_points >= 1, "BevSampleConfig.min_column_points must be >= 1");
    check_non_negative(min_box_px, "BevSampleConfig.min_box_px");
  }
  /// BEV side S [px].
  int bev_side_px() const { return std::max(1, int(std::lround(2.0 * crop_half_extent_m / bev_resolution_m_per_px))); }
};

/// One oriented box in output-image edge coordinates [px] (corners in order).
struct ObbLabel {
  int cls = 0;                      ///< 0 = wall, 1 = column
  std::array<Vec2d, 4> corners_px;  ///< (u, v) corners [output px]
};

/// A rendered sample.
struct BevSample {
  cv::Mat image;                   ///< CV_8UC1, N × N
  std::vector<ObbLabel> labels;    ///< boxes
  std::size_t points_in_crop = 0;  ///< returns that reached the image
};

/// Renders samples of one scene; keeps its buffers and the face-line index.
class BevSampleRenderer {
 public:
  /// Renders `frame` (simulated in `scene` at T_map_sensor, a level pose)
  /// with `cfg`; `seed` drives speckle and sector dropouts.
  void run(const Scene& scene, const SimFrame& frame, const Eigen::Matrix4d& T_map_sensor, const BevSampleConfig& cfg,
           std::uint64_t seed, BevSample& out) {
    cfg.validate();
    if (bound_ != &scene || bound_faces_ != scene.faces().size()) {
      lines_.build(scene);
      bound_ = &scene;
      bound_faces_ = scene.faces().size();
    }
    detail::SplitMix64 rng{seed ^ 0xA5A5A5A5ULL};
    const double E = cfg.crop_half_extent_m, res = cfg.bev_resolution_m_per_px;
    const int S = cfg.bev_side_px(), N = cfg.image_size_px;
    const double out_per_bev = double(N) / S;
    const double c = std::cos(cfg.rotation_rad), s = std::sin(cfg.rotation_rad);
    // Missing-return sectors (sensor-frame azimuth, before rotation).
    std::array<double, 16> sector_lo{};
    for (int k = 0; k < cfg.sector_dropouts; ++k) sector_lo[std::size_t(k)] = (rng.uniform() * 2 - 1) * kPi<double>;
    auto dropped = [&](float x, float y) {
      if (cfg.sector_dropouts == 0) return false;
      const double a = std::atan2(double(y), double(x));
      for (int k = 0; k < cfg.sector_dropouts; ++k) {
        double d = a - sector_lo[std::size_t(k)];
        d -= 2 * kPi<double> * std::floor(d / (2 * kPi<double>));
        if (d < cfg.sector_width_rad) return true;
      }
      return false;
    };
    pts2_.clear();
    hits_.clear();
    col_hits_.clear();
    const FlattenConfig& fc = cfg.flatten;
    const bool cells = fc.cell_filter();
    if (cells) {  // the cells the pipeline's flatten stage keeps (the reach-top filter)
      Flattener<float> flat(fc);
      pts3_.clear();
      for (const Eigen::Vector4f& p : frame.points) pts3_.emplace_back(p.x(), p.y(), p.z());
      flat.run(std::span<const Vec3f>(pts3_), kept2_);
      kept_.clear();
      for (const Vec2f& q : kept2_) kept_.insert(flat.cell_key(q.x(), q.y()));
    }
    const double inv_cell = 1.0 / fc.vertical_cell_m;
    const Eigen::Matrix3d R = T_map_sensor.block<3, 3>(0, 0);
    const Eigen::Vector3d t = T_map_sensor.block<3, 1>(0, 3);
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
      const Eigen::Vector4f& p = frame.points[i];
      const double rr = double(p.x()) * p.x() + double(p.y()) * p.y();
      if (p.z() < fc.z_min_m || p.z() > fc.z_max_m || rr < fc.min_range_m * fc.min_range_m ||
          rr > fc.max_range_m * fc.max_range_m)
        continue;
      if (cells && !kept_.contains(grid_cell_key(p.x(), p.y(), inv_cell))) continue;
      if (dropped(p.x(), p.y())) continue;
      const Vec2f q(float(c * p.x() - s * p.y()), float(s * p.x() + c * p.y()));
      if (std::abs(q.x()) > E || std::abs(q.y()) > E) continue;
      pts2_.push_back(q);
      const std::size_t k = std::size_t(frame.point_pixel[i]);
      if (frame.flags[k] & kRayReflected) continue;
      const int prism = frame.prism[k];
      if (prism < 0) continue;
      const Prism& pr = scene.prisms()[prism];
      if (pr.kind == PrimitiveKind::kColumn) {
        col_hits_.push_back(prism);
        continue;
      }
      const int line = lines_.line_of_face(frame.face[k]);
      if (line < 0) continue;
      const auto& L = lines_.lines()[line];
      if (L.glass && !cfg.label_glass) continue;
      const Eigen::Vector3d pm = R * p.head<3>().cast<double>() + t;
      const Vec2d pm2(pm.x(), pm.y());
      hits_.push_back({line, L.direction().dot(pm2), L.normal.dot(pm2) - L.offset});
    }
    out.points_in_crop = pts2_.size();
    // Image: rasterise at the BEV resolution, sensor at the centre, then area-resize.
    RasterizeConfig rc;
    rc.grid = BevGrid(res, S, S, S / 2.0 - 0.5, S / 2.0 - 0.5);
    rc.dilation_px = cfg.dilation_px;
    Rasterizer raster(rc);
    raster.run(std::span<const Vec2f>(pts2_), bev_);
    const long n_speckle = std::lround(cfg.speckle_per_m2 * 4 * E * E);
    for (long k = 0; k < n_speckle; ++k)
      bev_.at<std::uint8_t>(std::min(S - 1, int(rng.uniform() * S)), std::min(S - 1, int(rng.uniform() * S))) = kOccupied;
    if (S == N)
      bev_.copyTo(out.image);
    else
      cv::resize(bev_, out.image, cv::Size(N, N), 0, 0, cv::INTER_AREA);
    // Labels.
    out.labels.clear();
    const double m_per_out = res / out_per_bev;
    const double grow = 0.5 * res + cfg.dilation_px * res;
    const Eigen::Matrix4d T_sensor_map = T_map_sensor.inverse();
    const Eigen::Matrix2d Rs = T_sensor_map.block<2, 2>(0, 0);  // level sensor: the 2D part is exact
    const Vec2d ts = T_sensor_map.block<2, 1>(0, 3);
    auto to_rot_sensor = [&](const Vec2d& pm) {  // map → rotated sensor frame
      const Vec2d ps = Rs * pm + ts;
      return Vec2d(c * ps.x() - s * ps.y(), s * ps.x() + c * ps.y());
    };
    auto to_img = [&](const Vec2d& q) {  // rotated sensor frame → output edge coordinates
      return Vec2d((S / 2.0 - q.y() / res) * out_per_bev, (S / 2.0 - q.x() / res) * out_per_bev);
    };
    std::sort(hits_.begin(), hits_.end(), [](const Hit& a, const Hit& b) {
      return a.line != b.line ? a.line < b.line : a.s < b.s;
    });
    for (std::size_t a = 0; a < hits_.size();) {
      std::size_t b = a + 1;
      while (b < hits_.size() && hits_[b].line == hits_[a].line && hits_[b].s - hits_[b - 1].s <= cfg.max_gap_m) ++b;
      if (int(b - a) >= cfg.min_wall_points && hits_[b - 1].s - hits_[a].s >= cfg.min_wall_length_m) {
        const auto& L = lines_.lines()[std::size_t(hits_[a].line)];
        double dm = 0;
        for (std::size_t k = a; k < b; ++k) dm += hits_[k].d;
        dm /= double(b - a);
        double dev = 0;
        for (std::size_t k = a; k < b; ++k) dev = std::max(dev, std::abs(hits_[k].d - dm));
        const double half_w = std::max(dev + grow, 0.5 * cfg.min_box_px * m_per_out);
        // Centre line in the rotated sensor frame, clipped to the crop square.
        Vec2d p1 = to_rot_sensor((L.offset + dm) * L.normal + (hits_[a].s - grow) * L.direction());
        Vec2d p2 = to_rot_sensor((L.offset + dm) * L.normal + (hits_[b - 1].s + grow) * L.direction());
        if (clip_to_square(p1, p2, E) && (p2 - p1).norm() >= cfg.min_wall_length_m) {
          const Vec2d dir = (p2 - p1).normalized(), nrm(-dir.y(), dir.x());
          ObbLabel lab;
          lab.cls = 0;
          lab.corners_px = {to_img(p1 + half_w * nrm), to_img(p2 + half_w * nrm), to_img(p2 - half_w * nrm),
                            to_img(p1 - half_w * nrm)};
          out.labels.push_back(lab);
        }
      }
      a = b;
    }
    std::sort(col_hits_.begin(), col_hits_.end());
    for (std::size_t a = 0; a < col_hits_.size();) {
      std::size_t b = a;
      while (b < col_hits_.size() && col_hits_[b] == col_hits_[a]) ++b;
      const Prism& pr = scene.prisms()[std::size_t(col_hits_[a])];
      const Vec2d cs = to_rot_sensor(pr.center);
      if (int(b - a) >= cfg.min_column_points && std::abs(cs.x()) <= E && std::abs(cs.y()) <= E) {
        ObbLabel lab;
        lab.cls = 1;
        if (pr.round) {
          const double r = std::max(pr.radius_m + grow, 0.5 * cfg.min_box_px * m_per_out);
          lab.corners_px = {to_img(cs + Vec2d(r, r)), to_img(cs + Vec2d(r, -r)), to_img(cs + Vec2d(-r, -r)),
                            to_img(cs + Vec2d(-r, r))};
        } else {
          const Face& f0 = scene.faces()[pr.face_begin];
          const double h = f0.offset - f0.normal.dot(pr.center);  // half side
          const double h2 = std::max(h + grow, 0.5 * cfg.min_box_px * m_per_out);
          for (std::uint32_t k = 0; k < 4 && k < pr.face_count; ++k)
            lab.corners_px[k] = to_img(to_rot_sensor(pr.center + (scene.faces()[pr.face_begin + k].a - pr.center) * (h2 / h)));
        }
        out.labels.push_back(lab);
      }
      a = b;
    }
  }

 private:
  struct Hit {
    int line;
    double s, d;
  };
  // Liang–Barsky clip of p1p2 to |x|, |y| ≤ E; false when nothing remains.
  static bool clip_to_square(Vec2d& p1, Vec2d& p2, double E) {
    double t0 = 0, t1 = 1;
    const Vec2d d = p2 - p1;
    const double p[4] = {-d.x(), d.x(), -d.y(), d.y()};
    const double q[4] = {p1.x() + E, E - p1.x(), p1.y() + E, E - p1.y()};
    for (int k = 0; k < 4; ++k) {
      if (p[k] == 0) {
        if (q[k] < 0) return false;
        continue;
      }
      const double r = q[k] / p[k];
      if (p[k] < 0)
        t0 = std::max(t0, r);
      else
        t1 = std::min(t1, r);
      if (t0 > t1) return false;
    }
    const Vec2d a = p1 + t0 * d, b = p1 + t1 * d;
    p1 = a;
    p2 = b;
    return true;
  }

  FaceLineIndex lines_;
  const Scene* bound_ = nullptr;
  std::size_t bound_faces_ = 0;
  std::vector<Vec2f> pts2_;
  std::vector<Vec3f> pts3_;
  std::vector<Vec2f> kept2_;
  std::unordered_set<std::uint64_t> kept_;
  std::vector<Hit> hits_;
  std::vector<int> col_hits_;
  cv::Mat bev_;
};

/// The randomisation of a YOLO dataset; sample i is a pure function of
/// (seed, i), so datasets are reproducible and can be written in parallel.
struct YoloDatasetConfig {
  BevSampleConfig sample{};  ///< image size, flatten band and label thresholds (crop/res/rotation drawn below)
  std::vector<double> bev_resolutions_m_per_px{0.02, 0.02, 0.025, 0.03, 0.04};  ///< drawn per sample [m/px]
  std::vector<double> crop_half_extents_m{8.0};  ///< drawn per sample (scale augmentation) [m]
  std::vector<std::string> sensors{"os2-32", "os2-64", "os2-64", "os2-128", "laser-2d"};  ///< drawn per scene
  double noise_sigma_min_m = 0.005;   ///< ranging noise drawn in [min, max] [m] (thin sharp …
  double noise_sigma_max_m = 0.04;    ///< … thick noisy bands) [m]
  double dropout_max = 0.3;           ///< return dropout drawn in [0, max)
  double dilation_prob = 0.15;        ///< probability of a 1-px dilation
  double speckle_max_per_m2 = 0.3;    ///< speckle drawn in [0, max] [1/m²]
  double sector_dropout_prob = 0.25;  ///< probability of 1–3 empty azimuth sectors
  double garage_prob = 0.2;           ///< procedural scenes: probability of a garage (else an office)
  double external_prob = 0.3;         ///< probability of an external plan, when plans are given
  int frames_per_scene = 16;          ///< consecutive samples drawn from one scene (≥ 1)
  double mount_height_min_m = 0.4;    ///< a 3D sensor's height above the floor, drawn per sample in …
  double mount_height_max_m = 1.0;    ///< … [min, max] [m]
  double planar_height_min_m = 0.4;   ///< a 2D laser's height above the floor, drawn in …
  double planar_height_max_m = 1.0;   ///< … [min, max] [m]
  /// The run-time band: on a share floor_band_prob of the 3D samples, instead
  /// of sample.flatten's sensor-frame band, a sensor at height h gets
  /// [lo − h, min(hi, ceiling − ceiling_clearance_m) − h] with [lo, hi] = band_narrow_m when its highest beam looks up less than
  /// narrow_up_rad, else band_wide_m, and the reach-top filter with φ_up that
  /// beam and a slack of one ring step per metre (tan of the gap under it).
  /// bevstruct.autoconfig chooses the same from the data; a band under 0.3 m
  /// keeps sample.flatten, as it does. A 2D laser keeps sample.flatten.
  /// The defaults below are autoconfig's; bevstruct.yolo_data passes its
  /// constants (python/bevstruct/autoconfig.py), which are the source.
  double floor_band_prob = 0.0;  ///< in [0, 1]
  std::vector<double> band_wide_m{0.8, 2.6};    ///< [lo, hi] above the floor [m]
  std::vector<double> band_narrow_m{0.4, 1.9};  ///< [lo, hi] above the floor [m]
  double narrow_up_rad = 0.22689280275926285;   ///< 13°
  double ceiling_clearance_m = 0.3;             ///< band top kept under the ceiling [m]
  std::uint64_t seed = 0;             ///< dataset seed

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    sample.validate();
    BEVSTRUCT_CHECK(!bev_resolutions_m_per_px.empty(), "YoloDatasetConfig.bev_resolutions_m_per_px is empty");
    BEVSTRUCT_CHECK(!crop_half_extents_m.empty(), "YoloDatasetConfig.crop_half_extents_m is empty");
    BEVSTRUCT_CHECK(!sensors.empty(), "YoloDatasetConfig.sensors is empty");
    for (const auto& n : sensors) (void)LidarConfig::preset(n);
    BEVSTRUCT_CHECK(noise_sigma_min_m >= 0 && noise_sigma_max_m >= noise_sigma_min_m && noise_sigma_max_m <= 1.0,
                    "YoloDatasetConfig: need 0 <= noise_sigma_min_m <= noise_sigma_max_m <= 1");
    BEVSTRUCT_CHECK(dropout_max >= 0 && dropout_max < 1, "YoloDatasetConfig.dropout_max must be in [0, 1)");
    BEVSTRUCT_CHECK(frames_per_scene >= 1, "YoloDatasetConfig.frames_per_scene must be >= 1");
    BEVSTRUCT_CHECK(mount_height_min_m > 0 && mount_height_max_m >= mount_height_min_m && mount_height_max_m <= 10,
                    "YoloDatasetConfig: need 0 < mount_height_min_m <= mount_height_max_m <= 10");
    BEVSTRUCT_CHECK(planar_height_min_m > 0 && planar_height_max_m >= planar_height_min_m && planar_height_max_m <= 10,
                    "YoloDatasetConfig: need 0 < planar_height_min_m <= planar_height_max_m <= 10");
    for (const auto* b : {&band_wide_m, &band_narrow_m})
      BEVSTRUCT_CHECK(b->size() == 2 && std::isfinite((*b)[0]) && std::isfinite((*b)[1]) && (*b)[0] < (*b)[1],
                      "YoloDatasetConfig: band_wide_m and band_narrow_m must be [lo, hi] with lo < hi");
    BEVSTRUCT_CHECK(floor_band_prob >= 0 && floor_band_prob <= 1,
                    "YoloDatasetConfig.floor_band_prob must be in [0, 1]");
    BEVSTRUCT_CHECK(narrow_up_rad > 0 && narrow_up_rad < 1.5, "YoloDatasetConfig.narrow_up_rad must be in (0, 1.5)");
    check_non_negative(ceiling_clearance_m, "YoloDatasetConfig.ceiling_clearance_m");
    for (double r : bev_resolutions_m_per_px) {
      check_positive(r, "YoloDatasetConfig.bev_resolutions_m_per_px");
      for (double e : crop_half_extents_m) {
        BevSampleConfig c = sample;
        c.bev_resolution_m_per_px = r;
        c.crop_half_extent_m = e;
        c.validate();
      }
    }
  }
};

/// What was drawn for one sample (for metadata and tests).
struct YoloSampleInfo {
  std::string scene_kind;        ///< office, garage or external
  std::uint64_t scene_id = 0;    ///< index / frames_per_scene
  std::string sensor;            ///< preset name
  double range_noise_sigma_m = 0;  ///< drawn ranging noise [m]
  Eigen::Matrix4d T_map_sensor = Eigen::Matrix4d::Identity();  ///< sensor pose
  BevSampleConfig sample;        ///< the sample's own config (resolution, crop, rotation, ...)
};

/// Draws and renders sample `index` of a dataset. Caches the current scene,
/// so consecutive indices of one scene are cheap. One generator per thread.
class YoloSampleGenerator {
 public:
  explicit YoloSampleGenerator(const YoloDatasetConfig& cfg, std::vector<FloorPlan> external_plans = {})
      : cfg_(cfg), plans_(std::move(external_plans)) {
    cfg_.validate();
  }

  /// Renders sample `index` into `out`; returns what was drawn.
  YoloSampleInfo render(std::uint64_t index, BevSample& out) {
    const std::uint64_t scene_id = index / std::uint64_t(cfg_.frames_per_scene);
    if (!have_scene_ || scene_id != scene_id_) make_scene(scene_id);
    detail::SplitMix64 rng{mix(cfg_.seed, 0x5A17ULL + index * 0x9E3779B97F4A7C15ULL)};
    YoloSampleInfo d;
    d.scene_kind = kind_;
    d.scene_id = scene_id;
    d.sensor = sensor_;
    d.sample = cfg_.sample;
    auto pick = [&](const std::vector<double>& v) { return v[std::size_t(rng.uniform() * double(v.size())) % v.size()]; };
    d.sample.bev_resolution_m_per_px = pick(cfg_.bev_resolutions_m_per_px);
    d.sample.crop_half_extent_m = pick(cfg_.crop_half_extents_m);
    d.sample.rotation_rad = (rng.uniform() * 2 - 1) * kPi<double>;
    d.sample.dilation_px = rng.uniform() < cfg_.dilation_prob ? 1 : 0;
    d.sample.speckle_per_m2 = rng.uniform() * cfg_.speckle_max_per_m2;
    d.sample.sector_dropouts = rng.uniform() < cfg_.sector_dropout_prob ? 1 + int(rng.uniform() * 3) : 0;
    d.T_map_sensor = free_pose(rng, planar_ ? cfg_.planar_height_min_m : cfg_.mount_height_min_m,
                               planar_ ? cfg_.planar_height_max_m : cfg_.mount_height_max_m);
    if (cfg_.floor_band_prob > 0 && !planar_ && rng.uniform() < cfg_.floor_band_prob)
      floor_band(d.T_map_sensor(2, 3), d.sample.flatten);
    d.range_noise_sigma_m = cfg_.noise_sigma_min_m + (cfg_.noise_sigma_max_m - cfg_.noise_sigma_min_m) * rng.uniform();
    sim_->set_measurement(d.range_noise_sigma_m, rng.uniform() * cfg_.dropout_max, mix(cfg_.seed, index));
    const double time_s = rng.uniform() * 60.0;
    sim_->run(scene_, d.T_map_sensor, time_s, index, frame_);
    renderer_.run(scene_, frame_, d.T_map_sensor, d.sample, mix(cfg_.seed ^ 0x77, index), out);
    return d;
  }

  const Scene& scene() const { return scene_; }     ///< the current scene
  const SimFrame& frame() const { return frame_; }  ///< the last simulated scan

 private:
  static std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
    detail::SplitMix64 g{a * 0xD1B54A32D192ED03ULL ^ b};
    return g.next();
  }
  void make_scene(std::uint64_t scene_id) {
    detail::SplitMix64 rng{mix(cfg_.seed, scene_id)};
    const double u = rng.uniform();
    FloorPlan plan;
    if (!plans_.empty() && u < cfg_.external_prob) {
      kind_ = "external";
      plan = plans_[std::size_t(rng.next() % plans_.size())];
      add_clutter(plan, rng);
    } else {
      ProceduralPlanConfig pc;
      pc.kind = rng.uniform() < cfg_.garage_prob ? "garage" : "office";
      pc.seed = rng.next();
      pc.clutter = 0.3 + 1.7 * rng.uniform();
      pc.glass_prob = 0.4 * rng.uniform();
      pc.non_manhattan_prob = 0.5;
      pc.pedestrians = int(rng.uniform() * 4);
      kind_ = pc.kind;
      plan = generate_floor_plan(pc);
    }
    scene_ = plan.build_scene();
    ceiling_m_ = plan.ceiling_height_m;
    lo_ = Vec2d(1e18, 1e18);
    hi_ = -lo_;
    for (const WallSpec& w : plan.walls) {
      lo_ = lo_.cwiseMin(w.centre.p1).cwiseMin(w.centre.p2);
      hi_ = hi_.cwiseMax(w.centre.p1).cwiseMax(w.centre.p2);
    }
    sensor_ = cfg_.sensors[std::size_t(rng.next() % cfg_.sensors.size())];
    auto it = sims_.find(sensor_);
    if (it == sims_.end()) it = sims_.emplace(sensor_, std::make_unique<LidarSimulator>(LidarConfig::preset(sensor_))).first;
    sim_ = it->second.get();
    const auto& alt = sim_->config().model.altitude_rad;
    planar_ = alt.size() == 1;
    up_rad_ = *std::max_element(alt.begin(), alt.end());
    top_gap_rad_ = 0.0;  // the step under the highest beam
    for (double a : alt)
      if (a < up_rad_ && (top_gap_rad_ == 0.0 || up_rad_ - a < top_gap_rad_)) top_gap_rad_ = up_rad_ - a;
    scene_id_ = scene_id;
    have_scene_ = true;
  }
  // External plans come bare: add boxes along some of their walls.
  static void add_clutter(FloorPlan& plan, detail::SplitMix64& rng) {
    if (plan.walls.empty()) return;
    const std::size_t n = plan.walls.size() / 3;
    for (std::size_t k = 0; k < n; ++k) {
      const WallSpec& w = plan.walls[std::size_t(rng.next() % plan.walls.size())];
      const double L = w.centre.length();
      if (L < 1.2) continue;
      const Vec2d t = w.centre.direction(), nn(-t.y(), t.x());
      BoxSpec b;
      b.size_m = Vec2d(0.5 + 0.8 * rng.uniform(), 0.35 + 0.3 * rng.uniform());
      b.height_m = 0.4 + 1.6 * rng.uniform();
      const double side = rng.uniform() < 0.5 ? -1 : 1;
      b.center_m = w.centre.p1 + (0.6 + (L - 1.2) * rng.uniform()) * t +
                   side * (0.5 * w.thickness_m + 0.5 * b.size_m.y() + 0.03) * nn;
      b.yaw_rad = std::atan2(t.y(), t.x());
      plan.boxes.push_back(b);
    }
  }
  // The run-time band of a 3D sensor `h` above the floor (see YoloDatasetConfig::floor_band_prob).
  void floor_band(double h, FlattenConfig& fc) const {
    const std::vector<double>& band = up_rad_ < cfg_.narrow_up_rad ? cfg_.band_narrow_m : cfg_.band_wide_m;
    const double lo = band[0], hi = std::min(band[1], ceiling_m_ - cfg_.ceiling_clearance_m);
    if (hi - lo < 0.3 || up_rad_ <= 0.0) return;
    fc.z_min_m = lo - h;
    fc.z_max_m = hi - h;
    fc.reach_top_filter = true;
    fc.sensor_fov_up_rad = up_rad_;
    fc.top_tolerance_per_m = std::tan(top_gap_rad_);
  }
  Eigen::Matrix4d free_pose(detail::SplitMix64& rng, double h_min, double h_max) {
    const Vec2d lo = lo_ + Vec2d(0.4, 0.4), hi = hi_ - Vec2d(0.4, 0.4);
    Vec2d p = 0.5 * (lo + hi);
    for (int k = 0; k < 200; ++k) {
      const Vec2d c(lo.x() + (hi.x() - lo.x()) * rng.uniform(), lo.y() + (hi.y() - lo.y()) * rng.uniform());
      if (scene_.clearance(c, 0.4, 0.0, 2.5) >= 0.4) {
        p = c;
        break;
      }
    }
    return level_pose(p.x(), p.y(), (rng.uniform() * 2 - 1) * kPi<double>, h_min + (h_max - h_min) * rng.uniform());
  }

  YoloDatasetConfig cfg_;
  std::vector<FloorPlan> plans_;
  Scene scene_;
  std::string kind_, sensor_;
  double ceiling_m_ = 2.8;
  bool planar_ = false;
  double up_rad_ = 0.0, top_gap_rad_ = 0.0;
  std::uint64_t scene_id_ = 0;
  bool have_scene_ = false;
  Vec2d lo_ = Vec2d::Zero(), hi_ = Vec2d::Zero();
  std::map<std::string, std::unique_ptr<LidarSimulator>> sims_;
  LidarSimulator* sim_ = nullptr;
  SimFrame frame_;
  BevSampleRenderer renderer_;
};

/// Text of a YOLO-OBB label file: one "class x1 y1 ... x4 y4" line per box,
/// coordinates divided by image_size_px and clamped to [0, 1].
inline std::string yolo_label_text(const std::vector<ObbLabel>& labels, int image_size_px) {
  std::string s;
  char buf[256];
  for (const ObbLabel& l : labels) {
    int n = std::snprintf(buf, sizeof(buf), "%d", l.cls);
    for (const Vec2d& c : l.corners_px)
      n += std::snprintf(buf + n, sizeof(buf) - std::size_t(n), " %.6f %.6f", std::clamp(c.x() / image_size_px, 0.0, 1.0),
                         std::clamp(c.y() / image_size_px, 0.0, 1.0));
    s += buf;
    s += '\n';
  }
  return s;
}

/// Writes samples [begin, end) of `split` as out_dir/images/<split>/NNNNNNN.png
/// and out_dir/labels/<split>/NNNNNNN.txt with `threads` threads (1..64).
/// Sample indices of "val" are offset by 1e9 (and "test" by 2e9) so they never
/// repeat a train sample. Returns the number of boxes written.
inline std::size_t write_yolo_split(const std::filesystem::path& out_dir, const std::string& split, std::uint64_t begin,
                                    std::uint64_t end, const YoloDatasetConfig& cfg,
                                    const std::vector<FloorPlan>& plans = {}, int threads = 1) {
  cfg.validate();
  BEVSTRUCT_CHECK(threads >= 1 && threads <= 64, "write_yolo_split: threads must be in [1, 64], got " << threads);
  BEVSTRUCT_CHECK(end >= begin, "write_yolo_split: end < begin");
  BEVSTRUCT_CHECK(!split.empty() && split.find('/') == std::string::npos, "write_yolo_split: bad split name '" << split << "'");
  namespace fs = std::filesystem;
  const fs::path img_dir = out_dir / "images" / split, lab_dir = out_dir / "labels" / split;
  std::error_code ec;
  fs::create_directories(img_dir, ec);
  fs::create_directories(lab_dir, ec);
  BEVSTRUCT_CHECK_IO(fs::is_directory(img_dir) && fs::is_directory(lab_dir), "cannot create " << out_dir.string());
  const std::uint64_t offset = split == "val" ? 1000000000ULL : split == "test" ? 2000000000ULL : 0ULL;
  const std::uint64_t fps = std::uint64_t(cfg.frames_per_scene);
  std::atomic<std::size_t> n_labels{0};
  std::exception_ptr err;
  std::mutex err_mu;
  auto work = [&](int tid) {
    try {
      YoloSampleGenerator gen(cfg, plans);
      BevSample smp;
      // Scene-aligned blocks, dealt round-robin, keep each thread's scene cache hot.
      for (std::uint64_t blk = (begin + offset) / fps + std::uint64_t(tid); blk * fps < end + offset;
           blk += std::uint64_t(threads))
        for (std::uint64_t g = std::max(begin + offset, blk * fps); g < std::min(end + offset, (blk + 1) * fps); ++g) {
          gen.render(g, smp);
          char name[32];
          std::snprintf(name, sizeof(name), "%07llu", static_cast<unsigned long long>(g - offset));
          BEVSTRUCT_CHECK_IO(cv::imwrite((img_dir / (std::string(name) + ".png")).string(), smp.image),
                             "cannot write image " << (img_dir / name).string());
          std::ofstream lf(lab_dir / (std::string(name) + ".txt"));
          lf << yolo_label_text(smp.labels, cfg.sample.image_size_px);
          BEVSTRUCT_CHECK_IO(lf.good(), "cannot write labels " << (lab_dir / name).string());
          n_labels += smp.labels.size();
        }
    } catch (...) {
      std::lock_guard<std::mutex> lk(err_mu);
      if (!err) err = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  if (err) std::rethrow_exception(err);
  return n_labels.load();
}

}  // namespace bevstruct::sim
