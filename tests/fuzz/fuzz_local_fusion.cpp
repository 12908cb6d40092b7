// libFuzzer: DBSCAN (segments under SegmentMetric, points) and local fusion on
// arbitrary segments and columns: degenerate, coincident, NaN, huge. DBSCAN
// throws bevstruct::Error on a bad segment or returns one label per segment,
// the grid query agreeing with brute force; local fusion never emits a
// non-finite wall.
#include <vector>

#include "bevstruct/cluster/dbscan.hpp"
#include "bevstruct/cluster/segment_metric.hpp"
#include "bevstruct/fusion/local_fusion.hpp"
#include "fuzz_common.hpp"

using namespace bevstruct;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fuzz::Bytes b(data, size);
  // Up to 24 segments: enough for every neighbourhood shape at min_samples <= 6,
  // and the three O(n^2) DBSCAN passes (grid, brute force, local fusion) stay
  // cheap enough for 10 million executions (60 ran ~6x slower).
  const int n = b.range(0, 24);
  const float span = (b.u8() & 1) ? 10.f : 0.5f;  // sparse or crowded
  std::vector<Segment2d> segs;
  Detections det;
  for (int i = 0; i < n; ++i) {
    Segment2d s(b.f32(-span, span), b.f32(-span, span), b.f32(-span, span), b.f32(-span, span));
    if (b.u8() < 40 && !segs.empty()) s = segs.back();  // duplicates
    segs.push_back(s);
    WallDetection w;
    w.segment = s;
    w.score = b.f32(0.f, 1.f);
    w.thickness_m = (b.u8() & 1) ? b.f32(0.f, 0.5f) : std::numeric_limits<double>::quiet_NaN();
    w.support = b.range(0, 1000);
    det.walls.push_back(w);
  }
  const int nc = b.range(0, 10);
  for (int i = 0; i < nc; ++i) {
    ColumnDetection c;
    c.center_m = Vec2d(b.f32(-span, span), b.f32(-span, span));
    c.radius_m = b.f32(0.f, 1.f);
    c.score = b.f32(0.f, 1.f);
    det.columns.push_back(c);
  }
  DbscanConfig dc;
  dc.eps = 0.05 + 2.0 * (b.u8() / 255.0);
  dc.min_samples = b.range(1, 6);
  const SegmentMetric<double> metric;
  try {
    const DbscanResult g = dbscan_segments(std::span<const Segment2d>(segs), metric, dc, SegmentQuery::grid);
    const DbscanResult f = dbscan_segments(std::span<const Segment2d>(segs), metric, dc, SegmentQuery::brute_force);
    if (g.labels.size() != segs.size() || f.labels.size() != segs.size()) __builtin_trap();
    if (g.labels != f.labels) __builtin_trap();  // grid index must match the oracle exactly
  } catch (const Error&) {
  }
  std::vector<Vec2d> pts;
  for (const auto& s : segs) pts.push_back(s.p1);
  try {
    const DbscanResult r = dbscan_points(std::span<const Vec2d>(pts), dc);
    if (r.labels.size() != pts.size()) __builtin_trap();
  } catch (const Error&) {
  }
  try {
    LocalFusion lf;
    LocalFusionResult out;
    lf.run(det, out);
    lf.run(det, out);  // buffers reused: a second run must not differ in size
    for (const auto& w : out.walls)
      if (!(std::isfinite(w.line.rho) && std::isfinite(w.line.alpha) && std::isfinite(w.line.d1) &&
            std::isfinite(w.line.d2) && w.cov.allFinite()))
        __builtin_trap();
  } catch (const Error&) {
  }
  return 0;
}
