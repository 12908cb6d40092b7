#pragma once
/// @file The whole method, composed: flatten → rasterise → detect → local
/// fusion → global fusion (tracking), with the height stage beside it (its
/// height cells from flatten, its walls from tracking), and on request the
/// output stages (postprocess/) over the tracked map. The
/// pipeline owns one instance of each stage and only composes them; every
/// stage stays usable on its own.
///
/// Thread safety: a Pipeline is a value with internal buffers; one instance
/// must not be used from two threads at once. Distinct instances share
/// nothing and may run in parallel (the YOLO detector's cv::dnn::Net is owned
/// per instance). OpenCV's own thread pool is governed by cv::setNumThreads.

#include <chrono>
#include <cmath>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/cloud/level.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/detect/detect.hpp"
#include "bevstruct/detect/yolo_obb.hpp"
#include "bevstruct/fusion/local_fusion.hpp"
#include "bevstruct/map/free_space.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/height/height_stage.hpp"
#include "bevstruct/postprocess/postprocess.hpp"

namespace bevstruct {

/// Which of the four interchangeable detectors the pipeline runs.
enum class DetectorKind { kHough = 0, kLsd = 1, kRansac = 2, kYolo = 3 };

/// "hough" / "lsd" / "ransac" / "yolo".
inline const char* to_string(DetectorKind k) {
  switch (k) {
    case DetectorKind::kHough: return "hough";
    case DetectorKind::kLsd: return "lsd";
    case DetectorKind::kRansac: return "ransac";
    case DetectorKind::kYolo: return "yolo";
  }
  return "?";
}

/// Parses "hough" / "lsd" / "ransac" / "yolo"; throws bevstruct::Error otherwise.
inline DetectorKind detector_kind_from_string(const std::string& s) {
  if (s == "hough") return DetectorKind::kHough;
  if (s == "lsd") return DetectorKind::kLsd;
  if (s == "ransac") return DetectorKind::kRansac;
  if (s == "yolo") return DetectorKind::kYolo;
  BEVSTRUCT_CHECK(false, "unknown detector '" << s << "' (expected hough, lsd, ransac or yolo)");
  return DetectorKind::kHough;
}

/// Every parameter of every stage.
struct PipelineConfig {
  FlattenConfig flatten = default_flatten();  ///< stage 1: z band, range limits, cell filters (all off by default)
  RasterizeConfig bev{};  ///< stage 2: BEV grid (default BevGrid(): 2 cm/px, 2048² = ±20.48 m)
  DetectorKind detector = DetectorKind::kHough;  ///< stage 3: which detector runs
  HoughConfig hough{};            ///< parameters of the Hough detector
  LsdConfig lsd{};                ///< parameters of the LSD detector
  RansacConfig ransac{};          ///< parameters of the DBSCAN-aided RANSAC detector
  YoloObbConfig yolo{};           ///< parameters of the YOLO-OBB detector (model path, input size, thresholds)
  LocalFusionConfig local{};      ///< stage 4: per-frame clustering and fusion
  GlobalMapConfig global{};       ///< stage 5: association, life cycle, Kalman (tracking)
  HeightEvidenceConfig height{};  ///< the height stage: per-wall height evidence for the clutter filter (off by default; height/)
  FreeSpaceConfig free_space{};   ///< the free space the sensor saw, for the rooms (map/free_space.hpp)
  PostProcessConfig post{};       ///< stage 6: reflections, clutter, hidden stretches, Manhattan, rooms
  bool level_with_pose = true;    ///< with an SE(3) pose, remove roll and pitch before the z band

  /// The pipeline's flatten: FlattenConfig's z band [−0.3, 1.2] m in the
  /// (levelled) sensor frame, which suits a sensor 0.5–1.0 m above the floor
  /// under a ≥ 2.4 m ceiling (move it with the mount height). The reach-top
  /// filter (flatten.reach_top_filter, which drops low clutter such as parked
  /// cars and furniture seen from far enough that the sensor would see the top
  /// of a wall there) is **off** by default: it needs dense rings, so that a
  /// 5 cm cell on a wall holds a return from near the visible top. On the
  /// simulated OS2-64 scenarios it helps (seed 0, 60 frames, mean over
  /// Hough/LSD/RANSAC: wall F1 0.54→0.68 garage, 0.81→0.89 corridor,
  /// 0.61→0.77 laboratory, 0.81→0.91 hallway; the accuracy benchmarks turn it
  /// on), but on the real 3D scans of ../shared/data it removes real walls
  /// (benchmarks/real_3d.py, Hough: scannet 21→8 walls, 3dtk 14→5, and the
  /// pcl_room wall registration fails). Turn it on for a dense multi-beam
  /// sensor whose band top is below the ceiling.
  static FlattenConfig default_flatten() { return FlattenConfig{}; }

  /// Validates every stage's config (throws bevstruct::Error naming the field).
  void validate() const {
    flatten.validate();
    bev.validate();
    BEVSTRUCT_CHECK(int(detector) >= 0 && int(detector) <= 3, "PipelineConfig.detector is not a DetectorKind");
    hough.validate();
    lsd.validate();
    ransac.validate();
    if (detector == DetectorKind::kYolo) yolo.validate();
    local.validate();
    global.validate();
    height.validate();
    free_space.validate();
    post.validate();
    if (free_space.enabled)  // the room stage pools the free space by a whole factor
      (void)FreeSpaceRoomSegmenter::pooling_factor(post.rooms.segmentation, free_space);
    if (height.enabled)
      BEVSTRUCT_CHECK(height.z_top_m > flatten.z_min_m, "PipelineConfig.height.z_top_m (" << height.z_top_m
                                                            << ") must be > flatten.z_min_m (" << flatten.z_min_m << ")");
  }
};

/// Wall-clock time of each stage for one frame [ms].
struct StageTimings {
  double flatten_ms = 0;        ///< levelling + z band + projection
  double bev_ms = 0;            ///< rasterisation
  double detect_ms = 0;         ///< the detector
  double local_fusion_ms = 0;   ///< clustering + fusion of the frame's segments
  double global_fusion_ms = 0;  ///< association, track update, life cycle, duplicate merge
  double height_ms = 0;         ///< the height stage (0 unless height.enabled)
  double free_space_ms = 0;     ///< the free-space grid (0 unless free_space.enabled)
  /// Sum of the stages [ms].
  double total_ms() const {
    return flatten_ms + bev_ms + detect_ms + local_fusion_ms + global_fusion_ms + height_ms + free_space_ms;
  }
};

/// What one call of Pipeline::process produced.
struct FrameResult {
  int frame_index = -1;              ///< index of this frame in the run (0, 1, …)
  std::size_t points_in = 0;         ///< points given
  std::size_t points_2d = 0;         ///< points left after flattening
  SE2d T_map_sensor;                 ///< planar pose used for this frame
  Detections detections;             ///< detector output (sensor frame)
  LocalFusionResult local;           ///< fused walls / columns / corners (sensor frame)
  GlobalUpdateStats global;          ///< what global fusion did
  StageTimings timings;              ///< per-stage wall-clock time
};

namespace detail {
using DetectorVariant = std::variant<HoughDetector, LsdDetector, RansacDetector, YoloObbDetector<>>;

inline DetectorVariant make_detector(const PipelineConfig& cfg, const YoloInferFactory& yolo_runtime) {
  switch (cfg.detector) {
    case DetectorKind::kLsd: return DetectorVariant(std::in_place_type<LsdDetector>, cfg.lsd);
    case DetectorKind::kRansac: return DetectorVariant(std::in_place_type<RansacDetector>, cfg.ransac);
    case DetectorKind::kYolo:
      return DetectorVariant(std::in_place_type<YoloObbDetector<>>, cfg.yolo, YoloAutoBackend(cfg.yolo, yolo_runtime));
    case DetectorKind::kHough:
    default: return DetectorVariant(std::in_place_type<HoughDetector>, cfg.hough);
  }
}

class StopWatch {
 public:
  StopWatch() : t0_(std::chrono::steady_clock::now()) {}
  /// Milliseconds since the last lap (or construction); restarts.
  double lap_ms() {
    const auto t = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(t - t0_).count();
    t0_ = t;
    return ms;
  }

 private:
  std::chrono::steady_clock::time_point t0_;
};
}  // namespace detail

/// The full method. Construct with a config, feed frames in time order.
class Pipeline {
 public:
  using Config = PipelineConfig;

  /// Validates the config and builds every stage (loads the YOLO model when
  /// that detector is selected; a missing or corrupt model throws IoError).
  /// `yolo_runtime`: an ONNX Runtime this build does not link, for the YOLO
  /// backend (YoloAutoBackend; the Python binding passes the onnxruntime package's).
  explicit Pipeline(const PipelineConfig& cfg = {}, const YoloInferFactory& yolo_runtime = {})
      : cfg_((cfg.validate(), cfg)),
        flatten_(cfg_.flatten, cfg_.height.cells()),
        raster_(cfg_.bev),
        detector_(detail::make_detector(cfg_, yolo_runtime)),
        local_(cfg_.local),
        global_(cfg_.global),
        height_(cfg_.height, cfg_.flatten.vertical_cell_m, /*keep_memory=*/true),
        free_(cfg_.free_space),
        post_(cfg_.post) {}

  const PipelineConfig& config() const { return cfg_; }
  /// Name of the detector in use.
  std::string detector_name() const {
    return std::visit([](const auto& d) { return std::string(std::decay_t<decltype(d)>::name()); }, detector_);
  }
  /// The YOLO detector's inference backend and why it was chosen ("" for the classic detectors).
  std::string detector_backend() const {
    const auto* y = std::get_if<YoloObbDetector<>>(&detector_);
    return y ? y->backend_name() : std::string();
  }
  std::string detector_backend_reason() const {
    const auto* y = std::get_if<YoloObbDetector<>>(&detector_);
    return y ? y->backend_reason() : std::string();
  }

  /// One 3D frame in the sensor frame, with its pose (nullptr: a static sensor,
  /// the map is the sensor frame). With `level_with_pose`, the pose's
  /// roll and pitch level the cloud before the z band. Throws bevstruct::Error
  /// on non-finite points or poses.
  const FrameResult& process(std::span<const Vec3f> cloud_sensor, const Mat4<double>* T_map_sensor = nullptr) {
    detail::StopWatch sw;
    begin_frame(cloud_sensor.size());
    std::span<const Vec3f> cloud = cloud_sensor;
    if (T_map_sensor) {
      const LevelledPose<double> lp = level_pose(*T_map_sensor);
      res_.T_map_sensor = lp.T_map_level;
      if (cfg_.level_with_pose && !(lp.R_level - Mat3<double>::Identity()).isZero(1e-9)) {
        level_points(cloud_sensor, Mat3<float>(lp.R_level.cast<float>()), levelled_);
        cloud = std::span<const Vec3f>(levelled_);
      }
    }
    cells_ = flatten_.run(cloud, points_).cells;
    res_.timings.flatten_ms = sw.lap_ms();
    finish_frame(sw);
    return res_;
  }

  /// One 3D frame with a planar pose (no levelling).
  const FrameResult& process(std::span<const Vec3f> cloud_sensor, const SE2d& T_map_sensor) {
    detail::StopWatch sw;
    begin_frame(cloud_sensor.size());
    res_.T_map_sensor = T_map_sensor;
    cells_ = flatten_.run(cloud_sensor, points_).cells;
    res_.timings.flatten_ms = sw.lap_ms();
    finish_frame(sw);
    return res_;
  }

  /// One 2D scan (e.g. a planar laser) in the sensor frame: skips the z band
  /// but keeps the range limits of the flatten config.
  const FrameResult& process_2d(std::span<const Vec2f> points_sensor, const SE2d& T_map_sensor = SE2d()) {
    detail::StopWatch sw;
    begin_frame(points_sensor.size());
    res_.T_map_sensor = T_map_sensor;
    points_.clear();
    const double rmin2 = cfg_.flatten.min_range_m * cfg_.flatten.min_range_m;
    const double rmax2 = cfg_.flatten.max_range_m * cfg_.flatten.max_range_m;
    for (std::size_t i = 0; i < points_sensor.size(); ++i) {
      const Vec2f& p = points_sensor[i];
      BEVSTRUCT_CHECK(p.allFinite(), "process_2d: point " << i << " is not finite");
      const double r2 = double(p.x()) * p.x() + double(p.y()) * p.y();
      if (r2 >= rmin2 && r2 <= rmax2) points_.push_back(p);
    }
    cells_ = HeightCells{};  // a 2D scan has no heights
    res_.timings.flatten_ms = sw.lap_ms();
    finish_frame(sw);
    return res_;
  }

  /// The structural map so far: the tracked map through the output stages
  /// (PostProcessConfig; confirmed elements, Manhattan-optimised, rooms).
  /// Not const: the room tracker keeps room ids stable from one call to the next.
  StructuralMap map() { return map(cfg_.global.include_candidates); }
  /// The map, choosing whether candidates are listed.
  StructuralMap map(bool include_candidates) {
    MapEvidence ev = global_.evidence();
    StructuralMap tracked = global_.tracked_map(include_candidates);
    if (cfg_.height.enabled) {
      height_.annotate(tracked);
      if (height_.keeps_memory()) ev.height_memory = &height_.memory();
    }
    if (cfg_.free_space.enabled) ev.free_space = &free_;
    return post_.run(std::move(tracked), ev);
  }
  /// The last frame's result.
  const FrameResult& last() const { return res_; }
  /// The last frame's BEV image (CV_8UC1, 255 = occupied).
  const cv::Mat& bev() const { return bev_; }
  /// The last frame's flattened 2D points (sensor frame).
  const std::vector<Vec2f>& points_2d() const { return points_; }
  /// The global mapper (read-only access to its state and config).
  const GlobalMapper& global_mapper() const { return global_; }
  /// The height stage (its sums are empty unless height.enabled).
  const HeightStage& height_stage() const { return height_; }
  /// The free space seen so far (empty unless free_space.enabled).
  const FreeSpaceGrid& free_space() const { return free_; }
  /// Number of frames processed.
  int frames() const { return frame_counter_; }

  /// Forgets the map and the frame counter; keeps the config and buffers.
  void reset() {
    global_.reset();
    height_.reset();
    free_.reset();
    post_.reset();
    frame_counter_ = 0;
    res_ = FrameResult{};
  }

 private:
  void begin_frame(std::size_t n) {
    res_.frame_index = frame_counter_;
    res_.points_in = n;
    res_.timings = StageTimings{};
    res_.T_map_sensor = SE2d();  // static sensor unless a pose is given
  }

  void finish_frame(detail::StopWatch& sw) {
    res_.points_2d = points_.size();
    raster_.run(std::span<const Vec2f>(points_), bev_);
    res_.timings.bev_ms = sw.lap_ms();
    Frame f{std::span<const Vec2f>(points_), bev_, cfg_.bev.grid};
    res_.detections = std::visit([&](auto& d) { return d.run(f); }, detector_);
    res_.timings.detect_ms = sw.lap_ms();
    local_.run(res_.detections, res_.local);
    res_.timings.local_fusion_ms = sw.lap_ms();
    res_.global = global_.run(res_.local, res_.T_map_sensor, frame_counter_);
    res_.timings.global_fusion_ms = sw.lap_ms();
    if (cfg_.height.enabled) {
      height_.run(cells_, res_.T_map_sensor, frame_counter_, global_);
      res_.timings.height_ms = sw.lap_ms();
    }
    if (cfg_.free_space.enabled) {
      free_.integrate(std::span<const Vec2f>(points_), res_.T_map_sensor);
      res_.timings.free_space_ms = sw.lap_ms();
    }
    ++frame_counter_;
  }

  PipelineConfig cfg_;
  Flattener<float> flatten_;
  Rasterizer raster_;
  detail::DetectorVariant detector_;
  LocalFusion local_;
  GlobalMapper global_;
  HeightStage height_;
  FreeSpaceGrid free_;
  PostProcessor post_;
  std::vector<Vec3f> levelled_;
  std::vector<Vec2f> points_;
  HeightCells cells_;  // the last flatten's height cells (views into flatten_)
  cv::Mat bev_;
  FrameResult res_;
  int frame_counter_ = 0;
};

}  // namespace bevstruct
