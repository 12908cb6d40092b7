#pragma once
/// @file Ground truth from what the simulated sensor actually saw.
///
/// The rule (documented in gt.json of every simulated sequence):
///  1. Faces of kWall prisms that lie on the same line and face the same way
///     (normal angle equal after rounding to 1e-6 rad, offset within 1 mm)
///     form one *face line*: e.g. the two pieces of a wall split by a door, or a wall and the
///     collinear end of the wall it meets in a corner.
///  2. A return counts for a face when it is direct (not a glass phantom,
///     kRayReflected), hit the side of a wall prism (the face), and its
///     levelled sensor-frame point (the pose's roll and pitch removed, as the
///     pipeline levels a cloud before its z band) lies inside the flatten z
///     band [z_min_m, z_max_m] and within max_range_m. Returns that passed
///     through glass count.
///  3. Each face line is cut into bins of bin_m along its direction; a bin is
///     seen when ≥ min_hits_per_bin counted returns fall in it over the whole
///     trajectory. Runs of seen bins separated by ≤ max_gap_m are joined; a
///     run spans from its first to its last hit (noise-free hit positions);
///     runs shorter than min_length_m are dropped. Each run is one GtWall,
///     clipped to the union of the faces' extents.
///  4. A column (kColumn prism) is in the ground truth when ≥ min_column_hits
///     counted returns hit it (any side); its radius is the disc radius, or
///     the half side of a square column.
///  5. Glass walls follow the same rule with their pane returns
///     (kRayGlassReturn) and carry "glass": true; include_glass = false drops
///     them.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/io/kitti.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scene.hpp"

namespace bevstruct::sim {

/// Parameters of the visible-face rule (see the file comment).
struct VisibilityConfig {
  double z_min_m = -0.3;        ///< band bottom, sensor frame [m] (FlattenConfig default)
  double z_max_m = 1.2;         ///< band top, sensor frame [m] (FlattenConfig default)
  double max_range_m = 60.0;    ///< farther returns do not count [m]
  double bin_m = 0.05;          ///< bin along a face line [m]
  int min_hits_per_bin = 1;     ///< returns a bin needs to be seen
  double max_gap_m = 0.25;      ///< gaps up to this are closed [m]
  double min_length_m = 0.3;    ///< shorter visible pieces are dropped [m]
  int min_column_hits = 5;      ///< returns a column needs
  bool include_glass = true;    ///< glass panes are walls of the ground truth

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_finite(z_min_m, "VisibilityConfig.z_min_m");
    check_finite(z_max_m, "VisibilityConfig.z_max_m");
    BEVSTRUCT_CHECK(z_min_m < z_max_m, "VisibilityConfig: z_min_m must be < z_max_m");
    check_positive(max_range_m, "VisibilityConfig.max_range_m");
    check_positive(bin_m, "VisibilityConfig.bin_m");
    BEVSTRUCT_CHECK(min_hits_per_bin >= 1, "VisibilityConfig.min_hits_per_bin must be >= 1, got " << min_hits_per_bin);
    check_non_negative(max_gap_m, "VisibilityConfig.max_gap_m");
    check_non_negative(min_length_m, "VisibilityConfig.min_length_m");
    BEVSTRUCT_CHECK(min_column_hits >= 1, "VisibilityConfig.min_column_hits must be >= 1, got " << min_column_hits);
  }
};

/// Groups the wall faces of a scene into face lines (rule 1) and maps a point
/// to (line, position along it). Built once per scene.
class FaceLineIndex {
 public:
  /// One face line: the set {x : n·x = offset}, positions s = t·x, t = rot90(n).
  struct Line {
    Vec2d normal = Vec2d::Zero();  ///< outward unit normal of the faces
    double offset = 0;             ///< n·x on the line [m]
    double s_min = 0, s_max = 0;   ///< union of the faces' extents along t [m]
    bool glass = false;            ///< the faces are glass
    std::vector<std::pair<double, double>> extents;  ///< each face's [s0, s1]
    Vec2d direction() const { return Vec2d(-normal.y(), normal.x()); }
    Vec2d point(double s) const { return offset * normal + s * direction(); }
  };

  FaceLineIndex() = default;
  explicit FaceLineIndex(const Scene& scene) { build(scene); }

  /// Groups the faces of every kWall prism of `scene`.
  void build(const Scene& scene) {
    const auto& faces = scene.faces();
    const auto& prisms = scene.prisms();
    line_of_face_.assign(faces.size(), -1);
    lines_.clear();
    struct Key {
      long long angle_q;  // normal angle quantised to 1e-6 rad: rounding noise cannot interleave lines
      double offset;
      bool glass;
      std::uint32_t face;
    };
    std::vector<Key> keys;
    for (std::uint32_t i = 0; i < faces.size(); ++i) {
      const Prism& p = prisms[faces[i].prism];
      if (p.kind != PrimitiveKind::kWall) continue;
      double a = std::atan2(faces[i].normal.y(), faces[i].normal.x());
      if (a <= -kPi<double> + 1e-9) a = kPi<double>;
      keys.push_back({std::llround(a * 1e6), faces[i].offset, p.material == Material::kGlass, i});
    }
    std::sort(keys.begin(), keys.end(), [](const Key& x, const Key& y) {
      if (x.glass != y.glass) return x.glass < y.glass;
      if (x.angle_q != y.angle_q) return x.angle_q < y.angle_q;
      return x.offset < y.offset;
    });
    // Sweep: a face joins the current line when its angle and offset are close.
    for (std::size_t k = 0; k < keys.size(); ++k) {
      const Face& f = faces[keys[k].face];
      bool join = false;
      if (!lines_.empty() && k > 0) {
        const Line& L = lines_.back();
        join = keys[k].glass == L.glass && keys[k].angle_q == keys[k - 1].angle_q &&
               std::abs(keys[k].offset - L.offset) <= 1e-3;
      }
      if (!join) {
        Line L;
        L.normal = f.normal;
        L.offset = f.offset;
        L.glass = keys[k].glass;
        L.s_min = std::numeric_limits<double>::infinity();
        L.s_max = -std::numeric_limits<double>::infinity();
        lines_.push_back(L);
      }
      Line& L = lines_.back();
      const Vec2d t = L.direction();
      const double s0 = std::min(t.dot(f.a), t.dot(f.b)), s1 = std::max(t.dot(f.a), t.dot(f.b));
      L.extents.emplace_back(s0, s1);
      L.s_min = std::min(L.s_min, s0);
      L.s_max = std::max(L.s_max, s1);
      line_of_face_[keys[k].face] = int(lines_.size()) - 1;
    }
  }
  const std::vector<Line>& lines() const { return lines_; }  ///< the face lines
  /// Line of global face i (−1 when the face is not a wall face).
  int line_of_face(int i) const { return i >= 0 && i < int(line_of_face_.size()) ? line_of_face_[i] : -1; }

 private:
  std::vector<Line> lines_;
  std::vector<int> line_of_face_;
};

/// True when a return counts for the ground truth (rule 2): direct, from a
/// prism side, within range and inside the z band of the levelled sensor
/// frame. R_map_sensor: the pose's rotation (its yaw leaves z unchanged).
inline bool counts_for_ground_truth(const SimFrame& f, std::size_t point, const VisibilityConfig& cfg,
                                    const Eigen::Matrix3d& R_map_sensor) {
  const std::size_t k = std::size_t(f.point_pixel[point]);
  if (f.flags[k] & kRayReflected) return false;
  const Eigen::Vector3d p = R_map_sensor * f.points[point].head<3>().cast<double>();
  if (p.z() < cfg.z_min_m || p.z() > cfg.z_max_m) return false;
  return p.x() * p.x() + p.y() * p.y() <= cfg.max_range_m * cfg.max_range_m;
}

/// Accumulates counted returns over a trajectory and applies the rule.
class VisibilityAccumulator {
 public:
  VisibilityAccumulator(const Scene& scene, const VisibilityConfig& cfg = {}) : scene_(&scene), cfg_(cfg), lines_(scene) {
    cfg_.validate();
    bins_.resize(lines_.lines().size());
    bin_lo_.resize(bins_.size());
    bin_hi_.resize(bins_.size());
    for (std::size_t i = 0; i < bins_.size(); ++i) {
      const auto& L = lines_.lines()[i];
      const std::size_t nb = std::size_t(std::ceil((L.s_max - L.s_min) / cfg_.bin_m)) + 1;
      bins_[i].assign(nb, 0);
      bin_lo_[i].assign(nb, std::numeric_limits<float>::infinity());
      bin_hi_[i].assign(nb, -std::numeric_limits<float>::infinity());
    }
    column_hits_.assign(scene.prisms().size(), 0);
  }

  /// Adds the counted returns of one frame taken at T_map_sensor.
  void add(const SimFrame& f, const Eigen::Matrix4d& T_map_sensor) {
    const Eigen::Matrix3d R = T_map_sensor.block<3, 3>(0, 0);
    const Eigen::Vector3d t = T_map_sensor.block<3, 1>(0, 3);
    for (std::size_t i = 0; i < f.points.size(); ++i) {
      if (!counts_for_ground_truth(f, i, cfg_, R)) continue;
      const std::size_t k = std::size_t(f.point_pixel[i]);
      const int prism = f.prism[k];
      if (prism < 0) continue;
      const Prism& pr = scene_->prisms()[prism];
      if (pr.kind == PrimitiveKind::kColumn) {
        ++column_hits_[prism];
        continue;
      }
      const int line = lines_.line_of_face(f.face[k]);
      if (line < 0) continue;
      const auto& L = lines_.lines()[line];
      // The noise-free hit places the return on the face (range noise would
      // push corner hits past the corner along grazing rays).
      const Eigen::Vector3d pm = R * f.points_true[i].cast<double>() + t;
      const double s = L.direction().dot(Vec2d(pm.x(), pm.y()));
      const long b = std::lround(std::floor((s - L.s_min) / cfg_.bin_m));
      if (b < 0 || b >= long(bins_[line].size())) continue;
      ++bins_[line][std::size_t(b)];
      bin_lo_[line][std::size_t(b)] = std::min(bin_lo_[line][std::size_t(b)], float(s));
      bin_hi_[line][std::size_t(b)] = std::max(bin_hi_[line][std::size_t(b)], float(s));
    }
  }

  /// The ground truth so far (rules 3–5).
  GroundTruth result() const {
    GroundTruth gt;
    const int gap_bins = int(std::floor(cfg_.max_gap_m / cfg_.bin_m + 1e-9));
    for (std::size_t li = 0; li < bins_.size(); ++li) {
      const auto& L = lines_.lines()[li];
      if (L.glass && !cfg_.include_glass) continue;
      const auto& b = bins_[li];
      const int n = int(b.size());
      auto seen = [&](int k) { return b[std::size_t(k)] >= std::uint32_t(cfg_.min_hits_per_bin); };
      int i = 0;
      while (i < n) {
        if (!seen(i)) {
          ++i;
          continue;
        }
        int last = i;  // the run is [i, last]; it absorbs gaps of ≤ gap_bins unseen bins
        for (int k = i + 1; k < n && k - last - 1 <= gap_bins; ++k)
          if (seen(k)) last = k;
        emit(L, bin_lo_[li][std::size_t(i)], bin_hi_[li][std::size_t(last)], gt);
        i = last + 1;
      }
    }
    for (std::size_t p = 0; p < column_hits_.size(); ++p) {
      if (column_hits_[p] < std::uint32_t(cfg_.min_column_hits)) continue;
      const Prism& pr = scene_->prisms()[p];
      double r = pr.radius_m;
      if (!pr.round) {  // half side = distance centre → nearest face
        r = std::numeric_limits<double>::infinity();
        for (std::uint32_t k = 0; k < pr.face_count; ++k) {
          const Face& f = scene_->faces()[pr.face_begin + k];
          r = std::min(r, f.offset - f.normal.dot(pr.center));
        }
      }
      gt.columns.push_back({pr.center, r});
    }
    return gt;
  }

  const FaceLineIndex& face_lines() const { return lines_; }  ///< the face lines
  const VisibilityConfig& config() const { return cfg_; }     ///< the rule's parameters

 private:
  // Clips [s0, s1] to the faces' extents and emits each covered piece.
  void emit(const FaceLineIndex::Line& L, double s0, double s1, GroundTruth& gt) const {
    auto ext = L.extents;
    std::sort(ext.begin(), ext.end());
    std::vector<std::pair<double, double>> merged;  // union of extents (touching faces merge)
    for (const auto& e : ext) {
      if (!merged.empty() && e.first <= merged.back().second + 1e-6)
        merged.back().second = std::max(merged.back().second, e.second);
      else
        merged.push_back(e);
    }
    for (const auto& m : merged) {
      const double a = std::max(s0, m.first), b = std::min(s1, m.second);
      if (b - a < cfg_.min_length_m) continue;
      GtWall w;
      w.segment = Segment2d(L.point(a), L.point(b));
      w.normal = L.normal;
      w.glass = L.glass;
      gt.walls.push_back(w);
    }
  }

  const Scene* scene_;
  VisibilityConfig cfg_;
  FaceLineIndex lines_;
  std::vector<std::vector<std::uint32_t>> bins_;
  std::vector<std::vector<float>> bin_lo_, bin_hi_;  // extreme hit positions per bin
  std::vector<std::uint32_t> column_hits_;
};

}  // namespace bevstruct::sim
