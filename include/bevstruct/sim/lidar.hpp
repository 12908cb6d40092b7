#pragma once
/// @file The simulated spinning LiDAR.
///
/// The simulator casts one ray per range-image pixel along the directions of
/// the project's BeamLut (cloud/sensor_model.hpp): pixel k of a sensor at
/// T_map_sensor has origin T·offset(k) and direction R·dir(k), and a range r
/// gives the sensor-frame point r·dir(k) + offset(k) — exactly what the
/// flatten stage computes from a range image, so the simulated range images
/// and point clouds are consistent with Flattener::run_range_image.
///
/// Measurement model per ray (seeded, reproducible per (seed, frame_index)):
///  - dropout: no return with probability dropout_prob;
///  - glass (see GlassOptics): a return from the pane with p_return, a
///    specular reflection with p_r(θ) (the ray continues mirrored in the pane
///    plane, z direction unchanged, and the measured range is the total path,
///    so the point appears *behind* the glass: the phantom), else the ray
///    passes; at most max_glass_events such events per ray;
///  - range noise: r ← r + N(0, σ²);
///  - returns outside [min_range_m, max_range_m] are dropped (range 0).
/// Intensity = 100·reflectivity·(0.2 + 0.8|cos θ|), θ the incidence angle.

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "bevstruct/cloud/sensor_model.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/sim/scene.hpp"

namespace bevstruct::sim {

namespace detail {
/// A small seeded generator (SplitMix64, Steele et al. 2014): one 64-bit
/// state, no rejection, much cheaper per ray than mt19937_64 + <random>.
struct SplitMix64 {
  std::uint64_t state = 0;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }
  /// Standard normal (Box–Muller; the second value is kept for the next call).
  double normal() {
    if (have_spare) {
      have_spare = false;
      return spare;
    }
    const double u1 = 1.0 - uniform(), u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare = r * std::sin(2 * kPi<double> * u2);
    have_spare = true;
    return r * std::cos(2 * kPi<double> * u2);
  }
  double spare = 0;
  bool have_spare = false;
};
}  // namespace detail

/// Per-ray flags of a simulated return (bits of SimFrame::flags).
enum SimRayFlag : std::uint8_t {
  kRayReflected = 1,    ///< the point is a phantom: the ray was mirrored by glass
  kRayGlassReturn = 2,  ///< the point lies on a glass pane
  kRayThroughGlass = 4, ///< the ray passed through at least one pane first
  kRayDropped = 8,      ///< a return existed but was dropped (dropout or range limits)
};

/// Sensor and measurement model of the simulated LiDAR.
struct LidarConfig {
  SensorModel model = SensorModel::uniform(64, 1024, -0.19635, 0.19635);  ///< beam table (default OS2-64-like)
  double min_range_m = 0.3;            ///< closer returns are dropped [m]
  double max_range_m = 100.0;          ///< farther returns are dropped [m]
  double range_noise_sigma_m = 0.02;   ///< Gaussian ranging noise σ [m] (Ouster OS2 ≈ 0.02)
  double dropout_prob = 0.0;           ///< probability that a valid return is lost [0, 1)
  double mount_height_m = 0.7;         ///< sensor height above the floor used by trajectories [m]
  int max_glass_events = 3;            ///< glass interactions followed per ray (≥ 0)
  bool use_grid = true;                ///< false = test every prism per ray (benchmark/oracle only)
  std::uint64_t seed = 0;              ///< seeds the noise; the same (seed, frame) gives the same scan

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    model.validate();
    check_non_negative(min_range_m, "LidarConfig.min_range_m");
    check_positive(max_range_m, "LidarConfig.max_range_m");
    BEVSTRUCT_CHECK(min_range_m < max_range_m, "LidarConfig: min_range_m (" << min_range_m
                                                                            << ") must be < max_range_m (" << max_range_m << ")");
    check_non_negative(range_noise_sigma_m, "LidarConfig.range_noise_sigma_m");
    BEVSTRUCT_CHECK(range_noise_sigma_m <= 1.0, "LidarConfig.range_noise_sigma_m must be <= 1 m, got " << range_noise_sigma_m);
    BEVSTRUCT_CHECK(dropout_prob >= 0 && dropout_prob < 1, "LidarConfig.dropout_prob must be in [0, 1), got " << dropout_prob);
    check_non_negative(mount_height_m, "LidarConfig.mount_height_m");
    BEVSTRUCT_CHECK(max_glass_events >= 0 && max_glass_events <= 16,
                    "LidarConfig.max_glass_events must be in [0, 16], got " << max_glass_events);
  }

  /// Ouster OS2 with `beams` uniform beams over 22.5° (±11.25°), `columns`
  /// azimuth steps, 0.5–120 m, σ = 2 cm, 1 % dropout.
  static LidarConfig os2(int beams, int columns = 1024) {
    LidarConfig c;
    const double half = 11.25 * kPi<double> / 180.0;
    c.model = SensorModel::uniform(beams, columns, -half, half);
    c.min_range_m = 0.5;
    c.max_range_m = 120.0;
    c.range_noise_sigma_m = 0.02;
    c.dropout_prob = 0.01;
    return c;
  }
  static LidarConfig os2_32() { return os2(32); }    ///< OS2-32: 32 × 1024
  static LidarConfig os2_64() { return os2(64); }    ///< OS2-64: 64 × 1024
  static LidarConfig os2_128() { return os2(128); }  ///< OS2-128: 128 × 1024
  /// A planar 2D laser scanner (one beam at 0°, 1440 steps = 0.25°, 0.1–30 m, σ = 1 cm).
  static LidarConfig laser_2d() {
    LidarConfig c;
    c.model = SensorModel::uniform(1, 1440, 0.0, 0.0);
    c.min_range_m = 0.1;
    c.max_range_m = 30.0;
    c.range_noise_sigma_m = 0.01;
    c.dropout_prob = 0.005;
    return c;
  }
  /// A spinning LiDAR with `beams` uniform beams over [lo, hi] [deg] and 1024
  /// azimuth steps; the rest as os2() but 0.5–100 m.
  static LidarConfig spinning(int beams, double lo_deg, double hi_deg) {
    LidarConfig c = os2(beams);
    c.model = SensorModel::uniform(beams, 1024, lo_deg * kPi<double> / 180.0, hi_deg * kPi<double> / 180.0);
    c.max_range_m = 100.0;
    return c;
  }
  static LidarConfig vlp16() { return spinning(16, -15.0, 15.0); }   ///< Velodyne VLP-16-like: 16 beams, ±15°
  static LidarConfig os1_64() { return spinning(64, -22.5, 22.5); }  ///< Ouster OS1-64-like: 64 beams, ±22.5°
  /// Preset by name: "os2-32", "os2-64", "os2-128", "vlp16", "os1-64", "laser-2d" (also "2d").
  static LidarConfig preset(const std::string& name) {
    if (name == "os2-32") return os2_32();
    if (name == "os2-64") return os2_64();
    if (name == "os2-128") return os2_128();
    if (name == "vlp16") return vlp16();
    if (name == "os1-64") return os1_64();
    if (name == "laser-2d" || name == "2d") return laser_2d();
    BEVSTRUCT_CHECK(false, "unknown sensor preset '" << name
                                                     << "' (expected os2-32, os2-64, os2-128, vlp16, os1-64 or laser-2d)");
    return {};
  }
};

/// One simulated scan. Range-image arrays are rows × cols, row-major, in the
/// BeamLut order (row 0 = the highest beam). `points` holds the returns only.
struct SimFrame {
  int rows = 0;                          ///< beams
  int cols = 0;                          ///< columns
  std::vector<float> range_m;            ///< measured range [m], 0 = no return
  std::vector<float> intensity;          ///< intensity of the return, 0 = none
  std::vector<std::int32_t> prism;       ///< prism that produced the return (−1 none/floor/ceiling/pedestrian)
  std::vector<std::int32_t> face;        ///< global face that produced it (−1: none, cap, disc, plane)
  std::vector<std::uint8_t> surface;     ///< HitSurface of that surface (also set for dropped returns)
  std::vector<std::uint8_t> flags;       ///< SimRayFlag bits
  std::vector<Eigen::Vector4f> points;   ///< (x, y, z, intensity), sensor frame, one per return
  std::vector<std::int32_t> point_pixel; ///< range-image index of each point
  std::vector<Eigen::Vector3f> points_true;  ///< the noise-free hit of each point (sensor frame)
  double time_s = 0;                     ///< simulation time of the scan [s]

  /// Number of returns.
  std::size_t size() const { return points.size(); }
};

/// The simulator: a value type holding its beam table, caster and RNG.
class LidarSimulator {
 public:
  LidarSimulator() : LidarSimulator(LidarConfig{}) {}
  explicit LidarSimulator(const LidarConfig& cfg) : cfg_(cfg) {
    cfg_.validate();
    lut_.build(cfg_.model);
  }
  const LidarConfig& config() const { return cfg_; }  ///< the configuration

  /// Changes the measurement model without rebuilding the beam table.
  void set_measurement(double range_noise_sigma_m, double dropout_prob, std::uint64_t seed) {
    LidarConfig c = cfg_;
    c.range_noise_sigma_m = range_noise_sigma_m;
    c.dropout_prob = dropout_prob;
    c.seed = seed;
    c.validate();
    cfg_ = c;
  }
  const BeamLut<double>& lut() const { return lut_; }  ///< the ray directions (sensor frame)

  /// Simulates one scan of `scene` (indexed) from T_map_sensor at time_s;
  /// frame_index seeds the noise together with config().seed. `out` is reused.
  void run(const Scene& scene, const Eigen::Matrix4d& T_map_sensor, double time_s, std::uint64_t frame_index,
           SimFrame& out) {
    BEVSTRUCT_CHECK(T_map_sensor.allFinite(), "LidarSimulator.run: T_map_sensor must be finite");
    BEVSTRUCT_CHECK(std::isfinite(time_s), "LidarSimulator.run: time_s must be finite");
    if (bound_ != &scene || bound_prisms_ != scene.prisms().size()) {
      caster_.reset(scene);
      bound_ = &scene;
      bound_prisms_ = scene.prisms().size();
    }
    caster_.set_time(time_s);
    rng_ = detail::SplitMix64{splitmix(cfg_.seed * 0x9E3779B97F4A7C15ULL ^ splitmix(frame_index + 0x1234567ULL))};
    const int R = lut_.rows(), C = lut_.cols();
    const std::size_t n = std::size_t(R) * C;
    out.rows = R;
    out.cols = C;
    out.time_s = time_s;
    out.range_m.assign(n, 0.f);
    out.intensity.assign(n, 0.f);
    out.prism.assign(n, -1);
    out.face.assign(n, -1);
    out.surface.assign(n, 0);
    out.flags.assign(n, 0);
    out.points.clear();
    out.point_pixel.clear();
    out.points_true.clear();
    const Eigen::Matrix3d Rm = T_map_sensor.block<3, 3>(0, 0);
    const Eigen::Vector3d tm = T_map_sensor.block<3, 1>(0, 3);
    for (std::size_t k = 0; k < n; ++k) {
      const Eigen::Vector3d d_s = lut_.dir(k);
      const Eigen::Vector3d o = Rm * lut_.offset(k) + tm;
      Eigen::Vector3d d = Rm * d_s;
      double r_total = 0;  // path already travelled before the current segment
      Eigen::Vector3d p = o;
      int ignore[16];
      int n_ignore = 0;
      std::uint8_t fl = 0;
      bool have = false;
      float inten = 0;
      int events = 0;
      for (;;) {
        const RayHit h = caster_.cast(p, d, 1e-9, cfg_.max_range_m - r_total + 1.0,
                                      std::span<const int>(ignore, std::size_t(n_ignore)), cfg_.use_grid);
        if (!h.hit()) break;
        const double cos_i = std::abs(h.normal.dot(d));
        const bool glass = h.prism >= 0 && h.surface != HitSurface::kPedestrian &&
                           scene.prisms()[h.prism].material == Material::kGlass;
        if (glass && events < cfg_.max_glass_events) {
          const GlassOptics& g = scene.prisms()[h.prism].glass;
          const double u = rng_.uniform();
          ++events;
          if (u < g.return_prob) {
            fl |= kRayGlassReturn;
          } else if (u < g.return_prob + g.reflect_prob(cos_i)) {
            // Mirror the direction in the pane's vertical plane.
            const Eigen::Vector3d nn(h.normal.x(), h.normal.y(), 0.0);
            r_total += h.t;
            p = p + h.t * d;
            d = d - 2.0 * d.dot(nn) * nn;
            fl |= kRayReflected;
            n_ignore = 0;
            ignore[n_ignore++] = h.prism;
            continue;
          } else {
            r_total += h.t;
            p = p + h.t * d;
            fl |= kRayThroughGlass;
            if (n_ignore < 16) ignore[n_ignore++] = h.prism;
            continue;
          }
        }
        // The surface that produced the return (a mirrored one for a phantom).
        out.surface[k] = std::uint8_t(h.surface);
        out.prism[k] = h.surface == HitSurface::kPedestrian ? -1 : h.prism;
        out.face[k] = h.face;
        r_total += h.t;
        const float refl = h.surface == HitSurface::kPedestrian ? 0.4f
                           : h.prism >= 0                       ? scene.prisms()[h.prism].reflectivity
                                                                : 0.3f;
        inten = float(100.0 * refl * (0.2 + 0.8 * cos_i));
        have = true;
        break;
      }
      if (!have) {
        out.flags[k] = fl;
        continue;
      }
      const double r = r_total + (cfg_.range_noise_sigma_m > 0 ? cfg_.range_noise_sigma_m * rng_.normal() : 0.0);
      if ((cfg_.dropout_prob > 0 && rng_.uniform() < cfg_.dropout_prob) || r < cfg_.min_range_m || r > cfg_.max_range_m) {
        out.flags[k] = fl | kRayDropped;
        continue;
      }
      out.flags[k] = fl;
      out.range_m[k] = float(r);
      out.intensity[k] = inten;
      const Eigen::Vector3d ps = r * d_s + lut_.offset(k);
      out.points.emplace_back(float(ps.x()), float(ps.y()), float(ps.z()), inten);
      out.point_pixel.push_back(std::int32_t(k));
      out.points_true.push_back((r_total * d_s + lut_.offset(k)).cast<float>());
    }
  }

  /// Convenience overload returning a new frame.
  SimFrame operator()(const Scene& scene, const Eigen::Matrix4d& T_map_sensor, double time_s = 0.0,
                      std::uint64_t frame_index = 0) {
    SimFrame f;
    run(scene, T_map_sensor, time_s, frame_index, f);
    return f;
  }

 private:
  static std::uint64_t splitmix(std::uint64_t x) {
    x += 0x9E3779B97F4A7C15ULL;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
    return x ^ (x >> 31);
  }

  LidarConfig cfg_;
  BeamLut<double> lut_;
  RayCaster caster_;
  const Scene* bound_ = nullptr;
  std::size_t bound_prisms_ = 0;
  detail::SplitMix64 rng_;
};

}  // namespace bevstruct::sim
