#pragma once
/// @file The paper's map metrics: length-weighted wall recall, precision and
/// F1, the perpendicular-distance and angular errors, and column precision and
/// recall.
///
/// ## Matching rules (one tolerance = Evaluator::Config)
/// A point q on one wall is *covered* by another segment s when
///   (1) the undirected angle between the two lines is ≤ angle_tol_rad,
///   (2) the projection of q on the line of s falls inside s (0 ≤ u ≤ |s|), and
///   (3) the perpendicular distance from q to the line of s is ≤ distance_tol_m.
/// Rule (2) means a segment gets no credit beyond its own ends.
///
/// Both sides are *sampled*, not matched as whole segments: every wall of
/// length L is cut into n = ⌈L/sample_step_m⌉ equal pieces of length h = L/n,
/// and the piece's centre stands for the piece.
///  - **Recall** = Σ h over GT pieces covered by some prediction / Σ GT length.
///    Two predictions over the same stretch of a GT wall cover it once.
///  - **Precision** = Σ h over prediction pieces that are covered by a GT wall
///    *and* claim a GT piece not yet claimed by another prediction / Σ
///    predicted length. Predictions are visited longest first (ties: index);
///    a piece of prediction p matched at position u of GT wall g claims g's
///    piece ⌊u/h_g⌋. A piece whose GT piece belongs to another prediction is a
///    *duplicate* and counts as a false positive, so a wall detected twice
///    scores precision 1/2. Among several GT walls that cover a piece, the
///    one with the smallest perpendicular distance and a free piece wins.
///    A prediction that runs past the end of its wall is credited only for
///    the part that lies over the wall.
///  - **F1** = 2PR/(P + R) (0 when P + R = 0).
///  - **Empty sets:** 0/0 := 1, so an empty prediction has P = 1, R = 0,
///    F1 = 0; an empty ground truth has R = 1, P = 0 (if anything was
///    predicted), F1 = 0; both empty give P = R = F1 = 1.
///  - **Errors** (NaN when nothing matched): for every (prediction p, GT g)
///    pair with matched length ℓ_pg > 0, the distance error is the
///    perpendicular distance from the midpoint of p's matched part (the
///    centroid of its matched pieces) to the line of g, and the angle error is
///    the undirected angle between the lines; both are averaged with weights
///    ℓ_pg.
///  - **Columns:** one-to-one, greedy by increasing centre distance, gated at
///    column_distance_tol_m. P = matched / predicted, R = matched / GT (0/0 := 1).
///    The centre error is the mean centre distance of the matches; the radius
///    error the mean |r_pred − r_gt|.
///
///  - **Thick walls** (shared CONTRACTS.md): a wall with a thickness t > 0
///    stands for its two faces, the lines at ±t/2 from its centre line with
///    the centre line's extent, and is credited on either face. Its pieces
///    are sampled along the centre line (its length counts once). A piece of
///    wall A is covered by wall B when, for one face point of the piece (the
///    piece's centre offset by ±t_A/2 along A's normal; the centre itself for
///    a plain wall), rules (1)-(3) hold against one face of B (distance
///    ||perp| − t_B/2| to B's centre line). In precision each face point of
///    a prediction's piece claims its own GT piece: the piece is matched when
///    one face won a claim, a duplicate when a face was covered but won none.
///    The distance error is measured from the matched face. Without
///    thicknesses (NaN or 0) every rule above reduces to the plain one.
///
/// The sampling error of a covered length is at most one piece (≤ step) per
/// end of every covered interval.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/eval/detail/static_segment_grid.hpp"
#include "bevstruct/eval/structure.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// One (prediction, GT wall) pair that shares matched length.
template <class T>
struct WallMatch {
  int pred = -1;               ///< index into the predicted walls
  int gt = -1;                 ///< index into the GT walls
  T matched_length_m = T(0);   ///< length of the prediction credited to this GT wall [m]
  T distance_m = T(0);         ///< |perpendicular distance| of the matched part's midpoint to the GT line [m]
  T angle_rad = T(0);          ///< undirected angle between the two lines [rad], [0, π/2]
};

/// A run of consecutive pieces of one wall with the same outcome.
template <class T>
struct CoverageInterval {
  int wall = -1;   ///< index of the wall (GT or prediction, per the list it is in)
  T s0_m = T(0);   ///< start, as arc length from the wall's p1 [m]
  T s1_m = T(0);   ///< end, as arc length from p1 [m], s0_m < s1_m
};

/// Wall scores of one evaluation.
template <class T>
struct WallScores {
  T recall = T(0);     ///< covered GT length / GT length, [0, 1]
  T precision = T(0);  ///< matched predicted length / predicted length, [0, 1]
  T f1 = T(0);         ///< 2PR / (P + R)
  T distance_error_m = std::numeric_limits<T>::quiet_NaN();  ///< length-weighted midpoint distance [m]
  T angle_error_rad = std::numeric_limits<T>::quiet_NaN();   ///< length-weighted angle [rad]
  T gt_length_m = T(0);              ///< total GT wall length [m]
  T pred_length_m = T(0);            ///< total predicted wall length [m]
  T covered_gt_length_m = T(0);      ///< GT length covered by some prediction [m]
  T matched_pred_length_m = T(0);    ///< predicted length credited to GT [m]
  T duplicate_pred_length_m = T(0);  ///< predicted length over GT already credited to another prediction [m]
  int n_gt = 0;    ///< number of GT walls
  int n_pred = 0;  ///< number of predicted walls
};

/// One matched column pair.
template <class T>
struct ColumnMatch {
  int pred = -1;         ///< index into the predicted columns
  int gt = -1;           ///< index into the GT columns
  T distance_m = T(0);   ///< centre distance [m]
};

/// Column scores of one evaluation.
template <class T>
struct ColumnScores {
  T precision = T(0);  ///< matched / predicted, [0, 1]
  T recall = T(0);     ///< matched / GT, [0, 1]
  T f1 = T(0);         ///< 2PR / (P + R)
  T center_error_m = std::numeric_limits<T>::quiet_NaN();  ///< mean centre distance of the matches [m]
  T radius_error_m = std::numeric_limits<T>::quiet_NaN();  ///< mean |Δradius| of the matches [m]
  int n_gt = 0;       ///< number of GT columns
  int n_pred = 0;     ///< number of predicted columns
  int n_matched = 0;  ///< number of one-to-one matches
};

/// Everything one evaluation produces: the scores, and the per-wall detail
/// that pictures need (matched, unmatched and missed parts).
template <class T>
struct EvalResult {
  WallScores<T> walls;
  ColumnScores<T> columns;
  std::vector<WallMatch<T>> wall_matches;            ///< sorted by (pred, gt)
  std::vector<ColumnMatch<T>> column_matches;        ///< sorted by distance
  std::vector<T> gt_covered_m;                       ///< covered length per GT wall [m]
  std::vector<T> pred_matched_m;                     ///< credited length per prediction [m]
  std::vector<CoverageInterval<T>> gt_covered;       ///< covered parts of the GT walls (the rest is missed)
  std::vector<CoverageInterval<T>> pred_matched;     ///< credited parts of the predictions
  std::vector<CoverageInterval<T>> pred_duplicate;   ///< parts over GT credited to another prediction
};

/// Scores a predicted map against ground truth with one tolerance (rules in
/// the file comment). Reuses its buffers: keep one per thread.
template <class T>
class Evaluator {
 public:
  struct Config {
    T distance_tol_m = T(0.30);            ///< gate on the perpendicular distance [m], > 0
    T angle_tol_rad = deg2rad(T(5));       ///< gate on the angle between lines [rad], (0, π/2]
    T column_distance_tol_m = T(0.30);     ///< gate on the column centre distance [m], > 0
    T sample_step_m = T(0.01);             ///< longest piece of the coverage sampling [m], [1e-4, 1]

    /// Throws bevstruct::Error naming the first bad field.
    void validate() const {
      check_positive(distance_tol_m, "Evaluator::Config.distance_tol_m");
      BEVSTRUCT_CHECK(std::isfinite(angle_tol_rad) && angle_tol_rad > T(0) && angle_tol_rad <= kPi<T> / T(2),
                      "Evaluator::Config.angle_tol_rad must be in (0, pi/2], got " << angle_tol_rad);
      check_positive(column_distance_tol_m, "Evaluator::Config.column_distance_tol_m");
      BEVSTRUCT_CHECK(std::isfinite(sample_step_m) && sample_step_m >= T(1e-4) && sample_step_m <= T(1),
                      "Evaluator::Config.sample_step_m must be in [1e-4, 1] m, got " << sample_step_m);
    }
    /// The strict tolerance: 0.10 m, 2°, columns 0.10 m.
    static Config strict() {
      Config c;
      c.distance_tol_m = T(0.10);
      c.angle_tol_rad = deg2rad(T(2));
      c.column_distance_tol_m = T(0.10);
      return c;
    }
    /// The method's looser tolerance: 0.30 m, 5°, columns 0.30 m (the default).
    static Config loose() { return Config{}; }
  };

  Evaluator() = default;
  /// Validates and stores the config.
  explicit Evaluator(const Config& cfg) : cfg_(cfg) { cfg_.validate(); }
  const Config& config() const { return cfg_; }

  /// Scores predicted walls and columns against the ground truth (same frame).
  /// `pred_thickness_m` / `gt_thickness_m` hold one thickness per wall (NaN
  /// or 0: a plain line) or are empty (every wall plain). Throws
  /// bevstruct::Error on a non-finite endpoint, a negative or non-finite
  /// radius, a thickness list of the wrong size or a negative or infinite
  /// thickness, or a wall too long for the sampling step.
  EvalResult<T> run(std::span<const Segment2<T>> pred_walls, std::span<const Segment2<T>> gt_walls,
                    std::span<const Circle2<T>> pred_columns = {}, std::span<const Circle2<T>> gt_columns = {},
                    std::span<const T> pred_thickness_m = {}, std::span<const T> gt_thickness_m = {}) {
    check_walls(pred_walls, "prediction walls");
    check_walls(gt_walls, "ground-truth walls");
    check_thickness(pred_thickness_m, pred_walls.size(), "prediction wall thickness");
    check_thickness(gt_thickness_m, gt_walls.size(), "ground-truth wall thickness");
    check_columns(pred_columns, "prediction columns");
    check_columns(gt_columns, "ground-truth columns");
    EvalResult<T> r;
    score_walls(pred_walls, gt_walls, pred_thickness_m, gt_thickness_m, r);
    score_columns(pred_columns, gt_columns, r);
    return r;
  }

  /// Same, on whole structure sets (their wall thicknesses included).
  EvalResult<T> run(const StructureSet<T>& prediction, const StructureSet<T>& ground_truth) {
    return run(std::span<const Segment2<T>>(prediction.walls), std::span<const Segment2<T>>(ground_truth.walls),
               std::span<const Circle2<T>>(prediction.columns), std::span<const Circle2<T>>(ground_truth.columns),
               std::span<const T>(prediction.wall_thickness_m), std::span<const T>(ground_truth.wall_thickness_m));
  }

  /// Number of sampling pieces of a wall of length `length_m` (0 for a
  /// degenerate wall): n = ⌈L / step⌉.
  static int piece_count(T length_m, T step_m) {
    if (!(length_m > T(0))) return 0;
    return std::max(1, int(std::ceil(length_m / step_m - T(1e-9))));
  }

  /// Whether point q is covered by segment s under `cfg` (rules (2) and (3);
  /// the caller applies the angle gate (1)).
  static bool covers(const Vec2<T>& q, const Segment2<T>& s, T distance_tol_m) {
    const Vec2<T> d = s.p2 - s.p1;
    const T len = d.norm();
    if (!(len > T(0))) return false;
    const Vec2<T> t = d / len;
    const Vec2<T> w = q - s.p1;
    const T u = t.dot(w);
    const T perp = t.x() * w.y() - t.y() * w.x();
    return u >= T(0) && u <= len && std::abs(perp) <= distance_tol_m;
  }

 private:
  // Per-wall cached geometry.
  struct WallGeom {
    Vec2<T> p1 = Vec2<T>::Zero();
    Vec2<T> t = Vec2<T>::Zero();  // unit direction
    Vec2<T> n = Vec2<T>::Zero();  // unit normal (t rotated by +90°)
    T half = T(0);                // half thickness [m]; 0 = a plain line
    T length = T(0);
    T orientation = T(0);  // [0, π)
    int pieces = 0;
    T h = T(0);            // piece length
    std::size_t first_piece = 0;  // offset into per-piece arrays
  };
  struct Candidate {
    T abs_perp;
    int gt;
    int bin;
  };
  struct PairAccum {
    int gt;
    T length;
    T sum_s;    // Σ h·s over matched pieces (s = arc length along the prediction)
    T sum_off;  // Σ h·o over matched pieces (o = the matched face's offset along the normal)
  };

  static void check_walls(std::span<const Segment2<T>> walls, const char* what) {
    for (std::size_t i = 0; i < walls.size(); ++i)
      BEVSTRUCT_CHECK(walls[i].is_finite(), what << "[" << i << "] has a non-finite endpoint");
  }
  static void check_thickness(std::span<const T> th, std::size_t n_walls, const char* what) {
    if (th.empty()) return;
    BEVSTRUCT_CHECK(th.size() == n_walls, what << ": " << th.size() << " values for " << n_walls << " walls");
    for (std::size_t i = 0; i < th.size(); ++i)
      BEVSTRUCT_CHECK(std::isnan(th[i]) || (std::isfinite(th[i]) && th[i] >= T(0)),
                      what << "[" << i << "] must be NaN (a plain line) or finite >= 0, got " << th[i]);
  }
  static void check_columns(std::span<const Circle2<T>> cols, const char* what) {
    for (std::size_t i = 0; i < cols.size(); ++i) {
      BEVSTRUCT_CHECK(cols[i].center_m.allFinite(), what << "[" << i << "] has a non-finite centre");
      BEVSTRUCT_CHECK(std::isfinite(cols[i].radius_m) && cols[i].radius_m >= T(0),
                      what << "[" << i << "] radius must be finite and >= 0, got " << cols[i].radius_m);
    }
  }

  // Fills the per-wall geometry; returns the largest half thickness.
  T describe(std::span<const Segment2<T>> walls, std::span<const T> thickness, std::vector<WallGeom>& out,
             const char* what) const {
    out.resize(walls.size());
    T max_half = T(0);
    std::size_t offset = 0;
    for (std::size_t i = 0; i < walls.size(); ++i) {
      WallGeom& g = out[i];
      const Vec2<T> d = walls[i].p2 - walls[i].p1;
      g.p1 = walls[i].p1;
      g.length = d.norm();
      BEVSTRUCT_CHECK(g.length / cfg_.sample_step_m <= T(1e7),
                      what << "[" << i << "] is " << g.length << " m long: too long for sample_step_m "
                           << cfg_.sample_step_m);
      g.pieces = piece_count(g.length, cfg_.sample_step_m);
      g.t = g.pieces > 0 ? Vec2<T>(d / g.length) : Vec2<T>(T(1), T(0));
      g.n = Vec2<T>(-g.t.y(), g.t.x());
      g.half = (!thickness.empty() && std::isfinite(thickness[i])) ? T(0.5) * thickness[i] : T(0);
      max_half = std::max(max_half, g.half);
      g.orientation = g.pieces > 0 ? wrap_to_half_turn(std::atan2(d.y(), d.x())) : T(0);
      g.h = g.pieces > 0 ? g.length / T(g.pieces) : T(0);
      g.first_piece = offset;
      offset += std::size_t(g.pieces);
    }
    return max_half;
  }

  // The face offsets of a wall along its normal: {-half, +half}, or {0}.
  static int faces(const WallGeom& g, T (&off)[2]) {
    if (g.half > T(0)) {
      off[0] = -g.half;
      off[1] = g.half;
      return 2;
    }
    off[0] = T(0);
    return 1;
  }

  // Distance from q to the nearest face of wall c when q projects inside c
  // (rule (2)); a negative value when it does not.
  static T face_distance(const Vec2<T>& q, const WallGeom& c) {
    const Vec2<T> w = q - c.p1;
    const T u = c.t.dot(w);
    if (u < T(0) || u > c.length) return T(-1);
    return std::abs(std::abs(c.t.x() * w.y() - c.t.y() * w.x()) - c.half);
  }

  bool angle_ok(const WallGeom& a, const WallGeom& b) const {
    return line_angle_diff(a.orientation, b.orientation) <= cfg_.angle_tol_rad;
  }

  // Appends the runs of pieces [i0, i1) with flag == want as intervals.
  static void runs_to_intervals(const WallGeom& g, int wall, const std::vector<unsigned char>& flags,
                                unsigned char want, std::vector<CoverageInterval<T>>& out) {
    int i = 0;
    while (i < g.pieces) {
      if (flags[g.first_piece + std::size_t(i)] != want) {
        ++i;
        continue;
      }
      int j = i;
      while (j < g.pieces && flags[g.first_piece + std::size_t(j)] == want) ++j;
      out.push_back({wall, T(i) * g.h, j == g.pieces ? g.length : T(j) * g.h});
      i = j;
    }
  }

  static T ratio(T num, T den) { return den > T(0) ? std::min(T(1), num / den) : T(1); }
  static T f1(T p, T r) { return p + r > T(0) ? T(2) * p * r / (p + r) : T(0); }

  void score_walls(std::span<const Segment2<T>> pred, std::span<const Segment2<T>> gt,
                   std::span<const T> pred_thickness, std::span<const T> gt_thickness, EvalResult<T>& r) {
    const T tol = cfg_.distance_tol_m;
    const T pred_half = describe(pred, pred_thickness, pred_geom_, "prediction walls");
    const T gt_half = describe(gt, gt_thickness, gt_geom_, "ground-truth walls");
    WallScores<T>& s = r.walls;
    s.n_gt = int(gt.size());
    s.n_pred = int(pred.size());
    for (const auto& g : gt_geom_) s.gt_length_m += g.length;
    for (const auto& p : pred_geom_) s.pred_length_m += p.length;

    // --- recall: sample the GT walls, test against nearby predictions ---------
    // A face lies up to `half` from its centre line: the grids index the
    // centre lines with that much more margin, and are queried at face points.
    pred_grid_.build(pred, tol + pred_half);
    r.gt_covered_m.assign(gt.size(), T(0));
    gt_flags_.assign(gt_geom_.empty() ? 0 : gt_geom_.back().first_piece + std::size_t(gt_geom_.back().pieces), 0);
    for (std::size_t gi = 0; gi < gt.size(); ++gi) {
      const WallGeom& g = gt_geom_[gi];
      T off[2];
      const int nf = faces(g, off);
      for (int i = 0; i < g.pieces; ++i) {
        const Vec2<T> qc = g.p1 + (T(i) + T(0.5)) * g.h * g.t;
        bool covered = false;
        for (int f = 0; f < nf && !covered; ++f) {
          const Vec2<T> q = qc + off[f] * g.n;
          for (int pi : pred_grid_.query(q)) {
            const WallGeom& c = pred_geom_[pi];
            if (c.pieces == 0 || !angle_ok(g, c)) continue;
            const T dist = face_distance(q, c);
            if (dist >= T(0) && dist <= tol) {
              covered = true;
              break;
            }
          }
        }
        if (covered) {
          gt_flags_[g.first_piece + std::size_t(i)] = 1;
          r.gt_covered_m[gi] += g.h;
        }
      }
      s.covered_gt_length_m += r.gt_covered_m[gi];
      runs_to_intervals(g, int(gi), gt_flags_, 1, r.gt_covered);
    }

    // --- precision: sample predictions longest first, claim GT pieces ----------
    gt_grid_.build(gt, tol + gt_half);
    owner_.assign(gt_flags_.size(), -1);
    order_.resize(pred.size());
    std::iota(order_.begin(), order_.end(), 0);
    std::stable_sort(order_.begin(), order_.end(),
                     [&](int a, int b) { return pred_geom_[a].length > pred_geom_[b].length; });
    pred_flags_.assign(pred_geom_.empty() ? 0 : pred_geom_.back().first_piece + std::size_t(pred_geom_.back().pieces), 0);
    r.pred_matched_m.assign(pred.size(), T(0));
    T sum_d = T(0), sum_a = T(0), sum_w = T(0);
    for (int pi : order_) {
      const WallGeom& p = pred_geom_[pi];
      pairs_.clear();
      T off[2];
      const int nf = faces(p, off);
      for (int i = 0; i < p.pieces; ++i) {
        const T s_along = (T(i) + T(0.5)) * p.h;
        const Vec2<T> qc = p.p1 + s_along * p.t;
        bool any_candidate = false, any_won = false;
        int claimed_gt = -1, claimed_bin = -1;  // the first face's claim
        for (int f = 0; f < nf; ++f) {
          const Vec2<T> q = qc + off[f] * p.n;
          cands_.clear();
          for (int gi : gt_grid_.query(q)) {
            const WallGeom& g = gt_geom_[gi];
            if (g.pieces == 0 || !angle_ok(p, g)) continue;
            const T dist = face_distance(q, g);
            if (dist < T(0) || dist > tol) continue;
            const T u = g.t.dot(q - g.p1);
            cands_.push_back({dist, gi, std::min(g.pieces - 1, int(u / g.h))});
          }
          if (cands_.empty()) continue;
          any_candidate = true;
          std::sort(cands_.begin(), cands_.end(), [](const Candidate& a, const Candidate& b) {
            return a.abs_perp < b.abs_perp || (a.abs_perp == b.abs_perp && a.gt < b.gt);
          });
          const Candidate* won = nullptr;
          for (const Candidate& c : cands_) {
            int& own = owner_[gt_geom_[c.gt].first_piece + std::size_t(c.bin)];
            if (own == -1 || own == pi) {
              own = pi;
              won = &c;
              break;
            }
          }
          if (won == nullptr) continue;
          any_won = true;
          // Both faces of a thin wall on one GT piece: credited once.
          if (won->gt == claimed_gt && won->bin == claimed_bin) continue;
          claimed_gt = won->gt;
          claimed_bin = won->bin;
          auto it = std::find_if(pairs_.begin(), pairs_.end(), [&](const PairAccum& a) { return a.gt == won->gt; });
          if (it == pairs_.end()) {
            pairs_.push_back({won->gt, T(0), T(0), T(0)});
            it = pairs_.end() - 1;
          }
          it->length += p.h;
          it->sum_s += p.h * s_along;
          it->sum_off += p.h * off[f];
        }
        if (!any_candidate) continue;  // flag stays 0: unmatched
        const std::size_t flag_at = p.first_piece + std::size_t(i);
        if (!any_won) {
          pred_flags_[flag_at] = 2;
          s.duplicate_pred_length_m += p.h;
          continue;
        }
        pred_flags_[flag_at] = 1;
        r.pred_matched_m[pi] += p.h;
      }
      s.matched_pred_length_m += r.pred_matched_m[pi];
      for (const PairAccum& a : pairs_) {
        const WallGeom& g = gt_geom_[a.gt];
        const Vec2<T> mid = p.p1 + (a.sum_s / a.length) * p.t + (a.sum_off / a.length) * p.n;
        const Vec2<T> w = mid - g.p1;
        WallMatch<T> m;
        m.pred = pi;
        m.gt = a.gt;
        m.matched_length_m = a.length;
        m.distance_m = std::abs(std::abs(g.t.x() * w.y() - g.t.y() * w.x()) - g.half);
        m.angle_rad = line_angle_diff(p.orientation, g.orientation);
        sum_d += a.length * m.distance_m;
        sum_a += a.length * m.angle_rad;
        sum_w += a.length;
        r.wall_matches.push_back(m);
      }
    }
    for (std::size_t pi = 0; pi < pred.size(); ++pi) {
      runs_to_intervals(pred_geom_[pi], int(pi), pred_flags_, 1, r.pred_matched);
      runs_to_intervals(pred_geom_[pi], int(pi), pred_flags_, 2, r.pred_duplicate);
    }
    std::sort(r.wall_matches.begin(), r.wall_matches.end(), [](const WallMatch<T>& a, const WallMatch<T>& b) {
      return a.pred < b.pred || (a.pred == b.pred && a.gt < b.gt);
    });

    s.recall = ratio(s.covered_gt_length_m, s.gt_length_m);
    s.precision = ratio(s.matched_pred_length_m, s.pred_length_m);
    s.f1 = f1(s.precision, s.recall);
    if (sum_w > T(0)) {
      s.distance_error_m = sum_d / sum_w;
      s.angle_error_rad = sum_a / sum_w;
    }
  }

  void score_columns(std::span<const Circle2<T>> pred, std::span<const Circle2<T>> gt, EvalResult<T>& r) {
    const T tol = cfg_.column_distance_tol_m;
    ColumnScores<T>& s = r.columns;
    s.n_gt = int(gt.size());
    s.n_pred = int(pred.size());
    // Candidate pairs via a sweep over GT sorted by x: O((n + m) log m + k).
    col_order_.resize(gt.size());
    std::iota(col_order_.begin(), col_order_.end(), 0);
    std::sort(col_order_.begin(), col_order_.end(),
              [&](int a, int b) { return gt[a].center_m.x() < gt[b].center_m.x(); });
    col_pairs_.clear();
    for (std::size_t pi = 0; pi < pred.size(); ++pi) {
      const Vec2<T>& c = pred[pi].center_m;
      auto lo = std::lower_bound(col_order_.begin(), col_order_.end(), c.x() - tol,
                                 [&](int g, T x) { return gt[g].center_m.x() < x; });
      for (auto it = lo; it != col_order_.end() && gt[*it].center_m.x() <= c.x() + tol; ++it) {
        const T d = (gt[*it].center_m - c).norm();
        if (d <= tol) col_pairs_.push_back({int(pi), *it, d});
      }
    }
    std::sort(col_pairs_.begin(), col_pairs_.end(), [](const ColumnMatch<T>& a, const ColumnMatch<T>& b) {
      return a.distance_m < b.distance_m || (a.distance_m == b.distance_m && (a.pred < b.pred || (a.pred == b.pred && a.gt < b.gt)));
    });
    col_used_pred_.assign(pred.size(), 0);
    col_used_gt_.assign(gt.size(), 0);
    T sum_c = T(0), sum_r = T(0);
    for (const auto& m : col_pairs_) {
      if (col_used_pred_[m.pred] || col_used_gt_[m.gt]) continue;
      col_used_pred_[m.pred] = col_used_gt_[m.gt] = 1;
      r.column_matches.push_back(m);
      sum_c += m.distance_m;
      sum_r += std::abs(pred[m.pred].radius_m - gt[m.gt].radius_m);
    }
    s.n_matched = int(r.column_matches.size());
    s.precision = ratio(T(s.n_matched), T(s.n_pred));
    s.recall = ratio(T(s.n_matched), T(s.n_gt));
    s.f1 = f1(s.precision, s.recall);
    if (s.n_matched > 0) {
      s.center_error_m = sum_c / T(s.n_matched);
      s.radius_error_m = sum_r / T(s.n_matched);
    }
  }

  Config cfg_{};
  std::vector<WallGeom> pred_geom_, gt_geom_;
  detail::StaticSegmentGrid<T> pred_grid_, gt_grid_;
  std::vector<unsigned char> gt_flags_, pred_flags_;  // per piece: 0 none, 1 matched/covered, 2 duplicate
  std::vector<int> owner_;                            // per GT piece: claiming prediction or −1
  std::vector<int> order_;
  std::vector<Candidate> cands_;
  std::vector<PairAccum> pairs_;
  std::vector<int> col_order_;
  std::vector<ColumnMatch<T>> col_pairs_;
  std::vector<unsigned char> col_used_pred_, col_used_gt_;
};

using Evaluatord = Evaluator<double>;
using Evaluatorf = Evaluator<float>;

/// One-shot evaluation with a given tolerance.
template <class T>
inline EvalResult<T> evaluate(const StructureSet<T>& prediction, const StructureSet<T>& ground_truth,
                              const typename Evaluator<T>::Config& cfg = {}) {
  Evaluator<T> ev(cfg);
  return ev.run(prediction, ground_truth);
}

}  // namespace bevstruct
