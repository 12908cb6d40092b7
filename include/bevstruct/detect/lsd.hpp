#pragma once
/// @file LSD wall detector: cv::createLineSegmentDetector (LSD_REFINE_STD) on
/// the crop of the occupied bounds of the BEV image.
///
/// LSD finds edges, so a wall band gives its two faces; the envelope merge
/// turns each overlapping pair into one centre line with its thickness. LSD's
/// cost grows with the image area (it builds a gradient image and, with its
/// default scale 0.8, a Gaussian-resampled copy), so running it on the
/// occupied crop instead of the whole BEV is the main speed-up (the ratio is
/// printed by benchmarks/bench_detectors.cpp).
///
/// Steps: crop → optional dilation (joins the sparse dots of far walls) → LSD → length filter on raw segments → metres (BevGrid) →
/// envelope merge → optional TLS refinement on the band pixels → length filter.

#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/detect/detail/image_common.hpp"
#include "bevstruct/detect/detections.hpp"
#include "bevstruct/detect/envelope_merge.hpp"

namespace bevstruct {

/// Parameters of LsdDetector. The first seven are OpenCV's LSD parameters
/// (with the angle in radians); defaults are OpenCV's except where noted.
struct LsdConfig {
  double scale = 0.5;        ///< image scale before detection, (0, 1] (OpenCV: 0.8; 0.5 joins the ragged faces of noisy bands)
  double sigma_scale = 0.6;  ///< Gaussian sigma = sigma_scale / scale, > 0
  double quant = 2.0;        ///< bound on the gradient quantisation error, > 0
  double angle_tolerance_rad = deg2rad(22.5);  ///< gradient angle tolerance [rad], in (0, π)
  double log_eps = 0.0;      ///< detection threshold −log10(NFA) (used by LSD_REFINE_ADV only)
  double density_th = 0.7;   ///< minimal density of aligned region points in the rectangle, (0, 1]
  int n_bins = 1024;         ///< number of bins of the gradient-modulus pseudo-ordering, ≥ 1
  int dilate_px = 2;         ///< square dilation radius before LSD [px], in [0, 16]: joins the dots of far,
                             ///< sparsely sampled walls (the reported thickness is corrected by 2·dilate_px)
  bool use_crop = true;      ///< run on the occupied crop (true) or on the full image
  int crop_margin_px = 8;    ///< margin around the occupied bounds [px], ≥ 0
  double min_length_m = 0.20;  ///< raw LSD segments shorter than this are ignored [m], ≥ 0, ≤ image side
  /// Pairing of the two faces: LSD edges are oriented (bright side on the left),
  /// so oriented_edges = true and member_width_m = 0 by default.
  EnvelopeMergeConfig merge = [] {
    EnvelopeMergeConfig c;
    c.oriented_edges = true;
    c.max_gap_m = 0.30;  // LSD breaks noisy faces into fragments
    return c;
  }();
  bool refine = true;          ///< TLS refit of each merged wall on its band pixels
  double min_wall_length_m = 0.5;  ///< merged walls shorter than this are dropped [m], ≥ 0
  /// Small compact occupied blobs (≤ 2·max_radius_m across) become columns, and
  /// walls lying inside one are dropped (detail/image_common.hpp, find_columns).
  detail::ImageColumnConfig columns{};

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(scale) && scale > 0.0 && scale <= 1.0,
                    "LsdConfig.scale must be in (0, 1], got " << scale);
    check_positive(sigma_scale, "LsdConfig.sigma_scale");
    check_positive(quant, "LsdConfig.quant");
    BEVSTRUCT_CHECK(std::isfinite(angle_tolerance_rad) && angle_tolerance_rad > 0.0 && angle_tolerance_rad < kPi<double>,
                    "LsdConfig.angle_tolerance_rad must be in (0, pi), got " << angle_tolerance_rad);
    check_finite(log_eps, "LsdConfig.log_eps");
    BEVSTRUCT_CHECK(std::isfinite(density_th) && density_th > 0.0 && density_th <= 1.0,
                    "LsdConfig.density_th must be in (0, 1], got " << density_th);
    BEVSTRUCT_CHECK(n_bins >= 1, "LsdConfig.n_bins must be >= 1, got " << n_bins);
    BEVSTRUCT_CHECK(dilate_px >= 0 && dilate_px <= 16, "LsdConfig.dilate_px must be in [0, 16], got " << dilate_px);
    BEVSTRUCT_CHECK(crop_margin_px >= 0, "LsdConfig.crop_margin_px must be >= 0, got " << crop_margin_px);
    check_non_negative(min_length_m, "LsdConfig.min_length_m");
    merge.validate();
    check_non_negative(min_wall_length_m, "LsdConfig.min_wall_length_m");
    columns.validate("LsdConfig");
  }
};

/// LSD detector (satisfies the Detector concept).
class LsdDetector {
 public:
  using Config = LsdConfig;
  LsdDetector() : LsdDetector(Config{}) {}
  explicit LsdDetector(const Config& cfg) : cfg_(cfg), merger_((cfg.validate(), cfg.merge)) {
    lsd_ = cv::createLineSegmentDetector(cv::LSD_REFINE_STD, cfg_.scale, cfg_.sigma_scale, cfg_.quant,
                                         rad2deg(cfg_.angle_tolerance_rad), cfg_.log_eps, cfg_.density_th,
                                         cfg_.n_bins);
  }
  const Config& config() const { return cfg_; }
  static std::string name() { return "lsd"; }

  /// Detects walls on frame.bev (points are not used). Empty image → empty result.
  Detections run(const Frame& frame) {
    Detections out;
    if (!detail::check_bev(frame, "LsdDetector")) return out;
    detail::check_min_length(cfg_.min_length_m, "LsdConfig.min_length_m", frame);
    detail::check_min_length(cfg_.min_wall_length_m, "LsdConfig.min_wall_length_m", frame);
    const cv::Rect crop = cfg_.use_crop ? occupied_bounds(frame.bev, cfg_.crop_margin_px)
                                        : (cv::countNonZero(frame.bev) ? cv::Rect(0, 0, frame.bev.cols, frame.bev.rows)
                                                                       : cv::Rect());
    out.raw.crop = crop;
    if (crop.area() == 0) return out;
    const double res = frame.grid.resolution_m_per_px();
    cv::Mat roi = frame.bev(crop);
    if (cfg_.dilate_px > 0) {
      const int k = 2 * cfg_.dilate_px + 1;
      cv::dilate(roi, work_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)), cv::Point(-1, -1), 1,
                 cv::BORDER_CONSTANT, cv::Scalar(0));
      roi = work_;
    }
    lines_.clear();
    lsd_->detect(roi, lines_);
    segs_m_.clear();
    const double min_px = cfg_.min_length_m / res;
    for (const cv::Vec4f& l : lines_) {
      const Segment2d s_px(double(l[0]) + crop.x, double(l[1]) + crop.y, double(l[2]) + crop.x,
                           double(l[3]) + crop.y);
      if (!(s_px.length() >= min_px) || !(s_px.length() > 0.0)) continue;
      out.raw.pixel_segments.push_back(s_px);
      segs_m_.push_back(frame.grid.pixel_to_metric(s_px));
    }
    merger_.run(segs_m_, merged_);
    // Dilation widened every band by dilate_px on each side.
    for (MergedWall& w : merged_)
      if (std::isfinite(w.thickness_m)) w.thickness_m = std::max(0.0, w.thickness_m - 2.0 * cfg_.dilate_px * res);
    detail::emit_walls(merged_, frame, cfg_.refine, cfg_.merge.max_thickness_m, cfg_.min_wall_length_m, bins_, out);
    detail::find_columns(frame.bev(crop), crop, frame.grid, cfg_.columns, col_buf_, out);
    detail::drop_walls_in_columns(frame.grid, col_buf_.boxes_px, out);
    return out;
  }

 private:
  Config cfg_;
  EnvelopeMerger merger_;
  cv::Ptr<cv::LineSegmentDetector> lsd_;
  cv::Mat work_;
  std::vector<cv::Vec4f> lines_;
  std::vector<Segment2d> segs_m_;
  std::vector<MergedWall> merged_;
  std::vector<std::uint8_t> bins_;
  detail::ColumnBuffers col_buf_;
};

static_assert(Detector<LsdDetector>);

}  // namespace bevstruct
