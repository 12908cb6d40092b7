#pragma once
/// @file Refinement of an image-detected wall on the occupied pixels of its
/// band: a TLS line through the pixel centres within ±half_band_px of the
/// segment (and within margin_px beyond its ends), endpoints from the extreme
/// projections, and a fill ratio = occupied 1-px bins along the line / length.
/// Internal (namespace detail); used by Hough and LSD.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "bevstruct/bev/bev_grid.hpp"
#include "bevstruct/detect/detail/line_fit.hpp"
#include "bevstruct/geometry/segment.hpp"

namespace bevstruct::detail {

struct PixelRefineResult {
  Segment2d segment_px;  ///< refined segment, pixel coordinates (u, v)
  double fill = 0.0;     ///< occupied fraction of 1-px bins along the segment, [0, 1]
  int pixels = 0;        ///< occupied pixels used
  bool ok = false;
};

/// Refines `seg_px` on `image` (CV_8UC1, occupied = non-zero). `bins` is a
/// reusable buffer.
inline PixelRefineResult refine_on_pixels(const cv::Mat& image, const Segment2d& seg_px, double half_band_px,
                                          double margin_px, std::vector<std::uint8_t>& bins) {
  PixelRefineResult r;
  r.segment_px = seg_px;
  const double len = seg_px.length();
  if (!(len > 0.0)) return r;
  const Vec2d t0 = seg_px.direction(), n0(-t0.y(), t0.x());
  const Vec2d c0 = seg_px.midpoint();
  const double s_lo = -0.5 * len - margin_px, s_hi = 0.5 * len + margin_px;
  const double reach = half_band_px + 1.0;
  const int u0 = std::max(0, int(std::floor(std::min(seg_px.p1.x(), seg_px.p2.x()) - margin_px - reach)));
  const int u1 = std::min(image.cols - 1, int(std::ceil(std::max(seg_px.p1.x(), seg_px.p2.x()) + margin_px + reach)));
  const int v0 = std::max(0, int(std::floor(std::min(seg_px.p1.y(), seg_px.p2.y()) - margin_px - reach)));
  const int v1 = std::min(image.rows - 1, int(std::ceil(std::max(seg_px.p1.y(), seg_px.p2.y()) + margin_px + reach)));
  if (u0 > u1 || v0 > v1) return r;
  // Pass 1: TLS on the pixels of the band (coordinates relative to c0).
  Moments2 m;
  for (int v = v0; v <= v1; ++v) {
    const std::uint8_t* row = image.ptr<std::uint8_t>(v);
    const double dv = v - c0.y();
    for (int u = u0; u <= u1; ++u) {
      if (!row[u]) continue;
      const double du = u - c0.x();
      const double o = n0.x() * du + n0.y() * dv, s = t0.x() * du + t0.y() * dv;
      if (std::abs(o) > half_band_px || s < s_lo || s > s_hi) continue;
      m.add(du, dv);
    }
  }
  const TlsLine L = fit_tls(m);
  if (!L.ok) return r;
  Vec2d t = L.direction;
  if (t.dot(t0) < 0) t = -t;
  const Vec2d n(-t.y(), t.x());
  // Pass 2: extreme projections and the fill histogram on the refined line.
  const int nb = int(std::ceil(s_hi - s_lo)) + 2;
  bins.assign(std::size_t(nb), 0);
  double pmin = 1e300, pmax = -1e300;
  int count = 0;
  for (int v = v0; v <= v1; ++v) {
    const std::uint8_t* row = image.ptr<std::uint8_t>(v);
    for (int u = u0; u <= u1; ++u) {
      if (!row[u]) continue;
      const Vec2d d(u - c0.x() - L.centroid.x(), v - c0.y() - L.centroid.y());
      const double o = n.dot(d);
      const double s = t.dot(d);
      const double s_old = t0.dot(Vec2d(u - c0.x(), v - c0.y()));
      if (std::abs(o) > half_band_px || s_old < s_lo || s_old > s_hi) continue;
      pmin = std::min(pmin, s);
      pmax = std::max(pmax, s);
      const int b = std::clamp(int(std::floor(s_old - s_lo)), 0, nb - 1);
      bins[std::size_t(b)] = 1;
      ++count;
    }
  }
  if (count < 2 || !(pmax > pmin)) return r;
  const Vec2d c = c0 + L.centroid;
  r.segment_px = Segment2d(c + pmin * t, c + pmax * t);
  int occ = 0;
  for (auto b : bins) occ += b;
  r.fill = std::min(1.0, double(occ) / std::max(1.0, pmax - pmin + 1.0));
  r.pixels = count;
  r.ok = true;
  return r;
}

}  // namespace bevstruct::detail
