#pragma once
/// @file Refinement of a finished map's walls against accumulated points (map
/// frame): an orthogonal (total least squares) refit of each wall's line to
/// the points along it, then its extent trimmed to the stretches the points
/// support, split where an unsupported gap is longer than a door.
///
/// The map's walls come from BEV images (2 cm pixels, dilated) through the
/// Kalman filter and the Manhattan snap, so a wall can sit a few cm off the
/// points it was made from, and merging and corner closing bridge door
/// openings and corridor crossings. Against the points themselves:
///  1. **Gather**: the points within fit_band_m of the wall's line whose
///     projection lies on the wall or within extend_m past an end (a grid
///     index of cell_m cells; WallRefiner::run_bruteforce scans every point, the
///     oracle of the tests).
///  2. **Refit** (with at least min_points of them): the line through their
///     centroid along the principal axis of their scatter (orthogonal fit);
///     then once more with only the points within support_band_m of that
///     line (clutter beside the wall drops out). The refit is rejected, and
///     the wall's own line kept, when it would move either end of the wall by
///     more than max_shift_m (a fit pulled onto another surface).
///  3. **Support**: bins of bin_m along the wall's extent (its ends projected
///     onto the line); a bin is supported when it holds a point within
///     support_band_m of the line (with scan ids and min_scans > 1: points
///     of at least min_scans distinct scans, so a person or a door passing
///     once does not hold a stretch of wall up). The wall becomes its supported runs,
///     runs closer than max_gap_m joined; runs shorter than min_length_m are
///     dropped. A wall with fewer than min_points gathered points is kept as
///     it is (no evidence either way); one with the points but no supported
///     run is dropped.
/// Deterministic: the output follows the input order, pieces of one wall
/// from its p1 towards its p2.
/// Cost: O(points · log points) for the index, then per wall the points in
/// the cells around it.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include <Eigen/Eigenvalues>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// Parameters of WallRefiner.
struct WallRefineConfig {
  double fit_band_m = 0.10;      ///< points this close to a wall's line are gathered [m], > 0
  double extend_m = 0.20;        ///< ... up to this far past its ends [m], ≥ 0
  int min_points = 20;           ///< fewer gathered points: the wall is kept as it is, ≥ 2
  double max_shift_m = 0.10;     ///< a refit moving an end further is rejected [m], ≥ 0
  double support_band_m = 0.05;  ///< a point this close to the line supports its bin [m], > 0
  double bin_m = 0.05;           ///< support bin along the wall [m], > 0
  double max_gap_m = 0.50;       ///< unsupported stretches up to this long are bridged [m], ≥ 0
  double min_length_m = 0.30;    ///< shorter pieces are dropped [m], ≥ 0
  double cell_m = 0.50;          ///< cell of the point index [m], > 0
  int min_scans = 1;             ///< distinct scans a support bin needs (needs scan ids; 1 = any point), in [1, 64]
  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(fit_band_m, "WallRefineConfig.fit_band_m");
    check_non_negative(extend_m, "WallRefineConfig.extend_m");
    BEVSTRUCT_CHECK(min_points >= 2, "WallRefineConfig.min_points must be >= 2, got " << min_points);
    check_non_negative(max_shift_m, "WallRefineConfig.max_shift_m");
    check_positive(support_band_m, "WallRefineConfig.support_band_m");
    check_positive(bin_m, "WallRefineConfig.bin_m");
    check_non_negative(max_gap_m, "WallRefineConfig.max_gap_m");
    check_non_negative(min_length_m, "WallRefineConfig.min_length_m");
    check_positive(cell_m, "WallRefineConfig.cell_m");
    BEVSTRUCT_CHECK(min_scans >= 1 && min_scans <= 64, "WallRefineConfig.min_scans must be in [1, 64], got " << min_scans);
  }
};

/// One output wall: a piece of input wall `source`.
struct RefinedWall {
  Segment2d segment;
  int source = -1;       ///< index of the input wall it comes from
  int points = 0;        ///< points gathered for that input wall (0: none, kept as it was)
  bool refit = false;    ///< the line was refitted (false: too few points, or the refit was rejected)
};

/// Refines walls against a point set (see the file comment). Reuses its
/// buffers between calls; one refiner per thread.
class WallRefiner {
 public:
  explicit WallRefiner(const WallRefineConfig& cfg = {}) : cfg_(cfg) { cfg_.validate(); }
  const WallRefineConfig& config() const { return cfg_; }

  /// Indexes the points (map frame), with the scan each came from when
  /// `scan_ids` is given (same length; needed for min_scans > 1). Throws on a
  /// non-finite point or a length mismatch.
  void set_points(std::span<const Vec2d> points, std::span<const int> scan_ids = {}) {
    BEVSTRUCT_CHECK(scan_ids.empty() || scan_ids.size() == points.size(),
                    "WallRefiner: " << scan_ids.size() << " scan ids for " << points.size() << " points");
    BEVSTRUCT_CHECK(cfg_.min_scans == 1 || !scan_ids.empty() || points.empty(),
                    "WallRefiner: min_scans " << cfg_.min_scans << " needs the points' scan ids");
    const double inv = 1.0 / cfg_.cell_m;
    keyed_.clear();
    keyed_.reserve(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) {
      const Vec2d& p = points[i];
      BEVSTRUCT_CHECK(std::isfinite(p.x()) && std::isfinite(p.y()), "WallRefiner: point " << i << " is not finite");
      BEVSTRUCT_CHECK(std::abs(p.x()) * inv < 1e9 && std::abs(p.y()) * inv < 1e9,
                      "WallRefiner: point " << i << " is beyond 1e9 index cells (" << cfg_.cell_m << " m) of the origin");
      keyed_.push_back({key(cell(p.x(), inv), cell(p.y(), inv)), p, scan_ids.empty() ? 0 : scan_ids[i]});
    }
    std::sort(keyed_.begin(), keyed_.end(), [](const Keyed& a, const Keyed& b) {
      if (a.key != b.key) return a.key < b.key;
      if (a.p.x() != b.p.x()) return a.p.x() < b.p.x();
      return a.p.y() != b.p.y() ? a.p.y() < b.p.y() : a.scan < b.scan;
    });
  }
  std::size_t num_points() const { return keyed_.size(); }

  /// Refines `walls` against the indexed points.
  std::vector<RefinedWall> run(std::span<const Segment2d> walls) {
    std::vector<RefinedWall> out;
    for (int i = 0; i < int(walls.size()); ++i) {
      check_wall(walls[i], i);
      gather_indexed(walls[i]);
      refine_one(walls[i], i, out);
    }
    return out;
  }
  /// The same, gathering by scanning every point (the oracle of the index).
  std::vector<RefinedWall> run_bruteforce(std::span<const Segment2d> walls) {
    std::vector<RefinedWall> out;
    for (int i = 0; i < int(walls.size()); ++i) {
      check_wall(walls[i], i);
      gathered_.clear();
      gathered_scan_.clear();
      const Frame f = frame_of(walls[i]);
      if (f.ok)
        for (const auto& k : keyed_)
          if (in_band(f, k.p)) push(k);
      refine_one(walls[i], i, out);
    }
    return out;
  }

 private:
  struct Keyed {
    std::int64_t key;
    Vec2d p;
    int scan;
  };
  void push(const Keyed& k) {
    gathered_.push_back(k.p);
    gathered_scan_.push_back(k.scan);
  }
  struct Frame {  // a wall's line frame: origin p1, unit t along, n across, length L
    Vec2d o, t, n;
    double L = 0;
    bool ok = false;
  };
  static std::int64_t cell(double v, double inv) {
    return clamp_cell(std::int64_t(std::clamp(std::floor(v * inv), -4e9, 4e9)));
  }
  static void check_wall(const Segment2d& w, int i) {
    BEVSTRUCT_CHECK(w.p1.allFinite() && w.p2.allFinite(), "WallRefiner: wall " << i << " has a non-finite end");
  }
  /// Orders by cx, then cy; |cx|, |cy| < 2^31 (set_points checks the points, gather clamps).
  static std::int64_t key(std::int64_t cx, std::int64_t cy) { return cx * (std::int64_t(1) << 32) + (cy + kHalf); }
  static constexpr std::int64_t kHalf = std::int64_t(1) << 31;
  static std::int64_t clamp_cell(std::int64_t c) { return std::clamp<std::int64_t>(c, -kHalf + 1, kHalf - 1); }
  static Frame frame_of(const Segment2d& s) {
    Frame f;
    const Vec2d d = s.p2 - s.p1;
    f.L = d.norm();
    if (!(f.L > 0) || !std::isfinite(f.L)) return f;
    f.o = s.p1;
    f.t = d / f.L;
    f.n = Vec2d(-f.t.y(), f.t.x());
    f.ok = true;
    return f;
  }
  bool in_band(const Frame& f, const Vec2d& p) const {
    const Vec2d r = p - f.o;
    const double s = r.dot(f.t), d = r.dot(f.n);
    return std::abs(d) <= cfg_.fit_band_m && s >= -cfg_.extend_m && s <= f.L + cfg_.extend_m;
  }
  void gather_indexed(const Segment2d& w) {
    gathered_.clear();
    gathered_scan_.clear();
    const Frame f = frame_of(w);
    if (!f.ok || keyed_.empty()) return;
    const double inv = 1.0 / cfg_.cell_m, m = cfg_.fit_band_m + cfg_.extend_m;
    const std::int64_t x0 = cell(std::min(w.p1.x(), w.p2.x()) - m, inv), x1 = cell(std::max(w.p1.x(), w.p2.x()) + m, inv);
    const std::int64_t y0 = cell(std::min(w.p1.y(), w.p2.y()) - m, inv), y1 = cell(std::max(w.p1.y(), w.p2.y()) + m, inv);
    if (std::uint64_t(x1 - x0) >= keyed_.size()) {  // more columns than points (a huge wall): scan them all
      for (const auto& k : keyed_)
        if (in_band(f, k.p)) push(k);
      return;
    }
    // Keys sort by cx, then cy: one binary search per column of cells.
    for (std::int64_t cx = x0; cx <= x1; ++cx) {
      auto it = std::lower_bound(keyed_.begin(), keyed_.end(), key(cx, y0),
                                 [](const Keyed& k, std::int64_t v) { return k.key < v; });
      const std::int64_t hi = key(cx, y1);
      for (; it != keyed_.end() && it->key <= hi; ++it)
        if (in_band(f, it->p)) push(*it);
    }
  }
  /// Orthogonal fit of pts (≥ 2): centroid c and unit direction u.
  static bool tls_fit(const std::vector<Vec2d>& pts, Vec2d& c, Vec2d& u) {
    if (pts.size() < 2) return false;
    c.setZero();
    for (const auto& p : pts) c += p;
    c /= double(pts.size());
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    for (const auto& p : pts) {
      const Vec2d q = p - c;
      S += q * q.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(S);
    if (es.info() != Eigen::Success) return false;
    u = es.eigenvectors().col(1);  // eigenvalues ascending: the larger spread is along the line
    return u.allFinite() && u.norm() > 0.5;
  }
  void refine_one(const Segment2d& w, int index, std::vector<RefinedWall>& out) {
    Frame f = frame_of(w);
    RefinedWall keep{w, index, int(gathered_.size()), false};
    if (!f.ok || int(gathered_.size()) < cfg_.min_points) {
      out.push_back(keep);
      return;
    }
    // Refit: all gathered points, then those within the support band of the first fit.
    Vec2d c, u;
    Vec2d o = f.o, t = f.t;
    bool refit = false;
    if (tls_fit(gathered_, c, u)) {
      const Vec2d n1(-u.y(), u.x());
      inner_.clear();
      for (const auto& p : gathered_)
        if (std::abs((p - c).dot(n1)) <= cfg_.support_band_m) inner_.push_back(p);
      if (int(inner_.size()) >= cfg_.min_points) tls_fit(inner_, c, u);
      if (u.dot(f.t) < 0) u = -u;
      const Vec2d n2(-u.y(), u.x());
      const double s1 = std::abs((w.p1 - c).dot(n2)), s2 = std::abs((w.p2 - c).dot(n2));
      if (s1 <= cfg_.max_shift_m && s2 <= cfg_.max_shift_m) {
        o = c + u * (w.p1 - c).dot(u);  // the wall's ends projected onto the new line
        t = u;
        refit = true;
      }
    }
    const Vec2d n(-t.y(), t.x());
    const Vec2d e2 = refit ? Vec2d(c + u * (w.p2 - c).dot(u)) : w.p2;
    const double L = (e2 - o).dot(t);
    if (!(L > 0)) {
      out.push_back(keep);
      return;
    }
    const int nb = std::max(1, int(std::ceil(L / cfg_.bin_m)));
    const int need = cfg_.min_scans;
    bins_.assign(std::size_t(nb), 0);  // distinct scans seen per bin, up to `need`
    if (need > 1) bin_scans_.assign(std::size_t(nb) * std::size_t(need), 0);
    for (std::size_t i = 0; i < gathered_.size(); ++i) {
      const Vec2d r = gathered_[i] - o;
      const double s = r.dot(t);
      if (std::abs(r.dot(n)) > cfg_.support_band_m || s < 0 || s > L) continue;
      const std::size_t b = std::size_t(std::min(nb - 1, int(s / cfg_.bin_m)));
      if (bins_[b] >= need) continue;
      if (need > 1) {
        int* ids = &bin_scans_[b * std::size_t(need)];
        if (std::find(ids, ids + bins_[b], gathered_scan_[i]) != ids + bins_[b]) continue;
        ids[bins_[b]] = gathered_scan_[i];
      }
      ++bins_[b];
    }
    for (auto& b : bins_) b = b >= need ? 1 : 0;
    // Supported runs, gaps up to max_gap_m bridged.
    int start = -1, last = -1;
    const auto emit = [&](int a, int b) {
      const double s0 = a * cfg_.bin_m, s1 = std::min(L, (b + 1) * cfg_.bin_m);
      if (s1 - s0 < cfg_.min_length_m) return;
      out.push_back({Segment2d(o + t * s0, o + t * s1), index, int(gathered_.size()), refit});
    };
    for (int k = 0; k < nb; ++k) {
      if (!bins_[std::size_t(k)]) continue;
      if (start < 0) {
        start = last = k;
      } else if ((k - last - 1) * cfg_.bin_m > cfg_.max_gap_m + 1e-12) {
        emit(start, last);
        start = last = k;
      } else {
        last = k;
      }
    }
    if (start >= 0) emit(start, last);
  }

  WallRefineConfig cfg_;
  std::vector<Keyed> keyed_;
  std::vector<Vec2d> gathered_, inner_;
  std::vector<int> gathered_scan_, bin_scans_;
  std::vector<int> bins_;
};

/// One-shot form: refines `walls` against `points`.
inline std::vector<RefinedWall> refine_walls(std::span<const Segment2d> walls, std::span<const Vec2d> points,
                                             const WallRefineConfig& cfg = {}, std::span<const int> scan_ids = {}) {
  WallRefiner r(cfg);
  r.set_points(points, scan_ids);
  return r.run(walls);
}

}  // namespace bevstruct
