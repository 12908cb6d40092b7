// Tests of the accuracy filters: the reach-top filter's auto
// φ_up (flatten) and the compact-blob columns of the image detectors.
#include "catch.hpp"
#include <cmath>
#include <span>
#include <vector>

#include "bevstruct/bev/rasterize.hpp"
#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/detect/detect.hpp"

using namespace bevstruct;

namespace {

/// Points on a vertical face x = x0 (|y| ≤ half_w) from z = 0 up to min(top, r·tan φ):
/// what beams of elevation up to φ_up see on an object of height `top` (sensor frame).
void add_face(std::vector<Vec3f>& pts, double x0, double half_w, double top, double phi_up_rad) {
  for (double y = -half_w; y <= half_w; y += 0.01)
    for (double e = -0.3; e <= phi_up_rad + 1e-12; e += phi_up_rad / 64.0) {
      const double r = std::hypot(x0, y);
      const double z = r * std::tan(e);
      if (z <= top && z >= -0.3) pts.emplace_back(float(x0), float(y), float(z));
    }
}

}  // namespace

TEST_CASE("reach-top auto phi_up equals the explicit one on the same cloud", "[flatten]") {
  const double phi = 0.19635;
  std::vector<Vec3f> pts;
  add_face(pts, 8.0, 1.0, 5.0, phi);    // a wall at 8 m: its top return is at r tan φ
  add_face(pts, -8.0, 1.0, 0.5, phi);   // a low box at 8 m: stops at 0.5 m < 1.2 − 0.1
  FlattenConfig c;
  c.reach_top_filter = true;
  c.sensor_fov_up_rad = phi;
  std::vector<Vec2f> a, b;
  Flattener<float>(c).run(std::span<const Vec3f>(pts), a);
  c.sensor_fov_up_rad = 0.0;  // auto
  Flattener<float>(c).run(std::span<const Vec3f>(pts), b);
  REQUIRE(!a.empty());
  REQUIRE(a.size() == b.size());
  for (const auto& p : b) CHECK(p.x() > 0.0f);  // only the wall survives
  c.reach_top_filter = false;
  std::vector<Vec2f> all;
  Flattener<float>(c).run(std::span<const Vec3f>(pts), all);
  CHECK(all.size() > b.size());
}

TEST_CASE("reach-top auto phi_up: a wider up-FOV is estimated, not assumed", "[flatten]") {
  // A sensor with a 30 deg up-FOV sees a 1.0 m high box at 3 m up to 1.0 m,
  // below the visible top min(1.2, 3 tan 30°) − 0.1 = 1.1: dropped. With the
  // OS2's 11.25° assumed, the visible top would be 0.5 m and the box kept.
  const double phi = 30.0 * kPi<double> / 180.0;
  std::vector<Vec3f> pts;
  add_face(pts, 3.0, 0.5, 1.0, phi);
  add_face(pts, -6.0, 0.5, 5.0, phi);  // a wall, reaches 1.2
  FlattenConfig c;
  c.reach_top_filter = true;
  std::vector<Vec2f> out;
  Flattener<float>(c).run(std::span<const Vec3f>(pts), out);
  REQUIRE(!out.empty());
  for (const auto& p : out) CHECK(p.x() < 0.0f);
  c.sensor_fov_up_rad = 0.19635;
  Flattener<float>(c).run(std::span<const Vec3f>(pts), out);
  bool box_kept = false;
  for (const auto& p : out) box_kept = box_kept || p.x() > 0.0f;
  CHECK(box_kept);
}

TEST_CASE("reach-top sensor_fov_up_rad validation names the field", "[flatten]") {
  FlattenConfig c;
  c.sensor_fov_up_rad = -0.1;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("sensor_fov_up_rad"));
  c.sensor_fov_up_rad = 2.0;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("sensor_fov_up_rad"));
  c.sensor_fov_up_rad = 0.0;
  CHECK_NOTHROW(c.validate());
}

namespace {

/// A BEV frame of a 6 m wall along x = 3 and a hollow 0.60 m square column centred at (−2, 1.5).
struct Scene {
  std::vector<Vec2f> pts;
  cv::Mat bev;
  BevGrid grid{0.02, 512, 512};
  Frame frame() const { return Frame{std::span<const Vec2f>(pts), bev, grid}; }
};

Scene column_scene(bool near_arc_only) {
  Scene s;
  for (double y = -3.0; y <= 3.0; y += 0.005) s.pts.emplace_back(3.0f, float(y));
  const Vec2d c(-2.0, 1.5);
  const double h = 0.30;
  for (double t = -h; t <= h; t += 0.005) {
    s.pts.emplace_back(float(c.x() + h), float(c.y() + t));  // the faces toward the sensor at the origin
    s.pts.emplace_back(float(c.x() + t), float(c.y() - h));
    if (!near_arc_only) {
      s.pts.emplace_back(float(c.x() - h), float(c.y() + t));
      s.pts.emplace_back(float(c.x() + t), float(c.y() + h));
    }
  }
  RasterizeConfig rc;
  rc.grid = s.grid;
  Rasterizer r(rc);
  s.bev = r(std::span<const Vec2f>(s.pts));
  return s;
}

template <class D>
void check_column(D det, bool near_arc_only) {
  const Scene s = column_scene(near_arc_only);
  const Detections d = det.run(s.frame());
  REQUIRE(d.columns.size() == 1);
  CHECK((d.columns[0].center_m - Vec2d(-2.0, 1.5)).norm() < 0.06);
  CHECK(d.columns[0].radius_m == Approx(0.30).margin(0.04));
  REQUIRE(!d.walls.empty());
  for (const auto& w : d.walls) {  // the column's faces are not walls; the long wall is
    CHECK(w.segment.p1.x() > 2.5);
    CHECK(w.segment.p2.x() > 2.5);
  }
  typename D::Config off = det.config();
  off.columns.enabled = false;
  CHECK(D(off).run(s.frame()).columns.empty());
}

}  // namespace

TEST_CASE("Hough emits a compact blob as a column, not as walls", "[detect]") {
  check_column(HoughDetector(), false);
  check_column(HoughDetector(), true);
}

TEST_CASE("LSD emits a compact blob as a column, not as walls", "[detect]") {
  check_column(LsdDetector(), false);
  check_column(LsdDetector(), true);
}

TEST_CASE("image column config validation names the field", "[detect]") {
  HoughConfig h;
  h.columns.max_radius_m = 0.0;
  CHECK_THROWS_WITH(h.validate(), bvt::Contains("HoughConfig.columns.max_radius_m"));
  LsdConfig l;
  l.columns.min_pixels = 0;
  CHECK_THROWS_WITH(l.validate(), bvt::Contains("LsdConfig.columns.min_pixels"));
}
