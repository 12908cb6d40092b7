#pragma once
/// @file Shared numerics of the detectors: total-least-squares line fits from
/// accumulated moments, and small helpers. Internal (namespace detail).

#include <cmath>
#include <cstddef>

#include "bevstruct/geometry/types.hpp"

namespace bevstruct::detail {

/// Running first and second moments of 2D points, for a TLS line fit.
/// TLS: the line through the centroid c along the principal eigenvector of the
/// scatter matrix S = Σ (p − c)(p − c)ᵀ minimises Σ (n·(p − c))², the sum of
/// squared *orthogonal* distances, so vertical and horizontal lines are equal.
struct Moments2 {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
  void add(double x, double y, double w = 1.0) {
    n += w;
    sx += w * x;
    sy += w * y;
    sxx += w * x * x;
    sxy += w * x * y;
    syy += w * y * y;
  }
  void clear() { *this = Moments2{}; }
};

/// A fitted line: centroid c, unit direction t, unit normal n = (t.y, −t.x).
struct TlsLine {
  Vec2d centroid = Vec2d::Zero();
  Vec2d direction = Vec2d(1, 0);  ///< unit
  Vec2d normal = Vec2d(0, -1);    ///< unit, n = (t.y, −t.x)
  double rms_m = 0.0;             ///< rms orthogonal residual (√(λmin / n))
  bool ok = false;                ///< false with < 2 points or all points equal
};

/// TLS fit from moments. For the 2×2 symmetric scatter [[a, b], [b, c]] the
/// major axis has angle θ = ½·atan2(2b, a − c); λmin = ½(a + c − √((a − c)² + 4b²)).
inline TlsLine fit_tls(const Moments2& m) {
  TlsLine L;
  if (m.n < 2) return L;
  const double mx = m.sx / m.n, my = m.sy / m.n;
  // Centred scatter; the subtraction loses precision far from the origin, so
  // callers accumulate relative to a nearby reference point.
  const double a = m.sxx - m.n * mx * mx, b = m.sxy - m.n * mx * my, c = m.syy - m.n * my * my;
  if (!(a + c > 1e-18)) return L;
  const double theta = 0.5 * std::atan2(2.0 * b, a - c);
  L.centroid = Vec2d(mx, my);
  L.direction = Vec2d(std::cos(theta), std::sin(theta));
  L.normal = Vec2d(L.direction.y(), -L.direction.x());
  const double lmin = 0.5 * (a + c - std::sqrt((a - c) * (a - c) + 4.0 * b * b));
  L.rms_m = std::sqrt(std::max(0.0, lmin) / m.n);
  L.ok = true;
  return L;
}

}  // namespace bevstruct::detail
