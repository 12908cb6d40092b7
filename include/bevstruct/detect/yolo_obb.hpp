#pragma once
/// @file YOLO-OBB detector: BEV image → oriented boxes (ONNX model) → metric
/// walls and columns. Satisfies the `Detector` concept of detections.hpp.
///
/// Model contract (/work/shared/CONTRACTS.md, "YOLO-OBB"): one input
/// [1, C, S, S] float in [0, 1] (C = 1 for bevstruct models: the binary BEV;
/// C = 3 for Ultralytics exports: the grey value replicated), and one output in
/// the Ultralytics OBB layout [1, 4 + nc + 1, N]:
///   rows 0..3      cx, cy, w, h in input pixels (edge coordinates: pixel i spans [i, i+1)),
///   rows 4..4+nc-1 class scores after the sigmoid (0 = wall, 1 = column),
///   row  4+nc      the box angle θ [rad]; the w side points along (cos θ, sin θ)
///                  in the input image (x right, y down).
/// N = Σ_s (S/s)² over the strides 8, 16, 32 (2100 at S = 320), so the runner
/// can tell which input size a model was exported for.
///
/// Preprocessing (exact, invertible): a square crop of side
///   side = round(2·E / res) BEV px,  x0 = round(cu + 0.5 − side/2), y0 likewise,
/// around the sensor pixel (cu, cv) of the BevGrid, zero-padded outside the
/// image, converted to float /255 and area-resized (cv::INTER_AREA) to S × S.
/// With s = side/S [BEV px per input px], an input edge coordinate q maps to the
/// BEV pixel-centre coordinate u = x0 + q·s − 0.5 (v likewise); metres come only
/// from BevGrid::pixel_to_metric. The map is a similarity, so lengths scale by
/// s·res exactly. The Python trainer (bevstruct.train.synth) uses the same map.
///
/// Post-processing: best class per anchor, confidence threshold, class-wise
/// greedy rotated NMS (exact intersections by convex polygon clipping;
/// the IoU is taken on boxes whose sides are floored at nms_min_side_px, so two
/// 2-px-thin duplicates of one wall still overlap; a box mostly inside a kept
/// one, a fragment of a longer wall, is dropped too), then
///   wall   = the long-axis centre line, endpoints at the midpoints of the short
///            edges, thickness = short side;
///   column = centre, radius = (w + h)/4.
///
/// Backends (YoloObbConfig.backend):
///   "opencv-dnn"   `OpenCvDnnBackend`, cv::dnn::readNetFromONNX; always there.
///   "onnxruntime"  `OrtBackend`, the ONNX Runtime C++ API, compiled when the
///                  user defines BEVSTRUCT_WITH_ONNXRUNTIME and its headers are
///                  found (CMake does both where libonnxruntime-dev is
///                  installed: Debian 13); otherwise a `YoloInferFactory` the
///                  caller supplies (the Python binding's: the onnxruntime
///                  package).
///   "auto"         (default) ONNX Runtime where either is there, else OpenCV
///                  DNN: ONNX Runtime is the faster one on the shipped models
///                  (benchmarks/yolo_backends.py). `YoloAutoBackend` resolves it
///                  and says which and why (name(), reason()).
/// Threads: ONNX Runtime runs `YoloObbConfig.threads` intra-op threads; OpenCV
/// DNN follows cv::setNumThreads (process-wide; the caller sets it).

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <concepts>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/detect/detections.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

#if defined(BEVSTRUCT_WITH_ONNXRUNTIME) && __has_include(<onnxruntime_cxx_api.h>)
#include <onnxruntime_cxx_api.h>
#define BEVSTRUCT_HAS_ORT 1
#else
#define BEVSTRUCT_HAS_ORT 0
#endif

namespace bevstruct {

/// Configuration of the YOLO-OBB detector.
struct YoloObbConfig {
  std::string model_path = "models/yolo_obb.onnx";  ///< ONNX file (Ultralytics OBB output layout)
  /// Model input side S [px]; multiple of 32, in [32, 2048]. The default 640 px with
  /// crop_half_extent_m 16 keeps the 5 cm per input px the model was trained at and sees
  /// ±16 m. Against the ±8 m / 320 px crop it raised the simulated garage's map F1 from
  /// 0.59 to 0.85 and left the other three scenarios within ±0.01. Small apartments (R2V)
  /// lose a little: median 0.709 → 0.690; configs/yolo_320.yaml selects the 320 px model.
  /// Inference costs ~4× (BENCHMARKS.md).
  int input_px = 640;
  int input_channels = 1;             ///< 1 (bevstruct models) or 3 (Ultralytics exports)
  int num_classes = 2;                ///< nc of the model, ≥ 1
  double crop_half_extent_m = 16.0;   ///< half side E of the square crop around the sensor [m], > 0
  double conf_threshold = 0.4;        ///< minimum class score, in (0, 1); 0.4 maximised the shipped model's validation wall F1 (models/MODEL_CARD.md)
  double nms_iou_threshold = 0.45;    ///< rotated-IoU above which the weaker box is dropped, in (0, 1]
  double nms_min_side_px = 6.0;       ///< box sides are floored at this for the NMS IoU [input px], ≥ 0
  double nms_containment = 0.6;       ///< drop a box with ≥ this share of its area inside a kept one, (0, 1]; > 1 = off
  double nms_max_short_side_px = 6.0; ///< the short side is capped at this for the NMS overlap [input px]
  double collinear_angle_rad = 10.0 * std::numbers::pi / 180.0;  ///< collinear wall suppression: angle tolerance [rad]
  double collinear_dist_px = 5.0;     ///< … midpoint-to-line distance [input px]; 0 = off
  double collinear_overlap = 0.5;     ///< … share of the weaker wall's length on the stronger one, (0, 1]
  int max_candidates = 2000;          ///< boxes kept (by score) before NMS, ≥ 1
  int max_detections = 200;           ///< boxes kept after NMS, ≥ 1
  int wall_class = 0;                 ///< class id of walls (−1 = none)
  int column_class = 1;               ///< class id of columns (−1 = none)
  std::string backend = "auto";       ///< "auto" | "opencv-dnn" | "onnxruntime" (see the file comment)
  int threads = 1;                    ///< ONNX Runtime intra-op threads, in [1, 64] (OpenCV DNN: cv::setNumThreads)

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(!model_path.empty(), "YoloObbConfig.model_path must not be empty");
    BEVSTRUCT_CHECK(input_px >= 32 && input_px <= 2048 && input_px % 32 == 0,
                    "YoloObbConfig.input_px must be a multiple of 32 in [32, 2048], got " << input_px);
    BEVSTRUCT_CHECK(input_channels == 1 || input_channels == 3,
                    "YoloObbConfig.input_channels must be 1 or 3, got " << input_channels);
    BEVSTRUCT_CHECK(num_classes >= 1 && num_classes <= 1000,
                    "YoloObbConfig.num_classes must be in [1, 1000], got " << num_classes);
    check_positive(crop_half_extent_m, "YoloObbConfig.crop_half_extent_m");
    BEVSTRUCT_CHECK(std::isfinite(conf_threshold) && conf_threshold > 0 && conf_threshold < 1,
                    "YoloObbConfig.conf_threshold must be in (0, 1), got " << conf_threshold);
    BEVSTRUCT_CHECK(std::isfinite(nms_iou_threshold) && nms_iou_threshold > 0 && nms_iou_threshold <= 1,
                    "YoloObbConfig.nms_iou_threshold must be in (0, 1], got " << nms_iou_threshold);
    check_non_negative(nms_min_side_px, "YoloObbConfig.nms_min_side_px");
    check_positive(nms_max_short_side_px, "YoloObbConfig.nms_max_short_side_px");
    check_positive(collinear_angle_rad, "YoloObbConfig.collinear_angle_rad");
    check_non_negative(collinear_dist_px, "YoloObbConfig.collinear_dist_px");
    BEVSTRUCT_CHECK(std::isfinite(collinear_overlap) && collinear_overlap > 0 && collinear_overlap <= 1,
                    "YoloObbConfig.collinear_overlap must be in (0, 1], got " << collinear_overlap);
    BEVSTRUCT_CHECK(std::isfinite(nms_containment) && nms_containment > 0,
                    "YoloObbConfig.nms_containment must be > 0 (> 1 disables it), got " << nms_containment);
    BEVSTRUCT_CHECK(max_candidates >= 1, "YoloObbConfig.max_candidates must be >= 1, got " << max_candidates);
    BEVSTRUCT_CHECK(max_detections >= 1, "YoloObbConfig.max_detections must be >= 1, got " << max_detections);
    BEVSTRUCT_CHECK(wall_class >= -1 && wall_class < num_classes,
                    "YoloObbConfig.wall_class must be -1 or a class id < num_classes, got " << wall_class);
    BEVSTRUCT_CHECK(column_class >= -1 && column_class < num_classes,
                    "YoloObbConfig.column_class must be -1 or a class id < num_classes, got " << column_class);
    BEVSTRUCT_CHECK(wall_class != column_class || wall_class == -1,
                    "YoloObbConfig.wall_class and column_class must differ, both are " << wall_class);
    BEVSTRUCT_CHECK(backend == "auto" || backend == "opencv-dnn" || backend == "onnxruntime",
                    "YoloObbConfig.backend must be 'auto', 'opencv-dnn' or 'onnxruntime', got '" << backend << "'");
    BEVSTRUCT_CHECK(threads >= 1 && threads <= 64, "YoloObbConfig.threads must be in [1, 64], got " << threads);
  }
};

/// One oriented box in model-input pixels.
struct ObbBox {
  float cx = 0, cy = 0;   ///< centre [input px, edge coordinates]
  float w = 0, h = 0;     ///< side along (cos θ, sin θ) and across it [input px], ≥ 0
  float angle_rad = 0;    ///< θ [rad] (any value; the box is π-periodic)
  float score = 0;        ///< class score in [0, 1]
  int class_id = 0;       ///< class index
};

/// Number of anchors N of a stride-8/16/32 head at input side S: Σ (S/s)².
inline int obb_anchor_count(int input_px) {
  int n = 0;
  for (int s : {8, 16, 32}) n += (input_px / s) * (input_px / s);
  return n;
}

/// The crop/scale map between a BEV image and the model input (see the file
/// comment). Invariant: side ≥ 1, scale = side / input_px > 0.
struct CropTransform {
  int x0 = 0, y0 = 0;   ///< top-left of the crop in BEV pixel-edge coordinates [BEV px]
  int side = 1;         ///< crop side [BEV px]
  int input_px = 1;     ///< model input side [px]
  double scale = 1.0;   ///< BEV px per input px

  /// The crop for `grid` at `input_px` covering ±half_extent_m around the sensor.
  static CropTransform make(const BevGrid& grid, int input_px, double half_extent_m) {
    check_positive(half_extent_m, "crop half_extent_m");
    BEVSTRUCT_CHECK(input_px >= 1, "CropTransform input_px must be >= 1, got " << input_px);
    CropTransform t;
    const double side = std::round(2.0 * half_extent_m / grid.resolution_m_per_px());
    BEVSTRUCT_CHECK(side <= 4.0 * kMaxBevSize, "crop of ±" << half_extent_m << " m at "
                                                         << grid.resolution_m_per_px() << " m/px is too large");
    t.side = std::max(1, int(side));
    t.x0 = int(std::floor(grid.sensor_col_px() + 0.5 - t.side / 2.0 + 0.5));
    t.y0 = int(std::floor(grid.sensor_row_px() + 0.5 - t.side / 2.0 + 0.5));
    t.input_px = input_px;
    t.scale = double(t.side) / double(input_px);
    return t;
  }
  /// Input edge coordinates (q_x, q_y) → BEV pixel-centre coordinates (u, v).
  Vec2d input_to_bev(const Vec2d& q) const { return Vec2d(x0 + q.x() * scale - 0.5, y0 + q.y() * scale - 0.5); }
  /// BEV pixel-centre coordinates (u, v) → input edge coordinates; exact inverse of input_to_bev.
  Vec2d bev_to_input(const Vec2d& uv) const {
    return Vec2d((uv.x() + 0.5 - x0) / scale, (uv.y() + 0.5 - y0) / scale);
  }
  /// The crop rectangle in BEV pixels (may extend past the image).
  cv::Rect rect() const { return cv::Rect(x0, y0, side, side); }
};

/// Copies the crop of `bev` (CV_8UC1, zero outside the image) into `crop`,
/// then area-resizes it as float in [0, 1] into `input` (CV_32FC1, S × S).
/// `crop` and `cropf` are reusable buffers.
inline void preprocess_bev(const cv::Mat& bev, const CropTransform& t, cv::Mat& crop, cv::Mat& cropf,
                           cv::Mat& input) {
  BEVSTRUCT_CHECK(!bev.empty() && bev.type() == CV_8UC1, "YOLO preprocess: bev must be a non-empty CV_8UC1 image");
  crop.create(t.side, t.side, CV_8UC1);
  crop.setTo(0);
  const cv::Rect inter = t.rect() & cv::Rect(0, 0, bev.cols, bev.rows);
  if (inter.area() > 0) bev(inter).copyTo(crop(cv::Rect(inter.x - t.x0, inter.y - t.y0, inter.width, inter.height)));
  crop.convertTo(cropf, CV_32F, 1.0 / 255.0);
  if (t.side == t.input_px)
    cropf.copyTo(input);
  else
    cv::resize(cropf, input, cv::Size(t.input_px, t.input_px), 0, 0, cv::INTER_AREA);
}

/// Decodes a [1, 4 + nc + 1, N] (or [4 + nc + 1, N]) CV_32F output: per anchor the
/// best class; keeps scores ≥ conf (non-finite values are skipped), at most
/// `max_candidates` by score, into `out` (cleared first). Throws bevstruct::IoError
/// when the tensor does not have the layout.
inline void decode_obb_output(const cv::Mat& output, int num_classes, double conf, int max_candidates,
                              std::vector<ObbBox>& out) {
  out.clear();
  BEVSTRUCT_CHECK_IO(output.type() == CV_32F, "YOLO model output must be float32, got OpenCV type " << output.type());
  const int C = 4 + num_classes + 1;
  int rows = 0, n = 0;
  if (output.dims == 3 && output.size[0] == 1) {
    rows = output.size[1];
    n = output.size[2];
  } else if (output.dims == 2) {
    rows = output.size[0];
    n = output.size[1];
  } else {
    std::ostringstream os;
    for (int i = 0; i < output.dims; ++i) os << (i ? "x" : "") << output.size[i];
    BEVSTRUCT_CHECK_IO(false, "YOLO model output has shape " << os.str()
                                                             << ", expected the Ultralytics OBB layout [1, " << C
                                                             << ", N] (cx, cy, w, h, " << num_classes
                                                             << " class scores, angle)");
  }
  BEVSTRUCT_CHECK_IO(rows == C, "YOLO model output has " << rows << " rows, expected 4 + nc + 1 = " << C
                                                         << " for nc = " << num_classes
                                                         << " (Ultralytics OBB layout [1, 4 + nc + 1, N])");
  BEVSTRUCT_CHECK_IO(output.isContinuous(), "YOLO model output must be continuous");
  const float* p = output.ptr<float>();
  const auto row = [&](int r) { return p + std::size_t(r) * std::size_t(n); };
  const float conf_f = float(conf);
  for (int i = 0; i < n; ++i) {
    int best = -1;
    float bs = -1.0f;
    for (int c = 0; c < num_classes; ++c) {
      const float s = row(4 + c)[i];
      if (std::isfinite(s) && s > bs) bs = s, best = c;
    }
    if (best < 0 || bs < conf_f) continue;
    ObbBox b{row(0)[i], row(1)[i], row(2)[i], row(3)[i], row(4 + num_classes)[i], bs, best};
    if (!(std::isfinite(b.cx) && std::isfinite(b.cy) && std::isfinite(b.w) && std::isfinite(b.h) &&
          std::isfinite(b.angle_rad)))
      continue;
    b.w = std::max(b.w, 0.0f);
    b.h = std::max(b.h, 0.0f);
    out.push_back(b);
  }
  if (int(out.size()) > max_candidates) {
    std::nth_element(out.begin(), out.begin() + max_candidates, out.end(),
                     [](const ObbBox& a, const ObbBox& b) { return a.score > b.score; });
    out.resize(std::size_t(max_candidates));
  }
}

namespace detail {
/// The box NMS compares: both sides floored at `min_side`, then the short side
/// capped at max(min_side, max_short). Returns (w, h).
inline std::pair<double, double> nms_sides(const ObbBox& b, double min_side, double max_short) {
  double w = std::max(double(b.w), min_side), h = std::max(double(b.h), min_side);
  const double cap = std::max(min_side, max_short);
  (w < h ? w : h) = std::min(w < h ? w : h, cap);
  return {w, h};
}
/// Corners of a (cx, cy, w, h, θ) box (counter-clockwise in a y-down image).
inline std::array<Vec2d, 4> obb_corners(const ObbBox& b, double w, double h) {
  const double c = std::cos(double(b.angle_rad)), s = std::sin(double(b.angle_rad));
  const double hw = 0.5 * w, hh = 0.5 * h;
  const Vec2d ctr(b.cx, b.cy), v1(c * hw, s * hw), v2(-s * hh, c * hh);
  return {ctr + v1 + v2, ctr + v1 - v2, ctr - v1 - v2, ctr - v1 + v2};
}
/// Exact intersection area of two convex quadrilaterals (Sutherland–Hodgman;
/// points on a clipping edge count as inside, so coincident edges are exact).
inline double convex_intersection_area(const std::array<Vec2d, 4>& p, const std::array<Vec2d, 4>& q) {
  std::array<Vec2d, 16> buf_a, buf_b;
  int n = 4;
  for (int i = 0; i < 4; ++i) buf_a[std::size_t(i)] = p[std::size_t(i)];
  const auto cross = [](const Vec2d& a, const Vec2d& b) { return a.x() * b.y() - a.y() * b.x(); };
  const double orient = cross(q[1] - q[0], q[2] - q[1]) >= 0 ? 1.0 : -1.0;
  auto* cur = &buf_a;
  auto* nxt = &buf_b;
  for (int e = 0; e < 4 && n > 0; ++e) {
    const Vec2d a = q[std::size_t(e)], d = q[std::size_t((e + 1) % 4)] - a;
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const Vec2d& u = (*cur)[std::size_t(i)];
      const Vec2d& v = (*cur)[std::size_t((i + 1) % n)];
      const double su = orient * cross(d, u - a), sv = orient * cross(d, v - a);
      if (su >= 0 && m < 16) (*nxt)[std::size_t(m++)] = u;
      if ((su >= 0) != (sv >= 0) && m < 16) (*nxt)[std::size_t(m++)] = u + (su / (su - sv)) * (v - u);
    }
    n = m;
    std::swap(cur, nxt);
  }
  double area2 = 0;
  for (int i = 0; i < n; ++i) area2 += cross((*cur)[std::size_t(i)], (*cur)[std::size_t((i + 1) % n)]);
  return 0.5 * std::abs(area2);
}
}  // namespace detail

/// Class-wise greedy rotated NMS. In score order, a box is dropped when, with
/// both boxes' sides floored at min_side_px and their short sides capped at
/// max(min_side_px, max_short_side_px) (so fat fragments and thin duplicates of
/// one wall become bands of one width along their centre lines), its IoU with a kept box of its
/// class exceeds iou_threshold, or ≥ `containment` of its own area lies inside
/// a kept box (a fragment of a longer wall; > 1 disables). Intersections are
/// exact (convex polygon clipping). Keeps at most max_det boxes,
/// sorted by score. Same rule as bevstruct.train.metrics.nms_rotated.
inline std::vector<ObbBox> rotated_nms(const std::vector<ObbBox>& boxes, double iou_threshold, double min_side_px,
                                       int max_det, double containment = 1.01, double max_short_side_px = 1e9) {
  std::vector<int> order(boxes.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = int(i);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return boxes[std::size_t(a)].score > boxes[std::size_t(b)].score; });
  struct Kept {
    std::array<Vec2d, 4> corners;
    Vec2d center;
    double area, radius;
  };
  std::vector<ObbBox> result;
  std::vector<Kept> kept;
  for (int i : order) {
    const ObbBox& b = boxes[std::size_t(i)];
    const auto [w, h] = detail::nms_sides(b, min_side_px, max_short_side_px);
    const Kept r{detail::obb_corners(b, w, h), Vec2d(b.cx, b.cy), w * h, 0.5 * std::hypot(w, h)};
    bool keep = true;
    for (std::size_t k = 0; k < result.size() && keep; ++k) {
      if (result[k].class_id != b.class_id) continue;
      const Kept& q = kept[k];
      if ((r.center - q.center).norm() > r.radius + q.radius) continue;  // circumscribed circles apart
      const double inter = detail::convex_intersection_area(r.corners, q.corners);
      const double uni = r.area + q.area - inter;
      if ((uni > 0 && inter / uni > iou_threshold) || inter >= containment * r.area) keep = false;
    }
    if (!keep) continue;
    result.push_back(b);
    kept.push_back(r);
    if (int(result.size()) >= max_det) break;
  }
  return result;
}

/// Drops, in score order, a wall box (class `wall_class`) whose centre line runs
/// along a kept, stronger wall: angle ≤ max_angle_rad, its midpoint within
/// max_dist_px of the kept line, and ≥ min_overlap of its length projecting onto
/// the kept segment (fragments and offset duplicates that IoU-NMS lets through).
/// `boxes` must be sorted by score; other classes pass unchanged.
inline std::vector<ObbBox> suppress_collinear_walls(const std::vector<ObbBox>& boxes, int wall_class,
                                                    double max_angle_rad, double max_dist_px, double min_overlap) {
  std::vector<ObbBox> out;
  std::vector<std::pair<Vec2d, Vec2d>> segs;
  const double cos_t = std::cos(max_angle_rad);
  for (const auto& b : boxes) {
    if (b.class_id != wall_class) {
      out.push_back(b);
      continue;
    }
    const double c = std::cos(double(b.angle_rad)), s = std::sin(double(b.angle_rad));
    const bool w_long = b.w >= b.h;
    const Vec2d dir = w_long ? Vec2d(c, s) : Vec2d(-s, c);
    const double L = w_long ? b.w : b.h;
    const Vec2d ctr(b.cx, b.cy), p1 = ctr - dir * (0.5 * L), p2 = ctr + dir * (0.5 * L);
    bool drop = false;
    for (const auto& [g1, g2] : segs) {
      const Vec2d gd = g2 - g1;
      const double gl = gd.norm();
      if (gl < 1e-9 || L < 1e-9) continue;
      const Vec2d gu = gd / gl;
      if (std::abs(gu.dot(dir)) < cos_t) continue;
      if (std::abs((ctr - g1).dot(Vec2d(-gu.y(), gu.x()))) > max_dist_px) continue;
      double a = (p1 - g1).dot(gu), e = (p2 - g1).dot(gu);
      if (a > e) std::swap(a, e);
      if (std::max(0.0, std::min(e, gl) - std::max(a, 0.0)) >= min_overlap * L) {
        drop = true;
        break;
      }
    }
    if (drop) continue;
    out.push_back(b);
    segs.emplace_back(p1, p2);
  }
  return out;
}

/// A box (input px) → a metric wall: the long-axis centre line with endpoints at
/// the midpoints of the short edges, thickness = short side (× s·res).
inline WallDetection obb_to_wall(const ObbBox& b, const CropTransform& t, const BevGrid& grid) {
  const double c = std::cos(double(b.angle_rad)), s = std::sin(double(b.angle_rad));
  const bool w_long = b.w >= b.h;
  const Vec2d dir = w_long ? Vec2d(c, s) : Vec2d(-s, c);
  const double half_len = 0.5 * (w_long ? b.w : b.h);
  const Vec2d ctr(b.cx, b.cy);
  WallDetection w;
  w.segment = Segment2d(grid.pixel_to_metric(t.input_to_bev(ctr - dir * half_len)),
                        grid.pixel_to_metric(t.input_to_bev(ctr + dir * half_len)));
  w.thickness_m = double(w_long ? b.h : b.w) * t.scale * grid.resolution_m_per_px();
  w.score = b.score;
  w.support = 1;
  return w;
}

/// A box (input px) → a metric column: centre, radius = (w + h)/4 (× s·res).
inline ColumnDetection obb_to_column(const ObbBox& b, const CropTransform& t, const BevGrid& grid) {
  ColumnDetection col;
  col.center_m = grid.pixel_to_metric(t.input_to_bev(Vec2d(b.cx, b.cy)));
  col.radius_m = 0.25 * double(b.w + b.h) * t.scale * grid.resolution_m_per_px();
  col.score = b.score;
  return col;
}

// ---------------------------------------------------------------------------
// Backends
// ---------------------------------------------------------------------------

/// What YoloObbDetector needs from an inference backend.
template <class B>
concept YoloBackend = requires(B b, const std::string& path, const cv::Mat& blob) {
  b.load(path);                                   // throws bevstruct::IoError on a missing/corrupt model
  { b.infer(blob) } -> std::convertible_to<cv::Mat>;  // [1, C, S, S] float blob → output tensor (CV_32F)
  { std::as_const(b).name() } -> std::convertible_to<std::string>;
};

/// OpenCV DNN backend (cv::dnn::readNetFromONNX, CPU, DNN_BACKEND_OPENCV).
class OpenCvDnnBackend {
 public:
  /// Loads the ONNX file; throws bevstruct::IoError when it cannot be parsed.
  void load(const std::string& path) {
    try {
      net_ = cv::dnn::readNetFromONNX(path);
    } catch (const cv::Exception& e) {
      BEVSTRUCT_CHECK_IO(false, "YOLO model '" << path << "' is not a loadable ONNX model: " << e.what());
    }
    BEVSTRUCT_CHECK_IO(!net_.empty(), "YOLO model '" << path << "' loaded as an empty network");
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  }
  /// Runs the network; the returned Mat is valid until the next call.
  cv::Mat infer(const cv::Mat& blob) {
    net_.setInput(blob);
    return net_.forward();
  }
  static std::string name() { return "opencv-dnn"; }

 private:
  cv::dnn::Net net_;
};

#if BEVSTRUCT_HAS_ORT
/// ONNX Runtime backend (CPU execution provider, one intra-op thread by default).
/// Compiled only with BEVSTRUCT_WITH_ONNXRUNTIME defined and its headers found.
class OrtBackend {
 public:
  explicit OrtBackend(int intra_op_threads = 1) : threads_(intra_op_threads) {}
  void load(const std::string& path) {
    try {
      Ort::SessionOptions so;
      so.SetIntraOpNumThreads(threads_);
      so.SetInterOpNumThreads(1);
      so.SetExecutionMode(ORT_SEQUENTIAL);
      session_ = std::make_unique<Ort::Session>(env_, path.c_str(), so);
      Ort::AllocatorWithDefaultOptions alloc;
      in_name_ = session_->GetInputNameAllocated(0, alloc).get();
      out_name_ = session_->GetOutputNameAllocated(0, alloc).get();
    } catch (const Ort::Exception& e) {
      BEVSTRUCT_CHECK_IO(false, "YOLO model '" << path << "' cannot be loaded by ONNX Runtime: " << e.what());
    }
  }
  cv::Mat infer(const cv::Mat& blob) {
    std::vector<int64_t> shape(std::size_t(blob.dims));
    for (int i = 0; i < blob.dims; ++i) shape[std::size_t(i)] = blob.size[i];
    auto mem = Ort::MemoryInfo::CreateCpu(OrtArenaAllocator, OrtMemTypeDefault);
    Ort::Value in = Ort::Value::CreateTensor<float>(mem, const_cast<float*>(blob.ptr<float>()), blob.total(),
                                                    shape.data(), shape.size());
    const char* in_names[] = {in_name_.c_str()};
    const char* out_names[] = {out_name_.c_str()};
    try {
      auto outs = session_->Run(Ort::RunOptions{nullptr}, in_names, &in, 1, out_names, 1);
      auto info = outs[0].GetTensorTypeAndShapeInfo();
      std::vector<int> dims;
      for (auto d : info.GetShape()) dims.push_back(int(d));
      cv::Mat(int(dims.size()), dims.data(), CV_32F, outs[0].GetTensorMutableData<float>()).copyTo(out_);
    } catch (const Ort::Exception& e) {
      BEVSTRUCT_CHECK_IO(false, "ONNX Runtime inference failed: " << e.what());
    }
    return out_;
  }
  static std::string name() { return "onnxruntime (C++)"; }

 private:
  int threads_;
  Ort::Env env_{ORT_LOGGING_LEVEL_WARNING, "bevstruct"};
  std::unique_ptr<Ort::Session> session_;
  std::string in_name_, out_name_;
  cv::Mat out_;
};
#endif

/// An inference function for one loaded model: [1, C, S, S] float blob → the
/// output tensor (CV_32F, valid until the next call).
using YoloInferFn = std::function<cv::Mat(const cv::Mat& blob)>;
/// Loads a model for a runtime this build does not link and returns its
/// inference function; throws bevstruct::IoError when the model cannot be
/// loaded. Arguments: the model path and the intra-op thread count. The Python
/// binding supplies one over the onnxruntime package.
using YoloInferFactory = std::function<YoloInferFn(const std::string& model_path, int threads)>;

/// The backend YoloObbConfig.backend names, resolved when the model loads:
///   "opencv-dnn"  OpenCvDnnBackend;
///   "onnxruntime" OrtBackend where compiled, else the supplied factory, else
///                 an error that says how to get one;
///   "auto"        "onnxruntime" where either is there, else OpenCV DNN.
/// name() and reason() say what was chosen and why.
class YoloAutoBackend {
 public:
  /// `external` / `external_name`: an ONNX Runtime this build does not link
  /// (empty: none), and what to call it.
  explicit YoloAutoBackend(const YoloObbConfig& cfg = {}, YoloInferFactory external = {},
                           std::string external_name = "onnxruntime (Python package)")
      : choice_(cfg.backend), threads_(cfg.threads), external_(std::move(external)),
        external_name_(std::move(external_name)) {}

  /// Whether ONNX Runtime is linked into this build.
  static constexpr bool has_cpp_onnxruntime() { return BEVSTRUCT_HAS_ORT != 0; }

  void load(const std::string& path) {
    const bool want_ort = choice_ == "onnxruntime" || choice_ == "auto";
    if (want_ort && has_cpp_onnxruntime()) {
#if BEVSTRUCT_HAS_ORT
      OrtBackend b(threads_);
      b.load(path);
      impl_.emplace<OrtBackend>(std::move(b));
      name_ = OrtBackend::name();
#endif
      reason_ = choice_ == "auto" ? "auto: ONNX Runtime is linked into this build (faster than OpenCV DNN)"
                                  : "backend = onnxruntime";
    } else if (want_ort && external_) {
      impl_.emplace<YoloInferFn>(external_(path, threads_));
      BEVSTRUCT_CHECK_IO(bool(std::get<YoloInferFn>(impl_)), "the ONNX Runtime factory gave no inference function for '"
                                                                 << path << "'");
      name_ = external_name_;
      reason_ = choice_ == "auto" ? "auto: this build links no ONNX Runtime, " + external_name_ +
                                        " is there (faster than OpenCV DNN)"
                                  : "backend = onnxruntime, through " + external_name_;
    } else {
      BEVSTRUCT_CHECK(choice_ != "onnxruntime",
                      "YoloObbConfig.backend = 'onnxruntime', but this build links no ONNX Runtime and none was "
                      "supplied: install libonnxruntime-dev (Debian 13) and build with BEVSTRUCT_WITH_ONNXRUNTIME, "
                      "or from Python `pip install onnxruntime`; or set backend = 'opencv-dnn'");
      OpenCvDnnBackend b;
      b.load(path);
      impl_.emplace<OpenCvDnnBackend>(std::move(b));
      name_ = OpenCvDnnBackend::name();
      reason_ = choice_ == "auto" ? "auto: no ONNX Runtime in this build or environment" : "backend = opencv-dnn";
    }
  }
  cv::Mat infer(const cv::Mat& blob) {
    return std::visit(
        [&](auto& b) -> cv::Mat {
          using B = std::decay_t<decltype(b)>;
          if constexpr (std::is_same_v<B, std::monostate>) {
            BEVSTRUCT_CHECK(false, "YoloAutoBackend::infer before load()");
            return {};
          } else if constexpr (std::is_same_v<B, YoloInferFn>) {
            return b(blob);
          } else {
            return b.infer(blob);
          }
        },
        impl_);
  }
  /// The backend in use ("" before load()).
  const std::string& name() const { return name_; }
  /// Why it was chosen ("" before load()).
  const std::string& reason() const { return reason_; }

 private:
  std::string choice_;
  int threads_ = 1;
  YoloInferFactory external_;
  std::string external_name_;
#if BEVSTRUCT_HAS_ORT
  std::variant<std::monostate, OpenCvDnnBackend, YoloInferFn, OrtBackend> impl_;
#else
  std::variant<std::monostate, OpenCvDnnBackend, YoloInferFn> impl_;
#endif
  std::string name_, reason_;
};

/// Wall-clock breakdown of the last run() [ms].
struct YoloTiming {
  double preprocess_ms = 0, inference_ms = 0, postprocess_ms = 0;
};

/// Stage: Frame (BEV image + grid) → metric walls and columns, through an
/// oriented-box model. Loads and checks the model in the constructor: a missing
/// file, an unparsable model (bevstruct::IoError), a model that does not run at
/// `input_px`, or whose output is not [1, 4 + nc + 1, N(input_px)] (IoError
/// naming the size it was exported for) never get past it.
template <YoloBackend Backend = YoloAutoBackend>
class YoloObbDetector {
 public:
  using Config = YoloObbConfig;

  /// With the backend the config names (YoloAutoBackend) or a default-made one.
  explicit YoloObbDetector(const Config& cfg) : YoloObbDetector(cfg, make_backend(cfg)) {}
  YoloObbDetector(const Config& cfg, Backend backend) : cfg_(cfg), backend_(std::move(backend)) {
    cfg_.validate();
    BEVSTRUCT_CHECK_IO(std::filesystem::is_regular_file(cfg_.model_path),
                       "YOLO model not found: '" << cfg_.model_path << "'");
    backend_.load(cfg_.model_path);
    check_model();
  }

  const Config& config() const { return cfg_; }
  static std::string name() { return "yolo"; }
  /// The inference backend in use, and why it was chosen (YoloAutoBackend).
  std::string backend_name() const { return backend_.name(); }
  std::string backend_reason() const {
    if constexpr (std::is_same_v<Backend, YoloAutoBackend>) return backend_.reason();
    else return "fixed by the detector's type";
  }
  /// Timing of the last run().
  const YoloTiming& last_timing() const { return timing_; }

  /// Detects walls and columns in frame.bev (CV_8UC1 of frame.grid's size).
  Detections run(const Frame& frame) {
    Detections det;
    run(frame, det);
    return det;
  }

  /// As run(frame), reusing `det` (cleared first).
  void run(const Frame& frame, Detections& det) {
    using clk = std::chrono::steady_clock;
    det.clear();
    BEVSTRUCT_CHECK(!frame.bev.empty(), "YoloObbDetector: frame.bev is empty (the detector needs the BEV image)");
    BEVSTRUCT_CHECK(frame.bev.type() == CV_8UC1, "YoloObbDetector: frame.bev must be CV_8UC1, got type "
                                                     << frame.bev.type());
    BEVSTRUCT_CHECK(frame.bev.cols == frame.grid.width_px() && frame.bev.rows == frame.grid.height_px(),
                    "YoloObbDetector: frame.bev is " << frame.bev.cols << "x" << frame.bev.rows
                                                     << " but frame.grid is " << frame.grid.width_px() << "x"
                                                     << frame.grid.height_px());
    const auto t0 = clk::now();
    const CropTransform t = preprocess(frame.bev, frame.grid);
    const auto t1 = clk::now();
    const cv::Mat out = backend_.infer(blob_);
    const auto t2 = clk::now();
    postprocess(out, t, frame.grid, det);
    const auto t3 = clk::now();
    const auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
    timing_ = {ms(t0, t1), ms(t1, t2), ms(t2, t3)};
  }

  /// BEV → model input (kept in the member buffer; see input()). Returns the transform.
  CropTransform preprocess(const cv::Mat& bev, const BevGrid& grid) {
    const CropTransform t = CropTransform::make(grid, cfg_.input_px, cfg_.crop_half_extent_m);
    preprocess_bev(bev, t, crop_, cropf_, input_);
    fill_blob();
    return t;
  }
  /// The last model input, CV_32FC1 S × S in [0, 1].
  const cv::Mat& input() const { return input_; }

  /// Runs the backend on a CV_32FC1 S × S input image; returns the raw output tensor.
  cv::Mat infer(const cv::Mat& input_image) {
    BEVSTRUCT_CHECK(input_image.type() == CV_32FC1 && input_image.rows == cfg_.input_px &&
                        input_image.cols == cfg_.input_px,
                    "YoloObbDetector::infer: input must be CV_32FC1 " << cfg_.input_px << "x" << cfg_.input_px
                                                                      << ", got " << input_image.cols << "x"
                                                                      << input_image.rows << " type "
                                                                      << input_image.type());
    input_image.copyTo(input_);
    fill_blob();
    return backend_.infer(blob_);
  }

  /// Output tensor → detections (threshold, NMS, metric conversion).
  void postprocess(const cv::Mat& out, const CropTransform& t, const BevGrid& grid, Detections& det) {
    decode_obb_output(out, cfg_.num_classes, cfg_.conf_threshold, cfg_.max_candidates, cand_);
    boxes_ = rotated_nms(cand_, cfg_.nms_iou_threshold, cfg_.nms_min_side_px, cfg_.max_detections,
                         cfg_.nms_containment, cfg_.nms_max_short_side_px);
    if (cfg_.collinear_dist_px > 0 && cfg_.wall_class >= 0)
      boxes_ = suppress_collinear_walls(boxes_, cfg_.wall_class, cfg_.collinear_angle_rad, cfg_.collinear_dist_px,
                                        cfg_.collinear_overlap);
    det.raw.crop = t.rect();
    for (const auto& b : boxes_) {
      if (b.class_id == cfg_.wall_class) {
        det.walls.push_back(obb_to_wall(b, t, grid));
        const auto& s = det.walls.back().segment;
        det.raw.pixel_segments.emplace_back(grid.metric_to_pixel(s.p1), grid.metric_to_pixel(s.p2));
      } else if (b.class_id == cfg_.column_class) {
        det.columns.push_back(obb_to_column(b, t, grid));
      }
    }
  }
  /// The boxes kept by the last postprocess (input px).
  const std::vector<ObbBox>& boxes() const { return boxes_; }

 private:
  static Backend make_backend(const Config& cfg) {
    if constexpr (std::is_constructible_v<Backend, const Config&>) return Backend(cfg);
    else return Backend();
  }

  void fill_blob() {
    const int S = cfg_.input_px;
    if (cfg_.input_channels == 1) {
      blob_ = cv::Mat(std::vector<int>{1, 1, S, S}, CV_32F, input_.data);  // header over input_, zero copy
    } else {
      blob3_.create(std::vector<int>{1, 3, S, S}, CV_32F);
      for (int c = 0; c < 3; ++c)
        std::memcpy(blob3_.ptr<float>() + std::size_t(c) * S * S, input_.ptr<float>(), sizeof(float) * S * S);
      blob_ = blob3_;
    }
  }

  /// One dummy inference at input_px: the model must run and give the layout.
  void check_model() {
    const int S = cfg_.input_px;
    input_ = cv::Mat::zeros(S, S, CV_32F);
    fill_blob();
    cv::Mat out;
    try {
      out = backend_.infer(blob_);
    } catch (const cv::Exception& e) {
      BEVSTRUCT_CHECK_IO(false, "YOLO model '" << cfg_.model_path << "' does not run on a [1, "
                                               << cfg_.input_channels << ", " << S << ", " << S
                                               << "] input (exported for another input size or channel count?): "
                                               << e.what());
    }
    std::vector<ObbBox> tmp;
    try {
      decode_obb_output(out, cfg_.num_classes, 0.5, 1, tmp);
    } catch (const IoError& e) {
      throw IoError("YOLO model '" + cfg_.model_path + "': " + e.what());
    }
    const int n = out.dims == 3 ? out.size[2] : out.size[1];
    const int want = obb_anchor_count(S);
    if (n != want) {
      const double s_model = 32.0 * std::sqrt(double(n) / 21.0);
      BEVSTRUCT_CHECK_IO(false, "YOLO model '" << cfg_.model_path << "' gives " << n << " boxes, expected " << want
                                               << " for input_px = " << S << ": it was exported for input_px ≈ "
                                               << std::lround(s_model) << " (set YoloObbConfig.input_px to match)");
    }
  }

  Config cfg_;
  Backend backend_;
  cv::Mat crop_, cropf_, input_, blob_, blob3_;
  std::vector<ObbBox> cand_, boxes_;
  YoloTiming timing_{};
};

using YoloObbDetectorCv = YoloObbDetector<OpenCvDnnBackend>;
static_assert(Detector<YoloObbDetectorCv>);

}  // namespace bevstruct
