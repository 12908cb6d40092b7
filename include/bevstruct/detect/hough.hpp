#pragma once
/// @file Probabilistic-Hough wall detector on the binary BEV image.
///
/// Steps: crop to the occupied bounds → optional pre-processing (see below) →
/// cv::HoughLinesP → pixel segments to metres (BevGrid) → envelope merge of
/// the parallel lines of one wall band → optional TLS refinement on the band's
/// pixels → length filter.
///
/// Pre-processing decision (benchmarks/bench_detectors.cpp, 128-beam 25×15 m
/// hall at 2 cm/px; thread-CPU medians; coverage of the 4 hall walls; see
/// BENCHMARKS.md "Detectors"). The image is already binary; the default is
/// `kNone`:
///                         hall: time, coverage   8 cluttered halls: coverage, time
///   kNone  (binary)       5.2 ms, 82.2 %         41.1 %, 7.5 ms
///   kEdges (img − erode)  5.2 ms, 83.9 %         40.9 %, 6.9 ms   (no gain)
///   kThin  (Zhang–Suen)  10.8 ms, 75.1 %         35.2 %, 13.0 ms  (worse: the
///                                                skeleton of a noisy band breaks up)
/// Angle and offset errors are the same for all three (≤ 0.09°, ≤ 2.6 mm).
/// Both alternatives stay available. θ = 1° instead of 0.5° cuts the time
/// (8.1 → 5.2 ms) at the same accuracy on the hall, because merged walls are
/// refit on their band pixels anyway.

#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/detect/detail/image_common.hpp"
#include "bevstruct/detect/detail/thinning.hpp"
#include "bevstruct/detect/detections.hpp"
#include "bevstruct/detect/envelope_merge.hpp"

namespace bevstruct {

/// Optional pre-processing of the binary BEV before Hough.
enum class HoughPreprocess {
  kNone = 0,   ///< use the binary image as is (default)
  kEdges = 1,  ///< inner boundary of the occupied regions (image − erode 3×3)
  kThin = 2,   ///< Zhang–Suen skeleton
};

/// Parameters of HoughDetector. Tuned on synthetic rooms and halls at 2 cm/px.
struct HoughConfig {
  double rho_px = 1.0;                 ///< accumulator distance resolution [px], > 0
  double theta_rad = deg2rad(1.0);     ///< accumulator angle resolution [rad], in (0, π)
  int threshold = 40;                  ///< votes a line needs in the accumulator, ≥ 1
  double min_length_m = 0.40;          ///< shortest raw Hough segment [m], ≥ 0, ≤ image side
  double max_gap_m = 0.20;             ///< largest gap bridged along one raw segment [m], ≥ 0
  HoughPreprocess preprocess = HoughPreprocess::kNone;  ///< see the file comment
  int crop_margin_px = 2;              ///< margin around the occupied bounds [px], ≥ 0
  /// Envelope merge of the raw lines; member_width_m is set by the detector to
  /// one pixel (a Hough line runs through pixel centres).
  EnvelopeMergeConfig merge{};
  bool refine = true;                  ///< TLS refit of each merged wall on its band pixels
  double min_wall_length_m = 0.5;      ///< merged walls shorter than this are dropped [m], ≥ 0
  /// Small compact occupied blobs (≤ 2·max_radius_m across) become columns, and
  /// walls lying inside one are dropped (detail/image_common.hpp, find_columns).
  detail::ImageColumnConfig columns{};

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(rho_px, "HoughConfig.rho_px");
    BEVSTRUCT_CHECK(std::isfinite(theta_rad) && theta_rad > 0.0 && theta_rad < kPi<double>,
                    "HoughConfig.theta_rad must be in (0, pi), got " << theta_rad);
    BEVSTRUCT_CHECK(threshold >= 1, "HoughConfig.threshold must be >= 1, got " << threshold);
    check_non_negative(min_length_m, "HoughConfig.min_length_m");
    check_non_negative(max_gap_m, "HoughConfig.max_gap_m");
    BEVSTRUCT_CHECK(preprocess == HoughPreprocess::kNone || preprocess == HoughPreprocess::kEdges ||
                        preprocess == HoughPreprocess::kThin,
                    "HoughConfig.preprocess must be kNone, kEdges or kThin, got " << int(preprocess));
    BEVSTRUCT_CHECK(crop_margin_px >= 0, "HoughConfig.crop_margin_px must be >= 0, got " << crop_margin_px);
    merge.validate();
    check_non_negative(min_wall_length_m, "HoughConfig.min_wall_length_m");
    columns.validate("HoughConfig");
  }
};

/// Probabilistic-Hough detector (satisfies the Detector concept).
class HoughDetector {
 public:
  using Config = HoughConfig;
  HoughDetector() : HoughDetector(Config{}) {}
  explicit HoughDetector(const Config& cfg) : cfg_(cfg) { cfg_.validate(); }
  const Config& config() const { return cfg_; }
  static std::string name() { return "hough"; }

  /// Detects walls on frame.bev (points are not used). Empty image → empty result.
  /// Throws bevstruct::Error on a wrong image type/size or a min length
  /// longer than the image.
  Detections run(const Frame& frame) {
    Detections out;
    if (!detail::check_bev(frame, "HoughDetector")) return out;
    detail::check_min_length(cfg_.min_length_m, "HoughConfig.min_length_m", frame);
    detail::check_min_length(cfg_.min_wall_length_m, "HoughConfig.min_wall_length_m", frame);
    const cv::Rect crop = occupied_bounds(frame.bev, cfg_.crop_margin_px);
    out.raw.crop = crop;
    if (crop.area() == 0) return out;
    const double res = frame.grid.resolution_m_per_px();
    cv::Mat roi = frame.bev(crop);
    if (cfg_.preprocess == HoughPreprocess::kEdges) {
      cv::erode(roi, work_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)), cv::Point(-1, -1), 1,
                cv::BORDER_CONSTANT, cv::Scalar(0));
      cv::subtract(roi, work_, work_);
      roi = work_;
    } else if (cfg_.preprocess == HoughPreprocess::kThin) {
      roi.copyTo(work_);
      detail::zhang_suen_thin(work_, marks_);
      roi = work_;
    }
    cv::HoughLinesP(roi, lines_, cfg_.rho_px, cfg_.theta_rad, cfg_.threshold, cfg_.min_length_m / res,
                    cfg_.max_gap_m / res);
    segs_m_.clear();
    out.raw.pixel_segments.reserve(lines_.size());
    for (const cv::Vec4i& l : lines_) {
      const Segment2d s_px(l[0] + crop.x, l[1] + crop.y, l[2] + crop.x, l[3] + crop.y);
      out.raw.pixel_segments.push_back(s_px);
      segs_m_.push_back(frame.grid.pixel_to_metric(s_px));
    }
    if (res != merger_res_) {  // one Hough line stands for one pixel of band width
      EnvelopeMergeConfig mc = cfg_.merge;
      mc.member_width_m = std::min(res, mc.max_thickness_m);
      merger_ = EnvelopeMerger(mc);
      merger_res_ = res;
    }
    merger_.run(segs_m_, merged_);
    detail::emit_walls(merged_, frame, cfg_.refine, cfg_.merge.max_thickness_m, cfg_.min_wall_length_m, bins_, out);
    detail::find_columns(frame.bev(crop), crop, frame.grid, cfg_.columns, col_buf_, out);
    detail::drop_walls_in_columns(frame.grid, col_buf_.boxes_px, out);
    return out;
  }

 private:
  Config cfg_;
  EnvelopeMerger merger_{};
  double merger_res_ = -1.0;
  cv::Mat work_;
  std::vector<cv::Vec4i> lines_;
  std::vector<Segment2d> segs_m_;
  std::vector<MergedWall> merged_;
  std::vector<std::uint8_t> bins_;
  detail::ColumnBuffers col_buf_;
  std::vector<std::pair<int, int>> marks_;
};

static_assert(Detector<HoughDetector>);

}  // namespace bevstruct
