#pragma once
/// @file Merge of wall envelopes: the two faces of a wall band (and, for
/// Hough, the several parallel pixel lines inside it) become one centre line.
///
/// An image detector sees a wall as a band of occupied pixels. LSD returns its
/// two faces (edges, often broken into fragments); Hough returns one or more
/// parallel 1-px lines inside it.
///
/// Grouping, greedy, longest segment first (the seed), repeating the scan until
/// the group stops growing: member j joins when
///   Δθ(j, seed) ≤ max_angle_rad + asin(min(1, angle_slack_m / len_j))
///     (a short fragment's direction is uncertain),
///   the spread of the group's offsets along the seed normal, endpoints
///     included, plus member_width_m, stays ≤ max_thickness_m (the band bound),
///   and j overlaps the group's extent along the line, or continues it with a
///     gap ≤ max_gap_m.
/// Pairing (thickness): two members *pair* when they overlap along their
/// length by ≥ min_overlap · the shorter length (and, for oriented edges, lie
/// on opposite faces: LSD puts the bright side on the left of p1 → p2, so the
/// two faces of a band run in opposite directions). Only paired members
/// measure the band:
///   oriented:   centre = ½ (ō₊ + ō₋), thickness = |ō₊ − ō₋|  (length-weighted
///               mean offsets of the paired members of each face); with no
///               pair, the line stays on the mean edge and thickness = NaN;
///   unoriented: centre = ½ (o_max + o_min) over all members, thickness =
///               (o_max − o_min over paired members) + member_width_m
///               (member_width_m alone with no pair; NaN if that is 0).
/// The merged line has the length-weighted mean direction and spans the union
/// of the members' projections.
/// Invariant: every input segment ends in exactly one output wall.
/// Cost: O(k²) per pass in the number k of segments of a frame (tens to a few
/// hundred); the angle test rejects most pairs before any other work.

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

/// Parameters of the envelope merge. Defaults suit a 2 cm/px BEV of walls
/// scanned with a few cm of range noise.
struct EnvelopeMergeConfig {
  double max_thickness_m = 0.30;  ///< widest band merged into one wall [m], > 0
  double max_angle_rad = deg2rad(3.0);  ///< largest angle between merged faces [rad], in [0, π/2]
  double min_overlap = 0.3;   ///< required overlap along the line, as a fraction of the shorter member, (0, 1]
  double member_width_m = 0.0;  ///< width one primitive stands for [m] (0 for edges, 1 px for pixel lines), ≥ 0
  double angle_slack_m = 0.02;  ///< perpendicular end deviation that widens the angle bound of short members [m], ≥ 0
  double max_gap_m = 0.15;      ///< largest gap along the line between joined fragments [m], ≥ 0
  bool oriented_edges = false;  ///< members are oriented edges (LSD): opposite directions = opposite faces

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    check_positive(max_thickness_m, "EnvelopeMergeConfig.max_thickness_m");
    BEVSTRUCT_CHECK(std::isfinite(max_angle_rad) && max_angle_rad >= 0.0 && max_angle_rad <= kPi<double> / 2,
                    "EnvelopeMergeConfig.max_angle_rad must be in [0, pi/2], got " << max_angle_rad);
    BEVSTRUCT_CHECK(std::isfinite(min_overlap) && min_overlap > 0.0 && min_overlap <= 1.0,
                    "EnvelopeMergeConfig.min_overlap must be in (0, 1], got " << min_overlap);
    check_non_negative(member_width_m, "EnvelopeMergeConfig.member_width_m");
    check_non_negative(max_gap_m, "EnvelopeMergeConfig.max_gap_m");
    check_non_negative(angle_slack_m, "EnvelopeMergeConfig.angle_slack_m");
    BEVSTRUCT_CHECK(member_width_m <= max_thickness_m, "EnvelopeMergeConfig.member_width_m ("
                                                           << member_width_m << ") must be <= max_thickness_m ("
                                                           << max_thickness_m << ")");
  }
};

/// One merged wall.
struct MergedWall {
  Segment2d segment;      ///< centre line [m]
  double thickness_m = std::numeric_limits<double>::quiet_NaN();  ///< band thickness [m]; NaN = one lone edge
  int members = 0;        ///< number of input segments merged
  double member_length_m = 0.0;  ///< summed length of the members [m]
};

/// Stage: segments (metres) → merged centre lines. Buffers are members.
class EnvelopeMerger {
 public:
  using Config = EnvelopeMergeConfig;
  EnvelopeMerger() = default;
  explicit EnvelopeMerger(const Config& cfg) : cfg_(cfg) { cfg_.validate(); }
  const Config& config() const { return cfg_; }

  /// Merges `segments_m`; degenerate (zero-length or non-finite) segments are
  /// skipped. Output order: longest seed first.
  std::vector<MergedWall> run(std::span<const Segment2d> segments_m) {
    std::vector<MergedWall> out;
    run(segments_m, out);
    return out;
  }

  /// As above, writing into `out` (cleared first).
  void run(std::span<const Segment2d> segments_m, std::vector<MergedWall>& out) {
    out.clear();
    const std::size_t k = segments_m.size();
    len_.resize(k);
    theta_.resize(k);
    order_.clear();
    for (std::size_t i = 0; i < k; ++i) {
      const Segment2d& s = segments_m[i];
      len_[i] = s.is_finite() ? s.length() : 0.0;
      theta_[i] = len_[i] > 0.0 ? s.orientation() : 0.0;
      if (len_[i] > 0.0) order_.push_back(i);
    }
    std::stable_sort(order_.begin(), order_.end(), [&](std::size_t a, std::size_t b) { return len_[a] > len_[b]; });
    used_.assign(k, 0);
    group_.clear();
    for (std::size_t oi = 0; oi < order_.size(); ++oi) {
      const std::size_t seed = order_[oi];
      if (used_[seed]) continue;
      used_[seed] = 1;
      const Segment2d& S = segments_m[seed];
      const Vec2d t = S.direction();
      const Vec2d n(-t.y(), t.x());
      const Vec2d ref = S.midpoint();  // offsets relative to the seed keep precision
      double omin = 0.0, omax = 0.0;   // member mid-point offsets along n
      double smin = std::min(t.dot(S.p1 - ref), t.dot(S.p2 - ref)), smax = -smin;
      group_.assign(1, seed);
      for (bool grew = true; grew;) {
        grew = false;
        for (std::size_t oj = oi + 1; oj < order_.size(); ++oj) {
          const std::size_t j = order_[oj];
          if (used_[j]) continue;
          const double slack = std::asin(std::min(1.0, cfg_.angle_slack_m / len_[j]));
          if (line_angle_diff(theta_[j], theta_[seed]) > cfg_.max_angle_rad + slack) continue;
          const Segment2d& J = segments_m[j];
          const double oj_mid = n.dot(J.midpoint() - ref);
          const double lo = std::min(omin, oj_mid), hi = std::max(omax, oj_mid);
          if (hi - lo + cfg_.member_width_m > cfg_.max_thickness_m) continue;
          // Both endpoints must also lie inside the band: a crossing line is no face.
          const double e1 = n.dot(J.p1 - ref), e2 = n.dot(J.p2 - ref);
          if (std::max({hi, e1, e2}) - std::min({lo, e1, e2}) + cfg_.member_width_m > cfg_.max_thickness_m) continue;
          const double a = t.dot(J.p1 - ref), b = t.dot(J.p2 - ref);
          const double ja = std::min(a, b), jb = std::max(a, b);
          const double overlap = std::min(jb, smax) - std::max(ja, smin);  // < 0: a gap
          if (overlap < -cfg_.max_gap_m) continue;
          used_[j] = 1;
          group_.push_back(j);
          omin = lo;
          omax = hi;
          smin = std::min(smin, ja);
          smax = std::max(smax, jb);
          grew = true;
        }
      }
      out.push_back(merge_group(segments_m, ref, t));
    }
  }

 private:
  MergedWall merge_group(std::span<const Segment2d> segs, const Vec2d& ref, const Vec2d& t_seed) {
    // Length-weighted mean direction, each member aligned with the seed.
    Vec2d tm = Vec2d::Zero();
    double total = 0.0;
    for (std::size_t j : group_) {
      Vec2d d = segs[j].p2 - segs[j].p1;
      if (d.dot(t_seed) < 0) d = -d;
      tm += d;  // |d| = length: the weight
      total += len_[j];
    }
    const Vec2d t = tm.normalized();
    const Vec2d n(-t.y(), t.x());
    // Per member: offset of the mid-point, extent along t, face.
    const std::size_t g = group_.size();
    off_.resize(g);
    lo_.resize(g);
    hi_.resize(g);
    side_.resize(g);
    paired_.assign(g, 0);
    double smin = std::numeric_limits<double>::infinity(), smax = -smin;
    double omin = smin, omax = -smin;
    for (std::size_t q = 0; q < g; ++q) {
      const Segment2d& J = segs[group_[q]];
      off_[q] = n.dot(J.midpoint() - ref);
      const double a = t.dot(J.p1 - ref), b = t.dot(J.p2 - ref);
      lo_[q] = std::min(a, b);
      hi_[q] = std::max(a, b);
      side_[q] = b > a ? 0 : 1;
      smin = std::min(smin, lo_[q]);
      smax = std::max(smax, hi_[q]);
      omin = std::min(omin, off_[q]);
      omax = std::max(omax, off_[q]);
    }
    for (std::size_t p = 0; p < g; ++p)
      for (std::size_t q = p + 1; q < g; ++q) {
        if (cfg_.oriented_edges && side_[p] == side_[q]) continue;
        const double ov = std::min(hi_[p], hi_[q]) - std::max(lo_[p], lo_[q]);
        if (ov >= cfg_.min_overlap * std::min(hi_[p] - lo_[p], hi_[q] - lo_[q]) && ov > 0) paired_[p] = paired_[q] = 1;
      }
    MergedWall w;
    double oc = 0.5 * (omin + omax);
    if (cfg_.oriented_edges) {
      double wsum[2] = {0, 0}, osum[2] = {0, 0}, wall_sum = 0, oall = 0;
      for (std::size_t q = 0; q < g; ++q) {
        const double l = hi_[q] - lo_[q];
        wall_sum += l;
        oall += l * off_[q];
        if (!paired_[q]) continue;
        wsum[side_[q]] += l;
        osum[side_[q]] += l * off_[q];
      }
      if (wsum[0] > 0 && wsum[1] > 0) {
        const double o0 = osum[0] / wsum[0], o1 = osum[1] / wsum[1];
        oc = 0.5 * (o0 + o1);
        w.thickness_m = std::abs(o0 - o1) + cfg_.member_width_m;
      } else {
        oc = oall / std::max(wall_sum, 1e-300);
      }
    } else {
      double pmin = std::numeric_limits<double>::infinity(), pmax = -pmin;
      for (std::size_t q = 0; q < g; ++q)
        if (paired_[q]) {
          pmin = std::min(pmin, off_[q]);
          pmax = std::max(pmax, off_[q]);
        }
      if (pmax >= pmin)
        w.thickness_m = pmax - pmin + cfg_.member_width_m;
      else if (cfg_.member_width_m > 0.0)
        w.thickness_m = cfg_.member_width_m;
    }
    w.segment = Segment2d(ref + oc * n + smin * t, ref + oc * n + smax * t);
    w.members = int(g);
    w.member_length_m = total;
    return w;
  }

  Config cfg_{};
  std::vector<double> len_, theta_;
  std::vector<std::size_t> order_, group_;
  std::vector<char> used_, paired_;
  std::vector<double> off_, lo_, hi_;
  std::vector<int> side_;
};

}  // namespace bevstruct
