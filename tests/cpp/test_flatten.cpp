#include "catch.hpp"
#include <Eigen/Geometry>
#include <algorithm>
#include <filesystem>
#include <map>
#include <random>

#include "bevstruct/cloud/flatten.hpp"
#include "bevstruct/cloud/sensor_model.hpp"
#include "bevstruct/sim/lidar.hpp"
#include "bevstruct/sim/scenarios.hpp"
#include "bevstruct/sim/scene.hpp"

using namespace bevstruct;

template class bevstruct::Flattener<float>;
template class bevstruct::Flattener<double>;

TEST_CASE("uniform sensor model: a range image of a cylinder gives points at that radius", "[flatten]") {
  const auto m = SensorModel::uniform(16, 360, deg2rad(-15.0), deg2rad(15.0));
  BeamLut<float> lut(m);
  std::vector<float> range(16 * 360, 5.0f);
  std::vector<Vec3f> pts;
  Flattener<float>::unproject(lut, std::span<const float>(range), 1.0, pts);
  REQUIRE(pts.size() == range.size());
  for (const auto& p : pts) REQUIRE(p.norm() == Approx(5.0f).epsilon(1e-5));
  // Row 0 is the top beam, column 0 looks forward (+x).
  CHECK(pts[0].z() > 0.0f);
  CHECK(pts[0].x() == Approx(5.0f * std::cos(deg2rad(15.0f))).epsilon(1e-4));
  // Column W/4 has encoder angle 2π·(1 − 1/4) = 3π/2 → looks along −y.
  CHECK(pts[90].y() < -4.0f);
}

TEST_CASE("BeamLut::max_tan_up is the highest stored beam's tan elevation, at least 0", "[flatten]") {
  for (const auto& [lo, hi] : {std::pair{-15.0, 15.0}, {-22.5, 22.5}, {-30.0, -10.0}, {0.0, 0.0}}) {
    auto m = SensorModel::uniform(16, 64, deg2rad(lo), deg2rad(hi));
    m.T_sensor_lidar.block<3, 3>(0, 0) = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()).toRotationMatrix();
    BeamLut<float> lut(m);
    double brute = 0.0;  // the per-frame scan the flattener used to run
    for (std::size_t k = 0; k < std::size_t(16 * 64); ++k) {
      const Vec3f& d = lut.dir(k);
      const double h = std::hypot(double(d.x()), double(d.y()));
      if (h > 1e-9) brute = std::max(brute, double(d.z()) / h);
    }
    CHECK(lut.max_tan_up() == brute);
    CHECK(lut.max_tan_up() >= 0.0);
  }
  // Independent of that scan: an untilted uniform table's highest beam is at `hi` (none up: 0).
  for (const double hi : {15.0, 22.5, -10.0}) {
    BeamLut<float> lut(SensorModel::uniform(16, 64, deg2rad(hi - 30.0), deg2rad(hi)));
    CHECK(lut.max_tan_up() == Approx(std::tan(deg2rad(std::max(hi, 0.0)))).margin(1e-6));
  }
  CHECK(BeamLut<float>().max_tan_up() == 0.0);  // empty table
}

TEST_CASE("flatten keeps the z band and the range limits", "[flatten]") {
  FlattenConfig cfg;
  cfg.z_min_m = -0.5;
  cfg.z_max_m = 1.0;
  cfg.min_range_m = 0.5;
  cfg.max_range_m = 10.0;
  Flattener<float> fl(cfg);
  std::vector<Vec3f> cloud{{2, 0, -0.6f}, {2, 0, 0.0f}, {2, 0, 1.1f}, {0.1f, 0, 0}, {20, 0, 0}, {0, -3, 0.9f}};
  std::vector<Vec2f> out;
  fl.run(std::span<const Vec3f>(cloud), out);
  REQUIRE(out.size() == 2);
  CHECK(out[0] == Vec2f(2, 0));
  CHECK(out[1] == Vec2f(0, -3));
  std::vector<Vec3f> empty;
  fl.run(std::span<const Vec3f>(empty), out);
  CHECK(out.empty());
  std::vector<Vec3f> bad{{1, 1, 0}, {std::numeric_limits<float>::infinity(), 0, 0}};
  CHECK_THROWS_WITH(fl.run(std::span<const Vec3f>(bad), out), bvt::Contains("point 1"));
}

TEST_CASE("range image path equals unproject + filter", "[flatten]") {
  const auto m = SensorModel::uniform(32, 512, deg2rad(-22.5), deg2rad(22.5));
  BeamLut<float> lut(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 12.0f);
  std::vector<float> range(32 * 512);
  for (auto& r : range) r = u(rng) < 1.0f ? 0.0f : u(rng);
  Flattener<float> fl;
  std::vector<Vec2f> a, b;
  fl.run_range_image(lut, std::span<const float>(range), 32, 512, 1.0, a);
  std::vector<Vec3f> pts;
  Flattener<float>::unproject(lut, std::span<const float>(range), 1.0, pts);
  fl.run(std::span<const Vec3f>(pts), b);
  REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) REQUIRE((a[i] - b[i]).norm() < 1e-6f);
  // Millimetre integer ranges with a scale give the same points.
  std::vector<std::uint16_t> mm(range.size());
  for (std::size_t i = 0; i < range.size(); ++i) mm[i] = std::uint16_t(std::lround(range[i] * 1000));
  std::vector<Vec2f> c;
  fl.run_range_image(lut, std::span<const std::uint16_t>(mm), 32, 512, 1e-3, c);
  CHECK(std::abs(double(c.size()) - double(a.size())) <= 2);
}

TEST_CASE("range image shape mismatches are named", "[flatten]") {
  const auto m = SensorModel::uniform(16, 64, -0.2, 0.2);
  BeamLut<float> lut(m);
  std::vector<float> range(15 * 64, 1.0f);
  std::vector<Vec2f> out;
  Flattener<float> fl;
  CHECK_THROWS_WITH(fl.run_range_image(lut, std::span<const float>(range), 15, 64, 1.0, out),
                    bvt::Contains("15 rows") && bvt::Contains("16 beams"));
  CHECK_THROWS_AS(fl.run_range_image(lut, std::span<const float>(range), 16, 60, 1.0, out), Error);
  FlattenConfig bad;
  bad.z_min_m = 2.0;
  bad.z_max_m = 1.0;
  CHECK_THROWS_WITH(Flattener<float>(bad), bvt::Contains("z_min_m"));
  bad = FlattenConfig{};
  bad.max_range_m = std::nan("");
  CHECK_THROWS_WITH(Flattener<float>(bad), bvt::Contains("max_range_m"));
  CHECK_THROWS_AS(SensorModel::uniform(0, 64, -0.1, 0.1), Error);
}

TEST_CASE("vertical filter keeps tall structure and drops low boxes", "[flatten]") {
  FlattenConfig cfg;
  cfg.vertical_filter = true;
  cfg.vertical_cell_m = 0.05;
  cfg.min_vertical_span_m = 0.8;
  Flattener<double> fl(cfg);
  std::vector<Vec3d> cloud;
  for (int k = 0; k <= 10; ++k) cloud.emplace_back(3.01, 1.01, -0.2 + 0.12 * k);   // tall: span 1.2 m
  for (int k = 0; k <= 10; ++k) cloud.emplace_back(-2.01, 0.51, -0.2 + 0.03 * k);  // low: span 0.3 m
  std::vector<Vec2d> out;
  fl.run(std::span<const Vec3d>(cloud), out);
  REQUIRE(out.size() == 11);
  for (const auto& p : out) CHECK(p.x() == Approx(3.01));
}

TEST_CASE("Ouster metadata JSON is parsed, and corrupt metadata is named", "[flatten][ouster]") {
  const std::string good = R"({"beam_altitude_angles": [10, 0, -10], "beam_azimuth_angles": [1, 0, -1],
    "lidar_origin_to_beam_origin_mm": 15.806, "lidar_to_sensor_transform": [-1,0,0,0, 0,-1,0,0, 0,0,1,36.18, 0,0,0,1],
    "data_format": {"columns_per_frame": 512}})";
  const auto m = SensorModel::from_ouster_json_string(good);
  CHECK(m.rows() == 3);
  CHECK(m.columns == 512);
  CHECK(m.altitude_rad[0] == Approx(deg2rad(10.0)));
  CHECK(m.azimuth_offset_rad[0] == Approx(-deg2rad(1.0)));
  CHECK(m.origin_to_beam_m == Approx(0.015806));
  CHECK(m.T_sensor_lidar(2, 3) == Approx(0.03618));
  CHECK_THROWS_AS(SensorModel::from_ouster_json_string("{not json"), IoError);
  CHECK_THROWS_WITH(SensorModel::from_ouster_json_string(R"({"beam_altitude_angles": [1]})"),
                    bvt::Contains("beam_azimuth_angles"));
  CHECK_THROWS_AS(SensorModel::from_ouster_json("/nonexistent/meta.json"), IoError);

  const std::filesystem::path real = std::filesystem::path(BEVSTRUCT_SHARED_DATA_DIR) / "ouster" / "OS-1-128_v2.3.0_1024x10.json";
  if (std::filesystem::exists(real)) {
    const auto r = SensorModel::from_ouster_json(real.string());
    CHECK(r.rows() == 128);
    CHECK(r.columns == 1024);
    BeamLut<float> lut(r);
    CHECK(lut.rows() == 128);
  } else {
    WARN("../shared/data absent: skipped the real Ouster metadata check");
  }
}

namespace {
// A 2.8 m room face at x = 4 with a 1 m door (lintel from 2.05 m) at |y| < 0.5,
// a 1.4 m cabinet in front of it at y in [2, 3], and a back wall at x = 8
// that the door shows; an OS1-64-like scan from (0, 0, 1.0), noise-free.
struct DoorScan {
  std::vector<Vec3f> pts;
  std::vector<float> range;
  sim::LidarConfig lidar = sim::LidarConfig::os1_64();
};
DoorScan door_scan() {
  sim::Scene s;
  s.ceiling_z_m = 2.8;
  s.add_wall(Segment2d(4.1, -6, 4.1, -0.5), 0.2, 0.0, 2.8);
  s.add_wall(Segment2d(4.1, -0.5, 4.1, 0.5), 0.2, 2.05, 2.8);  // the lintel
  s.add_wall(Segment2d(4.1, 0.5, 4.1, 6), 0.2, 0.0, 2.8);
  s.add_wall(Segment2d(8.1, -6, 8.1, 6), 0.2, 0.0, 2.8);
  s.add_box(Vec2d(3.5, 2.5), Vec2d(0.3, 0.5), 0.0, 0.0, 1.4, sim::PrimitiveKind::kOther);
  s.build_index();
  DoorScan d;
  d.lidar.range_noise_sigma_m = 0.0;
  d.lidar.dropout_prob = 0.0;
  sim::LidarSimulator lidar(d.lidar);
  const sim::SimFrame f = lidar(s, sim::level_pose(0, 0, 0, 1.0));
  for (const auto& p : f.points) d.pts.emplace_back(p.head<3>());
  d.range = f.range_m;
  return d;
}
// The wide band of a sensor 1.0 m up: [0.8, 2.6] m above the floor.
FlattenConfig door_band(bool overhang) {
  FlattenConfig c;
  c.z_min_m = -0.2;
  c.z_max_m = 1.6;
  c.overhang_filter = overhang;
  return c;
}
int count_in(const std::vector<Vec2f>& out, float x0, float x1, float y0, float y1) {
  return int(std::count_if(out.begin(), out.end(), [&](const Vec2f& p) {
    return p.x() >= x0 && p.x() <= x1 && p.y() >= y0 && p.y() <= y1;
  }));
}
}  // namespace

TEST_CASE("overhang filter: a door's lintel leaves the band, the wall, a wall behind a cabinet and the far wall stay",
          "[flatten]") {
  const DoorScan d = door_scan();
  std::vector<Vec2f> off, on;
  Flattener<float>(door_band(false)).run(std::span<const Vec3f>(d.pts), off);
  Flattener<float> fl(door_band(true));
  fl.run(std::span<const Vec3f>(d.pts), on);
  // Without the filter the lintel draws the wall across the door.
  CHECK(count_in(off, 3.9f, 4.3f, -0.4f, 0.4f) > 20);
  CHECK(count_in(on, 3.9f, 4.3f, -0.4f, 0.4f) == 0);
  // Everything else is kept, point for point: the wall on both sides of the
  // door, the wall above the cabinet (what is under it is nearer), the
  // cabinet's top board (its lowest return is at the band's bottom) and the
  // far wall seen through the door.
  for (const auto& [x0, x1, y0, y1] : {std::array<float, 4>{3.9f, 4.3f, -6.0f, -0.7f},
                                       std::array<float, 4>{3.9f, 4.3f, 0.7f, 1.9f},
                                       std::array<float, 4>{3.9f, 4.3f, 2.1f, 2.9f},
                                       std::array<float, 4>{3.1f, 3.9f, 1.9f, 3.1f},
                                       std::array<float, 4>{7.9f, 8.3f, -1.0f, 1.0f}}) {
    CAPTURE(x0, y0);
    const int n = count_in(off, x0, x1, y0, y1);
    CHECK(n > 10);
    CHECK(count_in(on, x0, x1, y0, y1) == n);
  }
  CHECK(off.size() - on.size() == std::size_t(count_in(off, 3.9f, 4.3f, -0.55f, 0.55f) -
                                               count_in(on, 3.9f, 4.3f, -0.55f, 0.55f)));
  // The range-image path drops the same points as the cloud path on the
  // same points (the simulator's own points differ from the table's by 1e-5 m,
  // which moves returns on a cell edge into the next cell).
  BeamLut<float> lut(d.lidar.model);
  std::vector<Vec3f> table_pts;
  Flattener<float>::unproject(lut, std::span<const float>(d.range), 1.0, table_pts);
  std::vector<Vec2f> img, cloud;
  fl.run_range_image(lut, std::span<const float>(d.range), lut.rows(), lut.cols(), 1.0, img);
  fl.run(std::span<const Vec3f>(table_pts), cloud);
  REQUIRE(img.size() == cloud.size());
  for (std::size_t i = 0; i < img.size(); ++i) REQUIRE((img[i] - cloud[i]).norm() < 1e-6f);
  CHECK(count_in(img, 3.9f, 4.3f, -0.4f, 0.4f) == 0);
  // A lintel whose lowest return is within overhang_clear_m of the band's
  // bottom is not tested: with the bottom at 1.9 m above the floor it stays.
  FlattenConfig high = door_band(true);
  high.z_min_m = 0.9;
  std::vector<Vec2f> kept;
  Flattener<float>(high).run(std::span<const Vec3f>(d.pts), kept);
  CHECK(count_in(kept, 3.9f, 4.3f, -0.4f, 0.4f) > 20);
  // Bad parameters are named.
  FlattenConfig bad = door_band(true);
  bad.overhang_gap_m = 0.0;
  CHECK_THROWS_WITH(Flattener<float>(bad), bvt::Contains("overhang_gap_m"));
  bad = door_band(true);
  bad.overhang_clear_m = -1.0;
  CHECK_THROWS_WITH(Flattener<float>(bad), bvt::Contains("overhang_clear_m"));
}

TEST_CASE("overhang filter: empty clouds, a lone lintel with nothing under it, and a cloud without the filter's cells",
          "[flatten]") {
  Flattener<float> fl(door_band(true));
  std::vector<Vec2f> out;
  std::vector<Vec3f> none;
  fl.run(std::span<const Vec3f>(none), out);
  CHECK(out.empty());
  // A return high in the band with no return under it in its direction: unknown, kept.
  std::vector<Vec3f> lone{{3.0f, 0.0f, 1.2f}, {3.0f, 0.01f, 1.3f}};
  fl.run(std::span<const Vec3f>(lone), out);
  CHECK(out.size() == 2);
  // The same with a return under it 2 m farther (seen through): dropped.
  lone.push_back({5.0f, 0.0f, 0.3f});
  fl.run(std::span<const Vec3f>(lone), out);
  REQUIRE(out.size() == 1);
  CHECK(out[0].x() == Approx(5.0f));
  // The first bin under it decides: the same surface again lower down (a
  // glass pane that the beam above passed) does not bring it back ...
  // (3.07 m: another cell, the same surface) ...
  lone.push_back({3.07f, 0.0f, -0.1f});
  fl.run(std::span<const Vec3f>(lone), out);
  CHECK(out.size() == 2);
  // ... and a nearer post between it and the far one keeps it.
  lone.push_back({2.0f, 0.0f, 0.5f});
  lone.push_back({2.0f, 0.0f, -0.1f});
  fl.run(std::span<const Vec3f>(lone), out);
  CHECK(out.size() == 6);
  lone.resize(3);
  // A return under it only 0.1 m farther (the same wall, a little slanted): kept.
  lone.back() = {3.1f, 0.0f, 0.3f};
  fl.run(std::span<const Vec3f>(lone), out);
  CHECK(out.size() == 3);
}

namespace {
// The overhang rule of flatten.hpp, by brute force over every return: the
// diamond-angle azimuth bins (1024) and tan-elevation bins (1/128 from −0.5),
// the cell's first band point (in input order) as its position.
int oracle_az(double x, double y) {
  double d;
  if (y >= 0)
    d = x >= 0 ? y / (x + y) : 1.0 - x / (-x + y);
  else
    d = x < 0 ? 2.0 - y / (-x - y) : 3.0 + x / (x - y);
  return std::clamp(int(d * 256.0), 0, 1023);
}
int oracle_el(double t) {
  const double v = std::floor((t + 0.5) * 128.0);
  return !(v >= 0.0) ? -1 : (v >= 192.0 ? 192 : int(v));
}
std::vector<Vec2d> oracle_overhang(const std::vector<Vec3d>& pts, const FlattenConfig& c) {
  std::map<std::uint64_t, std::vector<std::size_t>> cells;  // key → band indices, in input order
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Vec3d& p = pts[i];
    const double rr = p.x() * p.x() + p.y() * p.y();
    if (p.z() < c.z_min_m || p.z() > c.z_max_m || rr < c.min_range_m * c.min_range_m ||
        rr > c.max_range_m * c.max_range_m)
      continue;
    cells[grid_cell_key(p.x(), p.y(), 1.0 / c.vertical_cell_m)].push_back(i);
  }
  struct Bin {
    int az, el;
    double r;
  };
  std::vector<Bin> bins;  // every return's bins, once (the walk below still scans them all)
  for (const Vec3d& p : pts) {
    const double rp = std::hypot(p.x(), p.y());
    if (rp > 1e-6 && rp <= c.max_range_m) bins.push_back({oracle_az(p.x(), p.y()), oracle_el(p.z() / rp), double(float(rp))});
  }
  std::vector<Vec2d> out;
  for (const auto& [key, idx] : cells) {
    double lo = std::numeric_limits<double>::infinity();
    for (std::size_t i : idx) lo = std::min(lo, pts[i].z());
    const Vec3d& q = pts[idx.front()];
    const double r = std::hypot(q.x(), q.y());
    bool drop = false;
    if (lo >= c.z_min_m + c.overhang_clear_m && r > 1e-6) {
      const int az = oracle_az(q.x(), q.y());
      const int top = std::min(oracle_el(lo / r) - 1, 191), bottom = std::max(0, oracle_el(c.z_min_m / r));
      for (int e = top; e >= bottom; --e) {
        double n = std::numeric_limits<double>::infinity();
        for (const Bin& q : bins)
          if (q.el == e && (q.az == az || q.az == (az + 1) % 1024 || q.az == (az + 1023) % 1024)) n = std::min(n, q.r);
        if (!std::isfinite(n)) continue;
        if (n <= r - c.overhang_gap_m) break;
        if (n < r + c.overhang_gap_m) continue;
        drop = true;
        break;
      }
    }
    if (!drop)
      for (std::size_t i : idx) out.emplace_back(pts[i].x(), pts[i].y());
  }
  return out;
}
}  // namespace

TEST_CASE("overhang filter equals the brute-force rule on random scenes", "[flatten][property]") {
  FlattenConfig c;
  c.z_min_m = -0.5;
  c.z_max_m = 1.3;
  c.overhang_filter = true;
  Flattener<double> fl(c);
  std::vector<Vec2d> out;
  int dropped_total = 0, tested_scenes = 0;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    std::vector<Vec3d> pts;
    auto ray = [&](double th, double d, double z) { pts.emplace_back(d * std::cos(th), d * std::sin(th), z); };
    for (int k = 0; k < 25; ++k) {  // walls, lintels and posts at random bearings, with what lies behind them
      const double th = U(rng) * 6.283, d = 1.0 + 9.0 * U(rng), far = d + 0.1 + 6.0 * U(rng);
      const int kind = int(U(rng) * 3);
      for (int j = 0; j < 6; ++j) {
        const double t = th + (U(rng) - 0.5) * 0.01;
        for (double z = -0.9; z <= 1.6; z += 0.12) {
          const bool high = z > 0.4;
          if (kind == 0 || (kind == 1 && high) || (kind == 2 && !high && U(rng) < 0.5))
            ray(t, d + 0.02 * (U(rng) - 0.5), z);
          else
            ray(t, far, z * far / d);  // the beam went on
        }
      }
    }
    for (int k = 0; k < 300; ++k) ray(U(rng) * 6.283, 0.5 + 15 * U(rng), -1.0 + 3.0 * U(rng));
    fl.run(std::span<const Vec3d>(pts), out);
    std::vector<Vec2d> want = oracle_overhang(pts, c);
    auto less = [](const Vec2d& a, const Vec2d& b) { return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y()); };
    std::sort(out.begin(), out.end(), less);
    std::sort(want.begin(), want.end(), less);
    CAPTURE(seed);
    REQUIRE(out.size() == want.size());
    for (std::size_t i = 0; i < out.size(); ++i) REQUIRE(out[i] == want[i]);
    std::vector<Vec2d> plain;
    FlattenConfig off = c;
    off.overhang_filter = false;
    off.vertical_filter = true;  // the cell path with a filter that keeps everything
    off.min_vertical_span_m = 0.0;
    Flattener<double>(off).run(std::span<const Vec3d>(pts), plain);
    dropped_total += int(plain.size() - out.size());
    tested_scenes += plain.size() > out.size();
  }
  CHECK(tested_scenes == 12);  // every scene had lintels dropped ...
  CHECK(dropped_total > 100);  // ... and kept the rest exactly as the rule says
}
