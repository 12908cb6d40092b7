#pragma once
/// @file Beam tables of a spinning multi-beam LiDAR and the lookup table that
/// turns a range image into 3D points.
///
/// Range-image layout: rows = beams (row 0 = the highest beam in an Ouster
/// table), columns = measurement ids in the order the sensor fires them
/// (Ouster's "staggered" layout; column j has encoder angle θe = 2π(1 − j/W)).
/// Point of beam i, column j, range r (Ouster's published model):
///   θ = θe + θa_i,  φ = altitude_i,  n = lidar_origin_to_beam_origin
///   p_lidar = ((r − n) cos θ cos φ + n cos θe,  (r − n) sin θ cos φ + n sin θe,  (r − n) sin φ)
///   p_sensor = T_sensor_lidar · p_lidar
/// With n = 0 and no azimuth offsets this is the plain spherical model.

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// The intrinsics of a spinning LiDAR. Angles in radians, lengths in metres.
struct SensorModel {
  std::vector<double> altitude_rad;        ///< per-beam elevation [rad], rows entries
  std::vector<double> azimuth_offset_rad;  ///< per-beam azimuth offset θa [rad], rows entries
  int columns = 1024;                      ///< measurements per revolution
  double origin_to_beam_m = 0.0;           ///< lidar origin → beam origin [m]
  Eigen::Matrix4d T_sensor_lidar = Eigen::Matrix4d::Identity();  ///< lidar → sensor frame (metres)

  /// Number of beams (= range-image rows).
  int rows() const { return static_cast<int>(altitude_rad.size()); }

  /// Throws bevstruct::Error unless the tables are consistent and finite.
  void validate() const {
    BEVSTRUCT_CHECK(!altitude_rad.empty(), "SensorModel: the beam table is empty");
    BEVSTRUCT_CHECK(altitude_rad.size() == azimuth_offset_rad.size(),
                    "SensorModel: " << altitude_rad.size() << " beam altitudes but "
                                    << azimuth_offset_rad.size() << " azimuth offsets");
    BEVSTRUCT_CHECK(columns >= 1 && columns <= 65536,
                    "SensorModel.columns must be in [1, 65536], got " << columns);
    for (double a : altitude_rad)
      BEVSTRUCT_CHECK(std::isfinite(a) && std::abs(a) <= kPi<double> / 2,
                      "SensorModel: beam altitude " << a << " rad is not finite or outside [-pi/2, pi/2]");
    for (double a : azimuth_offset_rad)
      BEVSTRUCT_CHECK(std::isfinite(a), "SensorModel: beam azimuth offset is not finite");
    check_non_negative(origin_to_beam_m, "SensorModel.origin_to_beam_m");
    BEVSTRUCT_CHECK(T_sensor_lidar.allFinite(), "SensorModel.T_sensor_lidar must be finite");
  }

  /// A uniform N-beam model: `rows` beams spread evenly from vfov_max (row 0)
  /// down to vfov_min, `columns` azimuth steps, no offsets.
  static SensorModel uniform(int rows, int columns, double vfov_min_rad, double vfov_max_rad) {
    BEVSTRUCT_CHECK(rows >= 1 && rows <= 4096, "SensorModel.uniform: rows must be in [1, 4096], got " << rows);
    BEVSTRUCT_CHECK(std::isfinite(vfov_min_rad) && std::isfinite(vfov_max_rad) && vfov_min_rad <= vfov_max_rad,
                    "SensorModel.uniform: need finite vfov_min_rad <= vfov_max_rad, got ["
                        << vfov_min_rad << ", " << vfov_max_rad << "]");
    SensorModel m;
    m.columns = columns;
    m.altitude_rad.resize(rows);
    m.azimuth_offset_rad.assign(rows, 0.0);
    for (int i = 0; i < rows; ++i)
      m.altitude_rad[i] = rows == 1 ? 0.5 * (vfov_min_rad + vfov_max_rad)
                                    : vfov_max_rad - (vfov_max_rad - vfov_min_rad) * i / (rows - 1);
    m.validate();
    return m;
  }

  /// Parses Ouster sensor metadata (the JSON text): beam_altitude_angles and
  /// beam_azimuth_angles [deg], lidar_origin_to_beam_origin_mm,
  /// lidar_to_sensor_transform (16 numbers, row-major, translation in mm) and
  /// data_format.columns_per_frame (or lidar_mode "WxH"). Both the flat
  /// (firmware ≤ 2.x) and the nested ("beam_intrinsics") layouts are read.
  static SensorModel from_ouster_json_string(const std::string& text) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const std::exception& e) {
      throw IoError(std::string("Ouster metadata: invalid JSON: ") + e.what());
    }
    BEVSTRUCT_CHECK_IO(j.is_object(), "Ouster metadata: top level is not an object");
    const nlohmann::json& bi = j.contains("beam_intrinsics") ? j["beam_intrinsics"] : j;
    auto num_array = [](const nlohmann::json& o, const char* key) {
      BEVSTRUCT_CHECK_IO(o.contains(key) && o[key].is_array(), "Ouster metadata: missing array '" << key << "'");
      std::vector<double> v;
      for (const auto& x : o[key]) {
        BEVSTRUCT_CHECK_IO(x.is_number(), "Ouster metadata: '" << key << "' holds a non-number");
        v.push_back(x.get<double>());
      }
      return v;
    };
    SensorModel m;
    for (double d : num_array(bi, "beam_altitude_angles")) m.altitude_rad.push_back(deg2rad(d));
    for (double d : num_array(bi, "beam_azimuth_angles")) m.azimuth_offset_rad.push_back(-deg2rad(d));
    BEVSTRUCT_CHECK_IO(bi.contains("lidar_origin_to_beam_origin_mm") && bi["lidar_origin_to_beam_origin_mm"].is_number(),
                       "Ouster metadata: missing number 'lidar_origin_to_beam_origin_mm'");
    m.origin_to_beam_m = bi["lidar_origin_to_beam_origin_mm"].get<double>() * 1e-3;
    const nlohmann::json* cal = j.contains("lidar_intrinsics") ? &j["lidar_intrinsics"] : &j;
    if (cal->contains("lidar_to_sensor_transform")) {
      const auto t = num_array(*cal, "lidar_to_sensor_transform");
      BEVSTRUCT_CHECK_IO(t.size() == 16, "Ouster metadata: lidar_to_sensor_transform needs 16 numbers, has " << t.size());
      for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m.T_sensor_lidar(r, c) = t[r * 4 + c];
      m.T_sensor_lidar.block<3, 1>(0, 3) *= 1e-3;
    }
    const nlohmann::json* df = j.contains("data_format") ? &j["data_format"]
                               : (j.contains("config_params") ? &j["config_params"] : nullptr);
    if (df && df->contains("columns_per_frame") && (*df)["columns_per_frame"].is_number_integer()) {
      m.columns = (*df)["columns_per_frame"].get<int>();
    } else {
      const nlohmann::json& mode = j.contains("lidar_mode") ? j["lidar_mode"] : nlohmann::json();
      BEVSTRUCT_CHECK_IO(mode.is_string(), "Ouster metadata: neither data_format.columns_per_frame nor lidar_mode");
      m.columns = std::atoi(mode.get<std::string>().c_str());
    }
    try {
      m.validate();
    } catch (const Error& e) {
      throw IoError(std::string("Ouster metadata: ") + e.what());
    }
    return m;
  }

  /// Reads an Ouster metadata JSON file; throws bevstruct::IoError naming it.
  static SensorModel from_ouster_json(const std::string& path) {
    std::ifstream f(path);
    BEVSTRUCT_CHECK_IO(f.good(), "cannot open Ouster metadata file '" << path << "'");
    std::stringstream ss;
    ss << f.rdbuf();
    try {
      return from_ouster_json_string(ss.str());
    } catch (const IoError& e) {
      throw IoError(path + ": " + e.what());
    }
  }
};

/// Per-pixel lookup table: p = r·dir + offset, in the sensor frame.
/// Built once per sensor model; the hot path is then one FMA per coordinate.
template <class T = float>
class BeamLut {
 public:
  BeamLut() = default;
  explicit BeamLut(const SensorModel& m) { build(m); }

  /// (Re)builds the table for model m.
  void build(const SensorModel& m) {
    m.validate();
    rows_ = m.rows();
    cols_ = m.columns;
    const std::size_t n = std::size_t(rows_) * std::size_t(cols_);
    dir_.resize(n);
    off_.resize(n);
    const Eigen::Matrix3d R = m.T_sensor_lidar.block<3, 3>(0, 0);
    const Eigen::Vector3d t = m.T_sensor_lidar.block<3, 1>(0, 3);
    const double nb = m.origin_to_beam_m;
    for (int i = 0; i < rows_; ++i) {
      const double phi = m.altitude_rad[i];
      for (int jc = 0; jc < cols_; ++jc) {
        const double th_e = 2.0 * kPi<double> * (1.0 - double(jc) / cols_);
        const double th = th_e + m.azimuth_offset_rad[i];
        const Eigen::Vector3d d(std::cos(th) * std::cos(phi), std::sin(th) * std::cos(phi), std::sin(phi));
        // p = (r − n) d + n (cos θe, sin θe, 0) = r d + n ((cos θe, sin θe, 0) − d)
        const Eigen::Vector3d o = nb * (Eigen::Vector3d(std::cos(th_e), std::sin(th_e), 0.0) - d);
        const std::size_t k = std::size_t(i) * cols_ + jc;
        dir_[k] = (R * d).template cast<T>();
        off_[k] = (R * o + t).template cast<T>();
      }
    }
    max_tan_up_ = 0.0;
    for (const Vec3<T>& d : dir_) {
      const double h = std::hypot(double(d.x()), double(d.y()));
      if (h > 1e-9) max_tan_up_ = std::max(max_tan_up_, double(d.z()) / h);
    }
  }
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  const Vec3<T>& dir(std::size_t k) const { return dir_[k]; }
  const Vec3<T>& offset(std::size_t k) const { return off_[k]; }
  /// tan of the highest beam's elevation over the horizontal (of the stored
  /// directions, after T_sensor_lidar), at least 0: no beam looks up.
  double max_tan_up() const { return max_tan_up_; }

 private:
  int rows_ = 0, cols_ = 0;
  double max_tan_up_ = 0.0;
  std::vector<Vec3<T>> dir_, off_;
};

}  // namespace bevstruct
