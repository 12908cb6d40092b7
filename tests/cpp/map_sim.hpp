#pragma once
// A small floor-plan simulator for the global-fusion tests and benchmark:
// it turns a known floor plan and trajectory into the noisy per-frame
// LocalFusionResults that local fusion would hand over. Visible parts are
// found by sampling each wall and casting a ray from the sensor to every
// sample against all walls and columns (plain brute force: this is the
// ground-truth side, it is not the code under test).
#include <cmath>
#include <random>
#include <vector>

#include "bevstruct/fusion/local_types.hpp"
#include "bevstruct/geometry/geometry.hpp"
#include "bevstruct/map/visibility.hpp"

namespace mapsim {
using namespace bevstruct;

struct World {
  std::vector<Segment2d> walls;
  std::vector<Circle2d> columns;
};

struct Noise {
  double sigma_r = 0.02;      // perpendicular shift at the midpoint [m]
  double sigma_a = 0.008;     // rotation about the midpoint [rad]
  double sigma_e = 0.05;      // endpoint slide [m]
  double sigma_c = 0.03;      // column centre [m]
  double sigma_cr = 0.01;     // column radius [m]
  double pose_xy = 0.0;       // pose noise fed to the mapper [m]
  double pose_yaw = 0.0;      // [rad]
};

struct SensorSpec {
  double range_m = 15.0;
  double sample_m = 0.05;
  double min_piece_m = 0.6;
  double max_incidence = deg2rad(70.0);
};

inline bool ray_blocked(const Vec2d& s, const Vec2d& p, const World& w, int self) {
  const Vec2d u = p - s;
  const double L = u.norm();
  auto cross = [](const Vec2d& a, const Vec2d& b) { return a.x() * b.y() - a.y() * b.x(); };
  for (int k = 0; k < int(w.walls.size()); ++k) {
    if (k == self) continue;
    const Vec2d a = w.walls[k].p1 - s, e = w.walls[k].p2 - w.walls[k].p1;
    const double den = cross(u, e);
    if (std::abs(den) < 1e-12) continue;
    const double t = cross(a, e) / den, v = cross(a, u) / den;
    if (t > 1e-6 && t < 1 - 1e-3 / L && v >= 0 && v <= 1) return true;
  }
  for (const auto& c : w.columns) {
    const Vec2d dir = u / L;
    const double r = bevstruct::detail::ray_circle(dir, c.center_m - s, c.radius_m);
    if (r < L - 1e-3) return true;
  }
  return false;
}

/// Visible pieces of wall k from sensor position s (map frame).
inline std::vector<Segment2d> visible_pieces(const World& w, int k, const Vec2d& s, const SensorSpec& spec) {
  std::vector<Segment2d> out;
  const Segment2d& seg = w.walls[k];
  const double L = seg.length();
  const int n = std::max(2, int(std::ceil(L / spec.sample_m)) + 1);
  const Vec2d d = seg.direction(), nrm(d.y(), -d.x());
  int run_start = -1;
  for (int i = 0; i <= n; ++i) {
    bool vis = false;
    Vec2d p;
    if (i < n) {
      p = seg.p1 + (L * i / (n - 1)) * d;
      const Vec2d u = p - s;
      const double r = u.norm();
      if (r > 0.3 && r <= spec.range_m && std::abs(nrm.dot(u / r)) >= std::cos(spec.max_incidence))
        vis = !ray_blocked(s, p, w, k);
    }
    if (vis && run_start < 0) run_start = i;
    if (!vis && run_start >= 0) {
      const Vec2d a = seg.p1 + (L * run_start / (n - 1)) * d, b = seg.p1 + (L * (i - 1) / (n - 1)) * d;
      if ((b - a).norm() >= spec.min_piece_m) out.emplace_back(a, b);
      run_start = -1;
    }
  }
  return out;
}

/// One frame's local fusion output (sensor frame) with noise; `truth_of_wall`
/// gets the world index of each local wall.
inline LocalFusionResult observe(const World& w, const SE2d& T_map_sensor, const SensorSpec& spec, const Noise& nz,
                                 std::mt19937& rng, std::vector<int>* truth_of_wall = nullptr) {
  std::normal_distribution<double> N01(0.0, 1.0);
  LocalFusionResult res;
  const SE2d T_sensor_map = T_map_sensor.inverse();
  const Vec2d s = T_map_sensor.translation();
  for (int k = 0; k < int(w.walls.size()); ++k)
    for (const Segment2d& piece : visible_pieces(w, k, s, spec)) {
      Segment2d e = transform(T_sensor_map, piece);
      const Vec2d mid = e.midpoint();
      const Vec2d dir = e.direction(), nrm(dir.y(), -dir.x());
      const double half = 0.5 * e.length();
      const double da = nz.sigma_a * N01(rng), dr = nz.sigma_r * N01(rng);
      const Vec2d t2(std::cos(da) * dir.x() - std::sin(da) * dir.y(), std::sin(da) * dir.x() + std::cos(da) * dir.y());
      const Vec2d m2 = mid + dr * nrm;
      const Vec2d p1 = m2 - (half + nz.sigma_e * N01(rng)) * t2;
      const Vec2d p2 = m2 + (half + nz.sigma_e * N01(rng)) * t2;
      LocalWall lw;
      lw.line = PolarSegmentd::from_segment(Segment2d(p1, p2));
      lw.total_length_m = lw.line.length();
      res.walls.push_back(lw);
      if (truth_of_wall) truth_of_wall->push_back(k);
    }
  for (const auto& c : w.columns) {
    const Vec2d u = c.center_m - s;
    const double r = u.norm();
    if (r > spec.range_m || r < c.radius_m + 0.3) continue;
    const Vec2d front = c.center_m - c.radius_m * u / r;
    World others = w;
    others.columns.clear();
    if (ray_blocked(s, front, others, -1)) continue;
    LocalColumn lc;
    lc.center_m = T_sensor_map * c.center_m + Vec2d(nz.sigma_c * N01(rng), nz.sigma_c * N01(rng));
    lc.radius_m = std::max(0.05, c.radius_m + nz.sigma_cr * N01(rng));
    res.columns.push_back(lc);
  }
  return res;
}

/// The pose handed to the mapper: the true pose plus optional noise.
inline SE2d noisy_pose(const SE2d& T, const Noise& nz, std::mt19937& rng) {
  if (nz.pose_xy == 0 && nz.pose_yaw == 0) return T;
  std::normal_distribution<double> N01(0.0, 1.0);
  return SE2d(T.x_m + nz.pose_xy * N01(rng), T.y_m + nz.pose_xy * N01(rng), T.yaw_rad + nz.pose_yaw * N01(rng));
}

/// A building: a 20 × 12 m outer wall, a wall at y = 6 with two doors, a wall
/// at x = 12 between the two upper rooms, and two columns.
inline World building() {
  World w;
  w.walls = {{0, 0, 20, 0},   {20, 0, 20, 12}, {20, 12, 0, 12}, {0, 12, 0, 0},   {0, 6, 4, 6},
             {5.5, 6, 15, 6}, {16.5, 6, 20, 6}, {12, 6, 12, 12}};
  w.columns = {{Vec2d(8, 3), 0.3}, {Vec2d(9, 9), 0.25}};
  return w;
}

/// A walk through all three rooms of building() at `step_m` per frame, back to the start.
inline std::vector<SE2d> building_walk(double step_m = 0.15) {
  const std::vector<Vec2d> way = {{2, 3},    {18, 3},    {15.75, 3}, {15.75, 9}, {18, 10}, {15.75, 9},
                                  {15.75, 3}, {4.75, 3}, {4.75, 9},  {10, 10},  {2, 9},   {4.75, 9},
                                  {4.75, 3},  {2, 3}};
  std::vector<SE2d> poses;
  for (std::size_t i = 0; i + 1 < way.size(); ++i) {
    const Vec2d a = way[i], b = way[i + 1];
    const int n = std::max(1, int(std::ceil((b - a).norm() / step_m)));
    const double yaw = std::atan2(b.y() - a.y(), b.x() - a.x());
    for (int k = 0; k < n; ++k) {
      const Vec2d p = a + (b - a) * (double(k) / n);
      poses.emplace_back(p.x(), p.y(), yaw);
    }
  }
  return poses;
}

/// True when a map segment lies on ground-truth wall g (angle, offset, overlap).
inline bool matches_truth(const Segment2d& m, const Segment2d& g, double max_angle = deg2rad(5.0),
                          double max_offset = 0.25, double min_overlap = 0.5) {
  if (line_angle_diff(m, g) > max_angle) return false;
  const PolarSegmentd pg = PolarSegmentd::from_segment(g);
  if (point_line_distance(m.midpoint(), pg) > max_offset) return false;
  double a = pg.project(m.p1), b = pg.project(m.p2);
  if (a > b) std::swap(a, b);
  const double inter = std::min(b, pg.d2) - std::max(a, pg.d1);
  return inter > min_overlap * std::min(b - a, pg.length());
}

}  // namespace mapsim
