#pragma once
/// @file Which part of a map element the sensor should see: a 1-D angular
/// depth buffer of rays from the sensor (a polar z-buffer).
///
/// The full turn around the sensor is cut into B bins; bin b is the ray at
/// world angle θ_b = (b + ½)·2π/B. Every occluder (map wall or column) is
/// rasterised into the bins its angular span covers, keeping the nearest range
///   wall  (line n·p = ρ, sensor s):  r(θ) = (ρ − n·s) / (n·u(θ)),  u = (cos θ, sin θ)
///   column (centre c, radius R):    r(θ) = D cos δ − √(R² − D² sin² δ),  D = |c − s|, δ = θ − ∠(c − s)
/// A wall is visible along ray b when r_wall(θ_b) ≤ buffer[b] + tol, r ≤ max range,
/// θ_b is in the field of view and the incidence is not grazing
/// (|n·u| ≥ cos(max_incidence)). Its visible length is Σ r Δθ / |n·u| over those
/// rays. Cost: O(Σ bins spanned), instead of O(rays × occluders) for casting
/// every ray against every occluder (`visible_length_bruteforce`, the oracle).

#include <algorithm>
#include <cmath>
#include <limits>
#include <span>
#include <tuple>
#include <utility>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/circle.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct {

// A column as an occluder is a Circle2d (geometry/circle.hpp).

/// Parameters of the visibility test.
struct VisibilityConfig {
  int bins = 720;                       ///< rays per full turn (B)
  double max_range_m = 25.0;            ///< sensor range [m]
  double fov_rad = 2.0 * kPi<double>;   ///< horizontal field of view, centred on the sensor x axis [rad]
  double occlusion_tolerance_m = 0.20;  ///< a surface this close behind the nearest one still counts as seen [m]
  double max_incidence_rad = deg2rad(75.0);  ///< rays more grazing than this do not count [rad]

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(bins >= 8 && bins <= 1 << 20, "VisibilityConfig.bins must be in [8, 2^20], got " << bins);
    check_positive(max_range_m, "VisibilityConfig.max_range_m");
    BEVSTRUCT_CHECK(std::isfinite(fov_rad) && fov_rad > 0 && fov_rad <= 2 * kPi<double> + 1e-12,
                    "VisibilityConfig.fov_rad must be in (0, 2pi], got " << fov_rad);
    check_non_negative(occlusion_tolerance_m, "VisibilityConfig.occlusion_tolerance_m");
    BEVSTRUCT_CHECK(std::isfinite(max_incidence_rad) && max_incidence_rad > 0 && max_incidence_rad < kPi<double> / 2,
                    "VisibilityConfig.max_incidence_rad must be in (0, pi/2), got " << max_incidence_rad);
  }
};

namespace detail {
/// Calls f(bin) for every bin whose ray lies in the angular span that starts
/// at angle `pa` [rad] and sweeps `sweep` ∈ (0, π) counter-clockwise; returns
/// false for a degenerate span.
template <class F>
inline bool for_each_bin_of_span(double pa, double sweep, int B, F&& f) {
  const double two_pi = 2.0 * kPi<double>;
  if (!(sweep > 0) || sweep >= kPi<double>) return false;
  if (pa < 0) pa += two_pi;
  const double w = two_pi / B;
  // First bin whose centre (k + ½)w ≥ pa.
  long k0 = static_cast<long>(std::ceil(pa / w - 0.5));
  const double last = pa + sweep;
  int bin = int(((k0 % B) + B) % B);  // k mod B, stepped without a division per bin
  for (long k = k0; (k + 0.5) * w <= last; ++k) {
    f(bin);
    if (++bin == B) bin = 0;
  }
  return true;
}
/// The angular span (start, sweep) of the sensor-relative segment (a, b).
inline std::pair<double, double> segment_span(const Vec2d& a, const Vec2d& b) {
  double pa = std::atan2(a.y(), a.x());
  double sweep = wrap_to_pi(std::atan2(b.y(), b.x()) - pa);
  if (sweep < 0) {
    pa += sweep;
    sweep = -sweep;
  }
  return {pa, sweep};
}
/// Calls f(bin) for every bin whose ray lies in the angular span of the
/// sensor-relative segment (a, b); returns false for a degenerate span.
template <class F>
inline bool for_each_bin_of_segment(const Vec2d& a, const Vec2d& b, int B, F&& f) {
  const auto [pa, sweep] = segment_span(a, b);
  return for_each_bin_of_span(pa, sweep, B, std::forward<F>(f));
}
/// A segment seen from the sensor: endpoints a, b relative to it, unit normal
/// n and signed offset ρ = n·a of its line (ok = false when degenerate or
/// edge-on through the sensor).
struct RelativeLine {
  Vec2d a, b, n;
  double rho = 0;
  bool ok = false;
};
inline RelativeLine relative_line(const Segment2d& seg, const Vec2d& sensor_m) {
  RelativeLine l;
  l.a = seg.p1 - sensor_m;
  l.b = seg.p2 - sensor_m;
  const Vec2d d = l.b - l.a;
  const double len = d.norm();
  if (!(len > 0)) return l;
  l.n = Vec2d(d.y() / len, -d.x() / len);
  l.rho = l.n.dot(l.a);
  l.ok = std::abs(l.rho) >= 1e-9;
  return l;
}
/// A column seen from the sensor: centre relative to it, radius and angular
/// span ∠(c − s) ± asin(R / |c − s|) (ok = false when the sensor is inside).
struct RelativeCircle {
  Vec2d rel = Vec2d::Zero();
  double radius = 0, start = 0, sweep = 0;
  bool ok = false;
};
inline RelativeCircle relative_circle(const Circle2d& c, const Vec2d& sensor_m) {
  RelativeCircle r;
  r.rel = c.center_m - sensor_m;
  r.radius = c.radius_m;
  const double D = r.rel.norm();
  if (!(D > c.radius_m) || c.radius_m <= 0) return r;  // sensor inside (or no radius)
  const double beta = std::asin(c.radius_m / D);
  r.start = std::atan2(r.rel.y(), r.rel.x()) - beta;
  r.sweep = 2 * beta;
  r.ok = true;
  return r;
}
/// Ray (from the origin, direction u) – circle intersection range, +∞ if none.
inline double ray_circle(const Vec2d& u, const Vec2d& c, double R) {
  const double proj = u.dot(c);
  const double d2 = c.squaredNorm() - proj * proj;
  if (proj <= 0 || d2 > R * R) return std::numeric_limits<double>::infinity();
  return proj - std::sqrt(std::max(0.0, R * R - d2));
}
}  // namespace detail

/// Angular depth buffer around one sensor position. Buffers are members and
/// are reused frame to frame.
class AngularDepthBuffer {
 public:
  AngularDepthBuffer() = default;
  explicit AngularDepthBuffer(const VisibilityConfig& cfg) { configure(cfg); }

  /// Sets the parameters (validated) and sizes the tables.
  void configure(const VisibilityConfig& cfg) {
    cfg.validate();
    cfg_ = cfg;
    const int B = cfg_.bins;
    ux_.resize(B);
    uy_.resize(B);
    for (int b = 0; b < B; ++b) {
      const double th = (b + 0.5) * 2.0 * kPi<double> / B;
      ux_[b] = std::cos(th);
      uy_[b] = std::sin(th);
    }
    depth_.assign(B, std::numeric_limits<double>::infinity());
    in_fov_.assign(B, 1);
  }
  const VisibilityConfig& config() const { return cfg_; }

  /// Starts a frame: sensor at `sensor_m` looking along `heading_rad` (map frame).
  void reset(const Vec2d& sensor_m, double heading_rad) {
    if (ux_.empty()) configure(cfg_);
    s_ = sensor_m;
    std::fill(depth_.begin(), depth_.end(), std::numeric_limits<double>::infinity());
    const bool full = cfg_.fov_rad >= 2.0 * kPi<double> - 1e-12;
    for (int b = 0; b < cfg_.bins; ++b)
      in_fov_[b] = full || std::abs(angle_diff(std::atan2(uy_[b], ux_[b]), heading_rad)) <= 0.5 * cfg_.fov_rad;
  }

  /// True when the segment's bounding box meets the range disc (cheap pre-test).
  bool near(const Segment2d& seg) const {
    return point_segment_distance(s_, seg) <= cfg_.max_range_m;
  }

  /// An occluding wall prepared for this frame's sensor (relative line and
  /// angular span), for callers that rasterise and then test the same wall.
  struct PreparedSegment {
    detail::RelativeLine line;
    double start = 0, sweep = 0;
  };
  PreparedSegment prepare(const Segment2d& seg) const {
    PreparedSegment p;
    p.line = detail::relative_line(seg, s_);
    if (p.line.ok) std::tie(p.start, p.sweep) = detail::segment_span(p.line.a, p.line.b);
    return p;
  }
  /// A column prepared for this frame's sensor.
  detail::RelativeCircle prepare(const Circle2d& c) const { return detail::relative_circle(c, s_); }

  /// Rasterises an occluding segment (map frame).
  void add_segment(const Segment2d& seg) { add(prepare(seg)); }
  /// Rasterises a prepared occluding segment.
  void add(const PreparedSegment& p) {
    if (!p.line.ok) return;  // degenerate, or edge-on through the sensor
    const Vec2d& n = p.line.n;
    const double rho = p.line.rho;
    detail::for_each_bin_of_span(p.start, p.sweep, cfg_.bins, [&](int bin) {
      const double nu = n.x() * ux_[bin] + n.y() * uy_[bin];
      if (std::abs(nu) < 1e-12) return;
      const double r = rho / nu;
      if (r > 0 && r < depth_[bin]) depth_[bin] = r;
    });
  }

  /// Rasterises an occluding column (map frame).
  void add_circle(const Circle2d& c) { add(prepare(c)); }
  /// Rasterises a prepared occluding column.
  void add(const detail::RelativeCircle& c) {
    if (!c.ok) return;
    detail::for_each_bin_of_span(c.start, c.sweep, cfg_.bins, [&](int bin) {
      const double r = detail::ray_circle(Vec2d(ux_[bin], uy_[bin]), c.rel, c.radius);
      if (r < depth_[bin]) depth_[bin] = r;
    });
  }

  /// Visible length [m] of a segment already rasterised (or any segment):
  /// Σ r Δθ / |n·u| over the rays where it is the nearest surface (within tol),
  /// in range, in the field of view and not grazing.
  double visible_length(const Segment2d& seg) const { return visible_length(prepare(seg)); }
  /// Visible length [m] of a prepared segment.
  double visible_length(const PreparedSegment& p) const {
    if (!p.line.ok) return 0.0;
    const Vec2d& n = p.line.n;
    const double rho = p.line.rho;
    const double w = 2.0 * kPi<double> / cfg_.bins;
    const double cos_max = std::cos(cfg_.max_incidence_rad);
    double total = 0.0;
    detail::for_each_bin_of_span(p.start, p.sweep, cfg_.bins, [&](int bin) {
      if (!in_fov_[bin]) return;
      const double nu = std::abs(n.x() * ux_[bin] + n.y() * uy_[bin]);
      if (nu < cos_max) return;
      const double r = std::abs(rho) / nu;
      if (r > cfg_.max_range_m || r > depth_[bin] + cfg_.occlusion_tolerance_m) return;
      total += r * w / nu;
    });
    return total;
  }

  /// Number of rays on which a column is the nearest surface (within tol), in range and FOV.
  int visible_rays(const Circle2d& c) const { return visible_rays(prepare(c)); }
  /// Visible rays of a prepared column.
  int visible_rays(const detail::RelativeCircle& c) const {
    if (!c.ok) return 0;
    int n = 0;
    detail::for_each_bin_of_span(c.start, c.sweep, cfg_.bins, [&](int bin) {
      if (!in_fov_[bin]) return;
      const double r = detail::ray_circle(Vec2d(ux_[bin], uy_[bin]), c.rel, c.radius);
      if (r > cfg_.max_range_m || r > depth_[bin] + cfg_.occlusion_tolerance_m) return;
      ++n;
    });
    return n;
  }

  /// Nearest range along bin b [m] (+∞ = nothing).
  double depth(int b) const { return depth_.at(b); }
  /// Sensor position of the current frame [m].
  const Vec2d& sensor() const { return s_; }

 private:
  VisibilityConfig cfg_{};
  Vec2d s_ = Vec2d::Zero();
  std::vector<double> ux_, uy_, depth_;
  std::vector<char> in_fov_;
};

/// Brute-force oracle of AngularDepthBuffer::visible_length: casts the same
/// rays and intersects each with every occluder. O(rays × occluders).
/// `target` should be among `walls` (it is its own nearest surface where visible).
inline double visible_length_bruteforce(const Segment2d& target, std::span<const Segment2d> walls,
                                        std::span<const Circle2d> columns, const Vec2d& sensor_m,
                                        double heading_rad, const VisibilityConfig& cfg) {
  const detail::RelativeLine l = detail::relative_line(target, sensor_m);
  if (!l.ok) return 0.0;
  const Vec2d& n = l.n;
  const double rho = l.rho;
  const int B = cfg.bins;
  const double w = 2.0 * kPi<double> / B;
  const double cos_max = std::cos(cfg.max_incidence_rad);
  const bool full = cfg.fov_rad >= 2.0 * kPi<double> - 1e-12;
  double total = 0.0;
  detail::for_each_bin_of_segment(l.a, l.b, B, [&](int bin) {
    const double th = (bin + 0.5) * w;
    const Vec2d u(std::cos(th), std::sin(th));
    if (!full && std::abs(angle_diff(std::atan2(u.y(), u.x()), heading_rad)) > 0.5 * cfg.fov_rad) return;
    const double nu = std::abs(n.dot(u));
    if (nu < cos_max) return;
    const double r = std::abs(rho) / nu;
    double nearest = std::numeric_limits<double>::infinity();
    for (const Segment2d& s : walls) {  // ray–segment intersection
      const Vec2d p = s.p1 - sensor_m, q = s.p2 - sensor_m, e = q - p;
      const double den = u.x() * e.y() - u.y() * e.x();
      if (std::abs(den) < 1e-15) continue;
      const double t = (p.x() * e.y() - p.y() * e.x()) / den;       // range along u
      const double v = (p.x() * u.y() - p.y() * u.x()) / den;       // position on s
      if (t > 0 && v >= 0 && v <= 1) nearest = std::min(nearest, t);
    }
    for (const Circle2d& c : columns)
      if (c.radius_m > 0 && (c.center_m - sensor_m).norm() > c.radius_m)
        nearest = std::min(nearest, detail::ray_circle(u, c.center_m - sensor_m, c.radius_m));
    if (r > cfg.max_range_m || r > nearest + cfg.occlusion_tolerance_m) return;
    total += r * w / nu;
  });
  return total;
}

}  // namespace bevstruct
