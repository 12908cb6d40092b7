#pragma once
/// @file Room and door scores, as RoomFormer and HEAT report them.
///
/// Rooms: a predicted room matches a true room when their IoU is at least
/// `iou_threshold` (0.5), one to one, the highest IoU first. Precision =
/// matched / predicted, recall = matched / true, and the mean IoU is over
/// the matched pairs. IoU is measured on a raster of `cell_m` cells (a cell
/// is in a polygon when its centre is; where the polygons of one set
/// overlap, the later one owns the cell). A predicted room whose area lies mostly
/// (> ½) in the `ignore` polygons (true rooms the sensor never entered) is
/// neither right nor wrong: it is left out of both counts.
/// Doors: a predicted door matches a true door whose midpoint lies within
/// `door_tolerance_m`, one to one, the nearest first.

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <tuple>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Parameters of the room and door scores.
struct RoomEvalConfig {
  double iou_threshold = 0.5;      ///< a room matches at this IoU or more, (0, 1]
  double cell_m = 0.05;            ///< raster cell for the IoU [m]
  double door_tolerance_m = 0.3;   ///< a door matches within this midpoint distance [m]
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(iou_threshold) && iou_threshold > 0 && iou_threshold <= 1,
                    "RoomEvalConfig.iou_threshold must be in (0, 1], got " << iou_threshold);
    BEVSTRUCT_CHECK(std::isfinite(cell_m) && cell_m >= 0.005 && cell_m <= 1,
                    "RoomEvalConfig.cell_m must be in [0.005, 1] m, got " << cell_m);
    check_non_negative(door_tolerance_m, "RoomEvalConfig.door_tolerance_m");
  }
};

/// Counts and rates of one kind.
struct MatchScore {
  int predicted = 0;    ///< predictions counted (ignored ones left out)
  int truth = 0;        ///< true elements
  int matched = 0;      ///< one-to-one matches
  double precision = 0, recall = 0, f1 = 0;
  void finish() {
    precision = predicted ? double(matched) / predicted : (truth ? 0.0 : 1.0);
    recall = truth ? double(matched) / truth : 1.0;
    f1 = precision + recall > 0 ? 2 * precision * recall / (precision + recall) : 0.0;
  }
};

/// The room and door scores of one map.
struct RoomEvaluation {
  MatchScore rooms;
  double mean_iou = std::numeric_limits<double>::quiet_NaN();  ///< over matched rooms; NaN = none matched
  std::vector<std::tuple<int, int, double>> room_matches;     ///< (predicted index, true index, IoU)
  std::vector<int> ignored;                                   ///< predicted rooms left out (indices)
  MatchScore doors;
};

/// The room and door evaluation: `{Config, run(...) → RoomEvaluation}`.
class RoomEvaluator {
 public:
  using Config = RoomEvalConfig;
  RoomEvaluator() = default;
  explicit RoomEvaluator(const RoomEvalConfig& cfg) : cfg_((cfg.validate(), cfg)) {}
  const RoomEvalConfig& config() const { return cfg_; }

  /// Scores predicted rooms (polygons [m]) and doors (midpoints [m]) against the truth.
  RoomEvaluation run(const std::vector<std::vector<Vec2d>>& pred, const std::vector<std::vector<Vec2d>>& truth,
                     std::span<const Vec2d> pred_doors = {}, std::span<const Vec2d> true_doors = {},
                     const std::vector<std::vector<Vec2d>>& ignore = {}) const {
    RoomEvaluation ev;
    for (const auto* set : {&pred, &truth, &ignore})
      for (const auto& poly : *set) {
        BEVSTRUCT_CHECK(poly.size() >= 3, "RoomEvaluator: a polygon needs at least 3 vertices, got " << poly.size());
        for (const Vec2d& p : poly) BEVSTRUCT_CHECK(p.allFinite(), "RoomEvaluator: a polygon vertex is not finite");
      }
    for (const auto* set : {&pred_doors, &true_doors})
      for (const Vec2d& p : *set) BEVSTRUCT_CHECK(p.allFinite(), "RoomEvaluator: a door midpoint is not finite");
    score_rooms(pred, truth, ignore, ev);
    score_doors(pred_doors, true_doors, ev.doors);
    return ev;
  }

 private:
  void score_rooms(const std::vector<std::vector<Vec2d>>& pred, const std::vector<std::vector<Vec2d>>& truth,
                   const std::vector<std::vector<Vec2d>>& ignore, RoomEvaluation& ev) const {
    const int np = int(pred.size()), nt = int(truth.size());
    ev.rooms.truth = nt;
    if (np == 0 || (nt == 0 && ignore.empty())) {
      ev.rooms.predicted = np;
      ev.rooms.finish();
      return;
    }
    Vec2d lo = Vec2d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (const auto* set : {&pred, &truth, &ignore})
      for (const auto& poly : *set)
        for (const Vec2d& p : poly) {
          lo = lo.cwiseMin(p);
          hi = hi.cwiseMax(p);
        }
    const double c = cfg_.cell_m;
    const double w = std::ceil((hi.x() - lo.x()) / c) + 2, h = std::ceil((hi.y() - lo.y()) / c) + 2;
    BEVSTRUCT_CHECK(w * h <= 4.0e8, "RoomEvaluator: the polygons span " << (hi - lo).transpose()
                                                                       << " m, too large for cell_m = " << c);
    // A cell belongs to a polygon when its centre lies inside (cv::pointPolygonTest over the
    // polygon's box): unbiased, where cv::fillPoly would also take every cell the edge touches.
    auto fill = [&](const std::vector<std::vector<Vec2d>>& polys) {
      cv::Mat img = cv::Mat::zeros(int(h), int(w), CV_32S);
      for (std::size_t i = 0; i < polys.size(); ++i) {
        std::vector<cv::Point2f> pts;
        Vec2d a = Vec2d::Constant(std::numeric_limits<double>::infinity()), b = -a;
        for (const Vec2d& p : polys[i]) {
          const Vec2d q = (p - lo) / c;
          pts.emplace_back(float(q.x()), float(q.y()));
          a = a.cwiseMin(q);
          b = b.cwiseMax(q);
        }
        const int u0 = std::max(0, int(std::floor(a.x()))), u1 = std::min(img.cols - 1, int(std::ceil(b.x())));
        const int v0 = std::max(0, int(std::floor(a.y()))), v1 = std::min(img.rows - 1, int(std::ceil(b.y())));
        for (int v = v0; v <= v1; ++v) {
          int* row = img.ptr<int>(v);
          for (int u = u0; u <= u1; ++u)
            if (cv::pointPolygonTest(pts, cv::Point2f(float(u + 0.5), float(v + 0.5)), false) > 0) row[u] = int(i + 1);
        }
      }
      return img;
    };
    const cv::Mat P = fill(pred), T = fill(truth);
    const cv::Mat I = ignore.empty() ? cv::Mat() : fill(ignore);
    std::vector<long long> joint(std::size_t(np + 1) * std::size_t(nt + 1), 0), in_ignore(std::size_t(np + 1), 0);
    for (int v = 0; v < P.rows; ++v) {
      const int* a = P.ptr<int>(v);
      const int* b = T.ptr<int>(v);
      const int* g = I.empty() ? nullptr : I.ptr<int>(v);
      for (int u = 0; u < P.cols; ++u) {
        ++joint[std::size_t(a[u]) * std::size_t(nt + 1) + std::size_t(b[u])];
        if (g && g[u] && a[u]) ++in_ignore[std::size_t(a[u])];
      }
    }
    std::vector<long long> area_p(std::size_t(np + 1), 0), area_t(std::size_t(nt + 1), 0);
    for (int i = 0; i <= np; ++i)
      for (int j = 0; j <= nt; ++j) {
        const long long n = joint[std::size_t(i) * std::size_t(nt + 1) + std::size_t(j)];
        area_p[std::size_t(i)] += n;
        area_t[std::size_t(j)] += n;
      }
    std::vector<char> skip(std::size_t(np + 1), 0);
    for (int i = 1; i <= np; ++i)
      if (area_p[std::size_t(i)] > 0 && 2 * in_ignore[std::size_t(i)] > area_p[std::size_t(i)]) {
        skip[std::size_t(i)] = 1;
        ev.ignored.push_back(i - 1);
      }
    ev.rooms.predicted = np - int(ev.ignored.size());
    std::vector<std::tuple<double, int, int>> pairs;
    for (int i = 1; i <= np; ++i) {
      if (skip[std::size_t(i)]) continue;
      for (int j = 1; j <= nt; ++j) {
        const long long inter = joint[std::size_t(i) * std::size_t(nt + 1) + std::size_t(j)];
        if (inter == 0) continue;
        const double iou = double(inter) / double(area_p[std::size_t(i)] + area_t[std::size_t(j)] - inter);
        if (iou >= cfg_.iou_threshold) pairs.emplace_back(iou, i, j);
      }
    }
    std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return std::get<0>(a) > std::get<0>(b); });
    std::vector<char> used_p(std::size_t(np + 1), 0), used_t(std::size_t(nt + 1), 0);
    double sum = 0;
    for (const auto& [iou, i, j] : pairs) {
      if (used_p[std::size_t(i)] || used_t[std::size_t(j)]) continue;
      used_p[std::size_t(i)] = used_t[std::size_t(j)] = 1;
      ev.room_matches.emplace_back(i - 1, j - 1, iou);
      sum += iou;
    }
    ev.rooms.matched = int(ev.room_matches.size());
    if (ev.rooms.matched) ev.mean_iou = sum / ev.rooms.matched;
    ev.rooms.finish();
  }

  void score_doors(std::span<const Vec2d> pred, std::span<const Vec2d> truth, MatchScore& s) const {
    s.predicted = int(pred.size());
    s.truth = int(truth.size());
    std::vector<std::tuple<double, int, int>> pairs;
    for (int i = 0; i < s.predicted; ++i)
      for (int j = 0; j < s.truth; ++j) {
        const double d = (pred[std::size_t(i)] - truth[std::size_t(j)]).norm();
        if (d <= cfg_.door_tolerance_m) pairs.emplace_back(d, i, j);
      }
    std::sort(pairs.begin(), pairs.end());
    std::vector<char> up(pred.size(), 0), ut(truth.size(), 0);
    for (const auto& [d, i, j] : pairs) {
      if (up[std::size_t(i)] || ut[std::size_t(j)]) continue;
      up[std::size_t(i)] = ut[std::size_t(j)] = 1;
      ++s.matched;
    }
    s.finish();
  }

  RoomEvalConfig cfg_{};
};

}  // namespace bevstruct
