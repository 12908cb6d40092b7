// Gravity compensation: levelling a tilted cloud and reducing SE(3) to SE(2).
#include "catch.hpp"
#include <Eigen/Geometry>
#include <random>

#include "bevstruct/cloud/level.hpp"

using namespace bevstruct;

template struct bevstruct::LevelledPose<float>;
template struct bevstruct::LevelledPose<double>;

namespace {
template <class T>
Mat4<T> pose(T roll, T pitch, T yaw, const Vec3<T>& t) {
  using AA = Eigen::AngleAxis<T>;
  Mat4<T> M = Mat4<T>::Identity();
  M.template topLeftCorner<3, 3>() =
      (AA(yaw, Vec3<T>::UnitZ()) * AA(pitch, Vec3<T>::UnitY()) * AA(roll, Vec3<T>::UnitX())).toRotationMatrix();
  M.template topRightCorner<3, 1>() = t;
  return M;
}
}  // namespace

TEMPLATE_TEST_CASE("level_pose recovers roll, pitch, yaw and the levelled cloud maps like the full pose", "[cloud][level]",
                   float, double) {
  using T = TestType;
  const T tol = std::is_same_v<T, float> ? T(2e-4) : T(1e-9);
  std::mt19937 rng(6);
  std::uniform_real_distribution<T> ua(T(-0.3), T(0.3)), uy(T(-3), T(3)), up(T(-5), T(5));
  for (int trial = 0; trial < 100; ++trial) {
    const T roll = ua(rng), pitch = ua(rng), yaw = uy(rng);
    const Vec3<T> t(up(rng), up(rng), T(0.8));
    const Mat4<T> M = pose(roll, pitch, yaw, t);
    const LevelledPose<T> L = level_pose<T>(M);
    REQUIRE(L.roll_rad == Approx(roll).margin(tol));
    REQUIRE(L.pitch_rad == Approx(pitch).margin(tol));
    REQUIRE(L.T_map_level.yaw_rad == Approx(yaw).margin(tol));
    REQUIRE(L.z_m == Approx(T(0.8)));
    // The levelled cloud: z is height above the sensor, xy maps through the SE(2) part.
    std::vector<Vec3<T>> pts, out;
    for (int k = 0; k < 20; ++k) pts.emplace_back(up(rng), up(rng), up(rng));
    level_points<T>(pts, L.R_level, out);
    REQUIRE(out.size() == pts.size());
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const Vec3<T> full = M.template topLeftCorner<3, 3>() * pts[k] + t;
      const Vec2<T> xy = L.T_map_level * Vec2<T>(out[k].x(), out[k].y());
      REQUIRE((xy - full.template head<2>()).norm() < T(50) * tol);
      REQUIRE(out[k].z() + t.z() == Approx(full.z()).margin(T(50) * tol));
    }
    // SE2::from_matrix4 agrees with the planar part.
    const SE2<T> s = SE2<T>::from_matrix4(M);
    REQUIRE(std::abs(angle_diff(s.yaw_rad, L.T_map_level.yaw_rad)) < tol);
  }
}

TEST_CASE("a tilted sensor sees a horizontal floor as horizontal after levelling", "[cloud][level]") {
  // Floor points at z = −0.7 below a sensor pitched by 10°: in the sensor frame
  // their z varies with x (the band would cut the floor); levelled it is flat.
  const Eigen::Matrix4d M = pose<double>(0.0, deg2rad(10.0), 0.5, Eigen::Vector3d(1, 2, 0.7));
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  std::vector<Eigen::Vector3d> floor_sensor, out;
  for (double x = -5; x <= 5; x += 1)
    for (double y = -5; y <= 5; y += 1) floor_sensor.push_back(R.transpose() * (Eigen::Vector3d(x, y, 0.0) - M.topRightCorner<3, 1>()));
  double zmin = 1e9, zmax = -1e9;
  for (const auto& p : floor_sensor) {
    zmin = std::min(zmin, p.z());
    zmax = std::max(zmax, p.z());
  }
  CHECK(zmax - zmin > 1.0);
  level_points<double>(floor_sensor, level_pose<double>(M).R_level, out);
  for (const auto& p : out) CHECK(p.z() == Approx(-0.7).margin(1e-9));
}

TEST_CASE("level_pose rejects matrices that are not rigid transforms", "[cloud][level][errors]") {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M(0, 0) = 2;
  CHECK_THROWS_WITH(level_pose<double>(M), bvt::Contains("orthonormal"));
  M = Eigen::Matrix4d::Identity();
  M(3, 0) = 1;
  CHECK_THROWS_WITH(level_pose<double>(M), bvt::Contains("last row"));
  M = Eigen::Matrix4d::Identity();
  M(0, 3) = std::nan("");
  CHECK_THROWS_AS(level_pose<double>(M), Error);
  std::vector<Eigen::Vector3d> bad = {Eigen::Vector3d(0, std::nan(""), 0)}, out;
  CHECK_THROWS_WITH(level_points<double>(bad, Eigen::Matrix3d::Identity(), out), bvt::Contains("point 0"));
}
