#pragma once
/// @file The simulator's scene: extruded prisms (walls, columns, furniture,
/// cars), moving pedestrians, a floor and a ceiling, with a 2D acceleration
/// grid and a ray caster.
///
/// Geometry (map frame, metres, z up, floor at z = floor_z_m):
///  - every static object is a *prism*: a 2D footprint (a convex polygon or a
///    disc) extruded over [z_min_m, z_max_m];
///  - a convex polygon is stored as its edges ("faces") with outward unit
///    normals n_k and offsets c_k, so the inside is {x : n_k·x ≤ c_k ∀k};
///  - pedestrians are vertical cylinders that move back and forth along a
///    segment (position is a triangle wave of time);
///  - the floor and the ceiling are infinite horizontal planes.
///
/// Ray casting. A ray is o + t·d with |d| = 1 and t ≥ 0 (so t is the range).
/// Because the scene is extruded, a ray meets a prism where the 2D ray
/// (o_xy + t·d_xy) is inside the footprint, t ∈ [t_in, t_out] (Cyrus–Beck
/// clipping for polygons, a quadratic for discs), *and* z(t) = o_z + t·d_z is
/// inside [z_min, z_max], t ∈ [t_z0, t_z1]. The first hit is
///   t_hit = max(t_in, t_z0)  if  t_hit ≤ min(t_out, t_z1),
/// on a side face when t_hit = t_in, on the top/bottom cap otherwise.
/// The 2D grid (cells of `cell_m`) stores, per cell, every prism whose
/// footprint's bounding box overlaps the cell; the caster walks the cells the
/// 2D ray crosses (Amanatides–Woo DDA) and stops as soon as the best hit is
/// closer than the next cell boundary. A per-prism mailbox avoids re-testing a
/// prism that spans several cells.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct::sim {

/// What a prism is made of.
enum class Material : std::uint8_t {
  kOpaque = 0,  ///< every ray that reaches it returns
  kGlass = 1,   ///< most rays pass, some return, some reflect specularly (see GlassOptics)
};

/// What a prism represents (drives the ground truth and the training labels).
enum class PrimitiveKind : std::uint8_t {
  kWall = 0,       ///< structure: its visible faces are ground-truth walls
  kColumn = 1,     ///< structure: a ground-truth column
  kFurniture = 2,  ///< clutter (desks, shelves, equipment)
  kVehicle = 3,    ///< clutter (parked cars)
  kOther = 4,      ///< anything else (lintels, mullions, ramps); never ground truth
};

/// Optics of a glass pane. The reflection probability follows Schlick's
/// approximation of Fresnel: p_r(θ) = p0 + (p90 − p0)(1 − cos θ)^5, θ the
/// incidence angle; a ray returns from the pane with p_return, is reflected
/// with p_r, and passes otherwise.
struct GlassOptics {
  double return_prob = 0.06;            ///< probability of a return from the pane [0, 1]
  double reflect_prob_normal = 0.10;    ///< specular reflection probability at normal incidence [0, 1]
  double reflect_prob_grazing = 0.85;   ///< ... at grazing incidence [0, 1]

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(return_prob >= 0 && return_prob <= 1, "GlassOptics.return_prob must be in [0, 1], got " << return_prob);
    BEVSTRUCT_CHECK(reflect_prob_normal >= 0 && reflect_prob_normal <= 1,
                    "GlassOptics.reflect_prob_normal must be in [0, 1], got " << reflect_prob_normal);
    BEVSTRUCT_CHECK(reflect_prob_grazing >= 0 && reflect_prob_grazing <= 1,
                    "GlassOptics.reflect_prob_grazing must be in [0, 1], got " << reflect_prob_grazing);
    BEVSTRUCT_CHECK(return_prob + std::max(reflect_prob_normal, reflect_prob_grazing) <= 1.0 + 1e-12,
                    "GlassOptics: return_prob + reflect_prob must be <= 1");
  }
  /// Reflection probability at |cos θ| = cos_incidence.
  double reflect_prob(double cos_incidence) const {
    const double m = 1.0 - std::clamp(std::abs(cos_incidence), 0.0, 1.0);
    const double m2 = m * m;
    return reflect_prob_normal + (reflect_prob_grazing - reflect_prob_normal) * m2 * m2 * m;
  }
};

/// One face (side) of a polygonal prism: the edge a → b with outward unit
/// normal n (n·x ≤ offset inside). Invariant: n = normalize(rot−90(b − a)).
struct Face {
  Vec2d a = Vec2d::Zero();       ///< first vertex [m]
  Vec2d b = Vec2d::Zero();       ///< second vertex [m]
  Vec2d normal = Vec2d::Zero();  ///< outward unit normal
  double offset = 0;             ///< n·a = n·b [m]
  std::uint32_t prism = 0;       ///< owning prism index
};

/// An extruded primitive. Footprint: a disc (round) or a convex polygon whose
/// faces are Scene::faces()[face_begin, face_begin + face_count).
struct Prism {
  PrimitiveKind kind = PrimitiveKind::kWall;  ///< what it represents
  Material material = Material::kOpaque;      ///< optics
  bool round = false;                         ///< disc footprint (else polygon)
  Vec2d center = Vec2d::Zero();               ///< disc centre, or polygon centroid [m]
  double radius_m = 0;                        ///< disc radius, or circumradius of the polygon [m]
  std::uint32_t face_begin = 0;               ///< first face (polygons)
  std::uint32_t face_count = 0;               ///< number of faces (0 for discs)
  double z_min_m = 0;                         ///< bottom [m], map frame
  double z_max_m = 0;                         ///< top [m], map frame, > z_min_m
  float reflectivity = 0.5f;                  ///< diffuse reflectivity in (0, 1], scales the intensity
  GlassOptics glass{};                        ///< used when material == kGlass
  int source_id = -1;                         ///< the caller's tag (e.g. wall index of a FloorPlan)
  Vec2d bbox_min = Vec2d::Zero();             ///< footprint bounding box [m]
  Vec2d bbox_max = Vec2d::Zero();             ///< footprint bounding box [m]
};

/// A pedestrian: a vertical cylinder walking back and forth from a_m to b_m.
/// Position(t) = a + (b − a)·tri(s/L), s = (speed·t + phase·2L) mod 2L,
/// tri(u) = u for u ≤ 1 and 2 − u after (L = |b − a|).
struct Pedestrian {
  Vec2d a_m = Vec2d::Zero();  ///< one end of the walk [m]
  Vec2d b_m = Vec2d::Zero();  ///< the other end [m]
  double speed_mps = 1.2;     ///< walking speed [m/s], ≥ 0
  double phase = 0;           ///< start position as a fraction of the round trip [0, 1)
  double radius_m = 0.22;     ///< body radius [m], > 0
  double height_m = 1.75;     ///< height above the floor [m], > 0

  /// Centre at time t_s [s].
  Vec2d position_at(double t_s) const {
    const double L = (b_m - a_m).norm();
    if (L <= 0) return a_m;
    const double s = std::fmod(speed_mps * t_s + phase * 2 * L, 2 * L);
    const double u = (s < 0 ? s + 2 * L : s) / L;
    return a_m + (b_m - a_m) * (u <= 1 ? u : 2 - u);
  }
};

/// Where a ray ended.
enum class HitSurface : std::uint8_t {
  kNone = 0,        ///< nothing within range
  kSide = 1,        ///< a side face of a prism (polygon face or disc wall)
  kCap = 2,         ///< the top or bottom of a prism
  kFloor = 3,       ///< the floor plane
  kCeiling = 4,     ///< the ceiling plane
  kPedestrian = 5,  ///< a pedestrian
};

/// The first intersection along a ray.
struct RayHit {
  double t = std::numeric_limits<double>::infinity();  ///< range [m]
  int prism = -1;                                     ///< prism index, or pedestrian index for kPedestrian
  int face = -1;                                      ///< global face index for a polygon side, else −1
  HitSurface surface = HitSurface::kNone;             ///< what was hit
  Vec3d normal = Vec3d::Zero();                       ///< unit surface normal, facing the ray's origin side
  bool hit() const { return surface != HitSurface::kNone; }
};

namespace detail {
// 2D ray/convex polygon clip: returns false on a miss, else the parameter
// interval inside [t_in, t_out] and the face the ray enters through.
inline bool clip_polygon(const Face* faces, std::uint32_t n, double ox, double oy, double dx, double dy, double& t_in,
                         double& t_out, int& entry) {
  t_in = -std::numeric_limits<double>::infinity();
  t_out = std::numeric_limits<double>::infinity();
  entry = -1;
  for (std::uint32_t k = 0; k < n; ++k) {
    const Face& f = faces[k];
    const double den = f.normal.x() * dx + f.normal.y() * dy;
    const double num = f.offset - (f.normal.x() * ox + f.normal.y() * oy);
    if (den == 0.0) {
      if (num < 0.0) return false;
      continue;
    }
    const double t = num / den;
    if (den < 0.0) {
      if (t > t_in) {
        t_in = t;
        entry = int(k);
      }
    } else if (t < t_out) {
      t_out = t;
    }
    if (t_in > t_out) return false;
  }
  return true;
}
// 2D ray/disc: |o + t d − c|² = r². d_xy need not be unit.
inline bool clip_disc(double cx, double cy, double r, double ox, double oy, double dx, double dy, double& t_in,
                      double& t_out) {
  const double a = dx * dx + dy * dy;
  const double fx = ox - cx, fy = oy - cy;
  const double c = fx * fx + fy * fy - r * r;
  if (a <= 0.0) {  // vertical ray: inside for all t or never
    if (c > 0) return false;
    t_in = -std::numeric_limits<double>::infinity();
    t_out = std::numeric_limits<double>::infinity();
    return true;
  }
  const double b = fx * dx + fy * dy;
  const double disc = b * b - a * c;
  if (disc < 0.0) return false;
  const double s = std::sqrt(disc);
  t_in = (-b - s) / a;
  t_out = (-b + s) / a;
  return true;
}
// z slab of [z0, z1] along o_z + t d_z.
inline bool clip_z(double z0, double z1, double oz, double dz, double& t0, double& t1) {
  if (dz == 0.0) {
    if (oz < z0 || oz > z1) return false;
    t0 = -std::numeric_limits<double>::infinity();
    t1 = std::numeric_limits<double>::infinity();
    return true;
  }
  const double a = (z0 - oz) / dz, b = (z1 - oz) / dz;
  t0 = std::min(a, b);
  t1 = std::max(a, b);
  return true;
}
}  // namespace detail

/// The static geometry, the pedestrians and the acceleration grid.
/// Build it with the add_* calls, then call build_index() (the ray caster
/// refuses an unindexed scene). Adding after build_index() un-indexes it.
class Scene {
 public:
  /// z of the floor plane [m], map frame.
  double floor_z_m = 0.0;
  /// z of the ceiling plane [m], map frame; +inf for none.
  double ceiling_z_m = 2.8;

  /// Adds a convex polygon prism (vertices in either winding, ≥ 3, no three
  /// collinear needed). Returns its index. Throws on a non-convex, degenerate
  /// or non-finite footprint or z_max_m ≤ z_min_m.
  int add_polygon(std::span<const Vec2d> vertices, double z_min_m, double z_max_m, PrimitiveKind kind,
                  Material material = Material::kOpaque, float reflectivity = 0.5f, int source_id = -1) {
    BEVSTRUCT_CHECK(vertices.size() >= 3, "Scene.add_polygon: need >= 3 vertices, got " << vertices.size());
    check_z(z_min_m, z_max_m, "Scene.add_polygon");
    double area2 = 0;
    for (std::size_t i = 0; i < vertices.size(); ++i) {
      BEVSTRUCT_CHECK(vertices[i].allFinite(), "Scene.add_polygon: vertex " << i << " is not finite");
      const Vec2d& p = vertices[i];
      const Vec2d& q = vertices[(i + 1) % vertices.size()];
      area2 += p.x() * q.y() - q.x() * p.y();
    }
    BEVSTRUCT_CHECK(std::abs(area2) > 1e-12, "Scene.add_polygon: the footprint has zero area");
    const bool ccw = area2 > 0;
    Prism pr = base_prism(kind, material, reflectivity, z_min_m, z_max_m, source_id);
    pr.face_begin = std::uint32_t(faces_.size());
    const std::size_t n = vertices.size();
    Vec2d centroid = Vec2d::Zero();
    pr.bbox_min = vertices[0];
    pr.bbox_max = vertices[0];
    for (std::size_t i = 0; i < n; ++i) {
      const Vec2d a = ccw ? vertices[i] : vertices[n - 1 - i];
      const Vec2d b = ccw ? vertices[(i + 1) % n] : vertices[(2 * n - 2 - i) % n];
      const Vec2d e = b - a;
      const double len = e.norm();
      BEVSTRUCT_CHECK(len > 1e-9, "Scene.add_polygon: two consecutive vertices coincide");
      Face f;
      f.a = a;
      f.b = b;
      f.normal = Vec2d(e.y(), -e.x()) / len;  // right of a→b = outward for CCW
      canonical_zero(f.normal);
      f.offset = 0.5 * (f.normal.dot(a) + f.normal.dot(b));
      f.prism = std::uint32_t(prisms_.size());
      faces_.push_back(f);
      centroid += a;
      pr.bbox_min = pr.bbox_min.cwiseMin(a);
      pr.bbox_max = pr.bbox_max.cwiseMax(a);
    }
    pr.face_count = std::uint32_t(n);
    pr.center = centroid / double(n);
    for (std::uint32_t k = 0; k < n; ++k) {  // convexity: every vertex inside every face's half-plane
      const Face& f = faces_[pr.face_begin + k];
      for (std::size_t i = 0; i < n; ++i)
        BEVSTRUCT_CHECK(f.normal.dot(vertices[i]) <= f.offset + 1e-9 * (1 + std::abs(f.offset)),
                        "Scene.add_polygon: the footprint is not convex");
      pr.radius_m = std::max(pr.radius_m, (f.a - pr.center).norm());
    }
    prisms_.push_back(pr);
    indexed_ = false;
    return int(prisms_.size()) - 1;
  }

  /// Adds an oriented box: centre, half sizes (along its own x, y) and yaw.
  int add_box(const Vec2d& center_m, const Vec2d& half_size_m, double yaw_rad, double z_min_m, double z_max_m,
              PrimitiveKind kind, Material material = Material::kOpaque, float reflectivity = 0.5f,
              int source_id = -1) {
    BEVSTRUCT_CHECK(center_m.allFinite() && std::isfinite(yaw_rad), "Scene.add_box: centre and yaw must be finite");
    BEVSTRUCT_CHECK(std::isfinite(half_size_m.x()) && std::isfinite(half_size_m.y()) && half_size_m.x() > 0 &&
                        half_size_m.y() > 0,
                    "Scene.add_box: half sizes must be finite and > 0, got (" << half_size_m.x() << ", "
                                                                              << half_size_m.y() << ")");
    const Vec2d u(std::cos(yaw_rad), std::sin(yaw_rad)), v(-u.y(), u.x());
    const std::array<Vec2d, 4> p = {center_m + half_size_m.x() * u + half_size_m.y() * v,
                                    center_m - half_size_m.x() * u + half_size_m.y() * v,
                                    center_m - half_size_m.x() * u - half_size_m.y() * v,
                                    center_m + half_size_m.x() * u - half_size_m.y() * v};
    return add_polygon(p, z_min_m, z_max_m, kind, material, reflectivity, source_id);
  }

  /// Adds a wall: the box around the centre line p1→p2 with `thickness_m`.
  /// The ends are *not* extended (FloorPlan does that for corners).
  int add_wall(const Segment2d& centre_line, double thickness_m, double z_min_m, double z_max_m,
               Material material = Material::kOpaque, float reflectivity = 0.6f, int source_id = -1,
               PrimitiveKind kind = PrimitiveKind::kWall) {
    BEVSTRUCT_CHECK(centre_line.is_finite(), "Scene.add_wall: endpoints must be finite");
    const double len = centre_line.length();
    BEVSTRUCT_CHECK(len > 1e-6, "Scene.add_wall: the wall has zero length");
    check_positive(thickness_m, "Scene.add_wall thickness_m");
    const Vec2d d = centre_line.p2 - centre_line.p1;
    return add_box(centre_line.midpoint(), Vec2d(0.5 * len, 0.5 * thickness_m), std::atan2(d.y(), d.x()), z_min_m,
                   z_max_m, kind, material, reflectivity, source_id);
  }

  /// Adds a disc prism (round column, drum, bin). Returns its index.
  int add_disc(const Vec2d& center_m, double radius_m, double z_min_m, double z_max_m, PrimitiveKind kind,
               Material material = Material::kOpaque, float reflectivity = 0.5f, int source_id = -1) {
    BEVSTRUCT_CHECK(center_m.allFinite(), "Scene.add_disc: centre must be finite");
    check_positive(radius_m, "Scene.add_disc radius_m");
    check_z(z_min_m, z_max_m, "Scene.add_disc");
    Prism pr = base_prism(kind, material, reflectivity, z_min_m, z_max_m, source_id);
    pr.round = true;
    pr.center = center_m;
    pr.radius_m = radius_m;
    pr.bbox_min = center_m - Vec2d(radius_m, radius_m);
    pr.bbox_max = center_m + Vec2d(radius_m, radius_m);
    prisms_.push_back(pr);
    indexed_ = false;
    return int(prisms_.size()) - 1;
  }

  /// Adds a pedestrian (does not un-index the scene: pedestrians are tested
  /// directly, they are few and move).
  void add_pedestrian(const Pedestrian& p) {
    BEVSTRUCT_CHECK(p.a_m.allFinite() && p.b_m.allFinite(), "Scene.add_pedestrian: endpoints must be finite");
    check_non_negative(p.speed_mps, "Pedestrian.speed_mps");
    check_positive(p.radius_m, "Pedestrian.radius_m");
    check_positive(p.height_m, "Pedestrian.height_m");
    BEVSTRUCT_CHECK(std::isfinite(p.phase), "Pedestrian.phase must be finite");
    pedestrians_.push_back(p);
  }

  /// Sets the glass optics of prism i (which must be glass).
  void set_glass_optics(int i, const GlassOptics& g) {
    BEVSTRUCT_CHECK(i >= 0 && i < int(prisms_.size()), "Scene.set_glass_optics: no prism " << i);
    g.validate();
    prisms_[i].glass = g;
  }

  /// Builds the 2D grid over the static prisms, cells of cell_m [m]; 0 picks
  /// cell = clamp(0.35·sqrt(bbox area / prisms), 0.5, 2.0) (denser scenes get
  /// finer cells; sparse halls walk fewer empty cells). An empty scene indexes
  /// trivially.
  void build_index(double cell_m = 0.0) {
    check_non_negative(cell_m, "Scene.build_index cell_m");
    if (cell_m == 0.0 && !prisms_.empty()) {
      Vec2d lo0 = prisms_[0].bbox_min, hi0 = prisms_[0].bbox_max;
      for (const Prism& p : prisms_) {
        lo0 = lo0.cwiseMin(p.bbox_min);
        hi0 = hi0.cwiseMax(p.bbox_max);
      }
      cell_m = std::clamp(0.35 * std::sqrt((hi0 - lo0).prod() / double(prisms_.size())), 0.5, 2.0);
    }
    if (cell_m == 0.0) cell_m = 0.5;
    cell_ = cell_m;
    if (prisms_.empty()) {
      nx_ = ny_ = 0;
      cell_start_.assign(1, 0);
      cell_items_.clear();
      indexed_ = true;
      return;
    }
    Vec2d lo = prisms_[0].bbox_min, hi = prisms_[0].bbox_max;
    for (const Prism& p : prisms_) {
      lo = lo.cwiseMin(p.bbox_min);
      hi = hi.cwiseMax(p.bbox_max);
    }
    origin_ = lo - Vec2d(cell_m, cell_m);
    const Vec2d ext = hi - lo + Vec2d(2 * cell_m, 2 * cell_m);
    const double ncell = std::ceil(ext.x() / cell_m) * std::ceil(ext.y() / cell_m);
    BEVSTRUCT_CHECK(ncell <= 64e6, "Scene.build_index: " << ncell << " cells of " << cell_m
                                                          << " m; use a larger cell_m");
    nx_ = int(std::ceil(ext.x() / cell_m));
    ny_ = int(std::ceil(ext.y() / cell_m));
    std::vector<std::uint32_t> count(std::size_t(nx_) * ny_ + 1, 0);
    auto for_cells = [&](const Prism& p, auto&& fn) {
      const int x0 = std::clamp(int(std::floor((p.bbox_min.x() - origin_.x()) / cell_m)), 0, nx_ - 1);
      const int x1 = std::clamp(int(std::floor((p.bbox_max.x() - origin_.x()) / cell_m)), 0, nx_ - 1);
      const int y0 = std::clamp(int(std::floor((p.bbox_min.y() - origin_.y()) / cell_m)), 0, ny_ - 1);
      const int y1 = std::clamp(int(std::floor((p.bbox_max.y() - origin_.y()) / cell_m)), 0, ny_ - 1);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) fn(std::size_t(y) * nx_ + x);
    };
    for (const Prism& p : prisms_) for_cells(p, [&](std::size_t c) { ++count[c + 1]; });
    for (std::size_t c = 1; c < count.size(); ++c) count[c] += count[c - 1];
    cell_start_ = count;
    cell_items_.assign(count.back(), 0);
    for (std::uint32_t i = 0; i < prisms_.size(); ++i)
      for_cells(prisms_[i], [&](std::size_t c) { cell_items_[count[c]++] = i; });
    indexed_ = true;
  }

  bool indexed() const { return indexed_; }                          ///< build_index() ran after the last add
  const std::vector<Prism>& prisms() const { return prisms_; }        ///< static prisms
  const std::vector<Face>& faces() const { return faces_; }           ///< all polygon faces
  const std::vector<Pedestrian>& pedestrians() const { return pedestrians_; }  ///< moving people
  double cell_m() const { return cell_; }                             ///< grid cell [m]
  int grid_nx() const { return nx_; }                                 ///< grid columns
  int grid_ny() const { return ny_; }                                 ///< grid rows
  const Vec2d& grid_origin() const { return origin_; }                ///< grid corner [m]
  /// Prisms of grid cell (x, y).
  std::span<const std::uint32_t> cell(int x, int y) const {
    const std::size_t c = std::size_t(y) * nx_ + x;
    return {cell_items_.data() + cell_start_[c], cell_items_.data() + cell_start_[c + 1]};
  }

  /// Distance from p to the footprint of prism i (0 inside) [m].
  double footprint_distance(int i, const Vec2d& p) const {
    const Prism& pr = prisms_[i];
    if (pr.round) return std::max(0.0, (p - pr.center).norm() - pr.radius_m);
    double inside_max = -std::numeric_limits<double>::infinity();
    double best = std::numeric_limits<double>::infinity();
    for (std::uint32_t k = 0; k < pr.face_count; ++k) {
      const Face& f = faces_[pr.face_begin + k];
      inside_max = std::max(inside_max, f.normal.dot(p) - f.offset);
      const Vec2d e = f.b - f.a;
      const double s = std::clamp((p - f.a).dot(e) / e.squaredNorm(), 0.0, 1.0);
      best = std::min(best, (f.a + s * e - p).norm());
    }
    return inside_max <= 0 ? 0.0 : best;
  }

  /// Distance from p to the nearest static footprint whose z range overlaps
  /// [z_lo, z_hi], capped at max_m (uses the grid; requires indexed()) [m].
  double clearance(const Vec2d& p, double max_m, double z_lo = -1e9, double z_hi = 1e9) const {
    BEVSTRUCT_CHECK(indexed_, "Scene.clearance: call build_index() first");
    double best = max_m;
    if (nx_ == 0) return best;
    const int x0 = std::clamp(int(std::floor((p.x() - max_m - origin_.x()) / cell_)), 0, nx_ - 1);
    const int x1 = std::clamp(int(std::floor((p.x() + max_m - origin_.x()) / cell_)), 0, nx_ - 1);
    const int y0 = std::clamp(int(std::floor((p.y() - max_m - origin_.y()) / cell_)), 0, ny_ - 1);
    const int y1 = std::clamp(int(std::floor((p.y() + max_m - origin_.y()) / cell_)), 0, ny_ - 1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        for (std::uint32_t i : cell(x, y)) {
          const Prism& pr = prisms_[i];
          if (pr.z_max_m < z_lo || pr.z_min_m > z_hi) continue;
          best = std::min(best, footprint_distance(int(i), p));
        }
    return best;
  }

 private:
  static void check_z(double z0, double z1, const char* who) {
    BEVSTRUCT_CHECK(std::isfinite(z0) && std::isfinite(z1) && z1 > z0,
                    who << ": need finite z_min_m < z_max_m, got [" << z0 << ", " << z1 << "]");
  }
  // Axis-aligned normals become exact (cos(π/2) = 6e-17 → 0, −0.0 → +0.0), so
  // faces on the same line get bit-identical normals whatever the yaw sign.
  static void canonical_zero(Vec2d& n) {
    if (std::abs(n.x()) < 1e-12) n = Vec2d(0.0, n.y() > 0 ? 1.0 : -1.0);
    else if (std::abs(n.y()) < 1e-12) n = Vec2d(n.x() > 0 ? 1.0 : -1.0, 0.0);
  }
  static Prism base_prism(PrimitiveKind kind, Material material, float reflectivity, double z0, double z1, int src) {
    BEVSTRUCT_CHECK(std::isfinite(reflectivity) && reflectivity > 0 && reflectivity <= 1,
                    "Scene: reflectivity must be in (0, 1], got " << reflectivity);
    Prism p;
    p.kind = kind;
    p.material = material;
    p.reflectivity = reflectivity;
    p.z_min_m = z0;
    p.z_max_m = z1;
    p.source_id = src;
    return p;
  }

  std::vector<Prism> prisms_;
  std::vector<Face> faces_;
  std::vector<Pedestrian> pedestrians_;
  double cell_ = 0.5;
  Vec2d origin_ = Vec2d::Zero();
  int nx_ = 0, ny_ = 0;
  std::vector<std::uint32_t> cell_start_{0};
  std::vector<std::uint32_t> cell_items_;
  bool indexed_ = false;
};

/// Casts rays into one Scene. Holds the mailbox and the pedestrians' current
/// positions, so one caster per thread. The scene must outlive the caster and
/// stay unchanged while it is used.
class RayCaster {
 public:
  RayCaster() = default;
  explicit RayCaster(const Scene& scene) { reset(scene); }

  /// Binds the caster to `scene` (must be indexed) at time 0.
  void reset(const Scene& scene) {
    BEVSTRUCT_CHECK(scene.indexed(), "RayCaster: the scene is not indexed; call Scene.build_index()");
    scene_ = &scene;
    mailbox_.assign(scene.prisms().size(), 0);
    stamp_ = 0;
    set_time(0.0);
  }

  /// Moves the pedestrians to time t_s [s].
  void set_time(double t_s) {
    BEVSTRUCT_CHECK(std::isfinite(t_s), "RayCaster.set_time: time must be finite");
    ped_pos_.clear();
    for (const Pedestrian& p : scene_->pedestrians()) ped_pos_.push_back(p.position_at(t_s));
  }

  /// First hit of o + t·d, t ∈ (t_min, t_max], d unit. Prisms listed in
  /// `ignore` are transparent (used to continue through or off a glass pane).
  /// use_grid = false tests every prism (the brute-force oracle).
  RayHit cast(const Vec3d& o, const Vec3d& d, double t_min, double t_max, std::span<const int> ignore = {},
              bool use_grid = true) {
    BEVSTRUCT_ASSERT(scene_ != nullptr);
    RayHit best;
    best.t = t_max;
    // Floor and ceiling bound the search.
    if (d.z() < 0) {
      const double t = (scene_->floor_z_m - o.z()) / d.z();
      if (t > t_min && t <= best.t) set_plane(best, t, HitSurface::kFloor, 1.0);
    } else if (d.z() > 0 && std::isfinite(scene_->ceiling_z_m)) {
      const double t = (scene_->ceiling_z_m - o.z()) / d.z();
      if (t > t_min && t <= best.t) set_plane(best, t, HitSurface::kCeiling, -1.0);
    }
    if (++stamp_ == 0) {  // wrapped: clear the mailbox
      std::fill(mailbox_.begin(), mailbox_.end(), 0);
      stamp_ = 1;
    }
    if (use_grid)
      walk_grid(o, d, t_min, ignore, best);
    else
      for (std::uint32_t i = 0; i < scene_->prisms().size(); ++i) test_prism(i, o, d, t_min, ignore, best);
    // Pedestrians: few, tested directly.
    const auto& peds = scene_->pedestrians();
    for (std::size_t k = 0; k < peds.size(); ++k) {
      double ti, to, tz0, tz1;
      if (!detail::clip_disc(ped_pos_[k].x(), ped_pos_[k].y(), peds[k].radius_m, o.x(), o.y(), d.x(), d.y(), ti, to))
        continue;
      if (!detail::clip_z(scene_->floor_z_m, scene_->floor_z_m + peds[k].height_m, o.z(), d.z(), tz0, tz1)) continue;
      const double t = std::max(ti, tz0);
      if (t > t_min && t <= std::min(to, tz1) && t < best.t) {
        best.t = t;
        best.prism = int(k);
        best.face = -1;
        best.surface = HitSurface::kPedestrian;
        const Vec2d p = Vec2d(o.x() + t * d.x(), o.y() + t * d.y()) - ped_pos_[k];
        best.normal = t == ti ? Vec3d(p.x(), p.y(), 0).normalized() : Vec3d(0, 0, d.z() < 0 ? 1 : -1);
      }
    }
    if (best.surface == HitSurface::kNone) best.t = std::numeric_limits<double>::infinity();
    return best;
  }

  const Scene& scene() const { return *scene_; }  ///< the bound scene
  /// Pedestrian centres at the current time [m].
  const std::vector<Vec2d>& pedestrian_positions() const { return ped_pos_; }

 private:
  static void set_plane(RayHit& h, double t, HitSurface s, double nz) {
    h.t = t;
    h.prism = -1;
    h.face = -1;
    h.surface = s;
    h.normal = Vec3d(0, 0, nz);
  }

  void test_prism(std::uint32_t i, const Vec3d& o, const Vec3d& d, double t_min, std::span<const int> ignore,
                  RayHit& best) {
    for (int g : ignore)
      if (g == int(i)) return;
    const Prism& p = scene_->prisms()[i];
    double tz0, tz1;
    if (!detail::clip_z(p.z_min_m, p.z_max_m, o.z(), d.z(), tz0, tz1)) return;
    if (tz0 >= best.t || tz1 <= t_min) return;
    double ti, to;
    int entry = -1;
    if (p.round) {
      if (!detail::clip_disc(p.center.x(), p.center.y(), p.radius_m, o.x(), o.y(), d.x(), d.y(), ti, to)) return;
    } else {
      if (!detail::clip_polygon(scene_->faces().data() + p.face_begin, p.face_count, o.x(), o.y(), d.x(), d.y(), ti,
                                to, entry))
        return;
    }
    const double t = std::max(ti, tz0);
    if (!(t > t_min) || t > std::min(to, tz1) || t >= best.t) return;
    best.t = t;
    best.prism = int(i);
    if (t == ti && ti >= tz0) {
      best.surface = HitSurface::kSide;
      if (p.round) {
        best.face = -1;
        const Vec2d q = Vec2d(o.x() + t * d.x(), o.y() + t * d.y()) - p.center;
        best.normal = Vec3d(q.x(), q.y(), 0).normalized();
      } else {
        best.face = int(p.face_begin) + entry;
        const Vec2d& n = scene_->faces()[best.face].normal;
        best.normal = Vec3d(n.x(), n.y(), 0);
      }
    } else {
      best.surface = HitSurface::kCap;
      best.face = -1;
      best.normal = Vec3d(0, 0, d.z() < 0 ? 1 : -1);
    }
  }

  // Amanatides–Woo traversal of the cells crossed by the 2D projection.
  void walk_grid(const Vec3d& o, const Vec3d& d, double t_min, std::span<const int> ignore, RayHit& best) {
    const Scene& s = *scene_;
    const int nx = s.grid_nx(), ny = s.grid_ny();
    if (nx == 0) return;
    const double c = s.cell_m();
    const double gx0 = s.grid_origin().x(), gy0 = s.grid_origin().y();
    const double gx1 = gx0 + nx * c, gy1 = gy0 + ny * c;
    // Clip the 2D ray to the grid box.
    double t0 = std::max(0.0, t_min), t1 = best.t;
    auto slab = [&](double o1, double d1, double lo, double hi) {
      if (d1 == 0.0) return o1 >= lo && o1 <= hi;
      double a = (lo - o1) / d1, b = (hi - o1) / d1;
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a);
      t1 = std::min(t1, b);
      return t0 <= t1;
    };
    if (!slab(o.x(), d.x(), gx0, gx1) || !slab(o.y(), d.y(), gy0, gy1)) return;
    const double px = o.x() + t0 * d.x(), py = o.y() + t0 * d.y();
    int ix = std::clamp(int(std::floor((px - gx0) / c)), 0, nx - 1);
    int iy = std::clamp(int(std::floor((py - gy0) / c)), 0, ny - 1);
    const int sx = d.x() > 0 ? 1 : -1, sy = d.y() > 0 ? 1 : -1;
    const double inf = std::numeric_limits<double>::infinity();
    double tmx = d.x() != 0 ? (gx0 + (ix + (d.x() > 0)) * c - o.x()) / d.x() : inf;
    double tmy = d.y() != 0 ? (gy0 + (iy + (d.y() > 0)) * c - o.y()) / d.y() : inf;
    const double tdx = d.x() != 0 ? c / std::abs(d.x()) : inf;
    const double tdy = d.y() != 0 ? c / std::abs(d.y()) : inf;
    for (;;) {
      for (std::uint32_t i : s.cell(ix, iy)) {
        if (mailbox_[i] == stamp_) continue;
        mailbox_[i] = stamp_;
        test_prism(i, o, d, t_min, ignore, best);
      }
      const double t_exit = std::min(tmx, tmy);
      if (best.t <= t_exit || t_exit > t1) return;
      if (tmx < tmy) {
        ix += sx;
        tmx += tdx;
        if (ix < 0 || ix >= nx) return;
      } else {
        iy += sy;
        tmy += tdy;
        if (iy < 0 || iy >= ny) return;
      }
    }
  }

  const Scene* scene_ = nullptr;
  std::vector<std::uint32_t> mailbox_;
  std::uint32_t stamp_ = 0;
  std::vector<Vec2d> ped_pos_;
};

}  // namespace bevstruct::sim
