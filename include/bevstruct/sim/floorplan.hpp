#pragma once
/// @file Floor plans: walls given as centre lines (with thickness, height,
/// material and openings), columns, furniture boxes and pedestrians; the JSON
/// format for external plans; a procedural generator; and the conversion to
/// a simulator Scene.
///
/// External plan JSON (metres, map frame; every field but the walls optional):
///   {"units": "m", "ceiling_height": 2.8,
///    "walls": [{"p1": [x, y], "p2": [x, y], "thickness": 0.15, "height": 2.8,
///               "material": "opaque" | "glass",
///               "openings": [{"start": s0, "end": s1, "top": 2.05, "bottom": 0.0}]}
///              or [x1, y1, x2, y2]],
///    "doors":   [{"p1": [x, y], "p2": [x, y]}],
///    "columns": [{"center": [x, y], "radius": r, "shape": "round" | "square", "yaw": 0}],
///    "boxes":   [{"center": [x, y], "size": [sx, sy], "yaw": 0, "height": h,
///                 "z_min": 0, "kind": "furniture" | "vehicle"}]}
/// A top-level JSON list is read as the "walls" list. Openings are positions
/// [m] along p1→p2 (bottom > 0 makes a window with a sill). A door is an
/// opening cut into every wall whose centre line it lies on (within the wall's
/// half thickness + 5 cm, within 10°). Defaults: thickness 0.15 m, height =
/// ceiling height, opening top 2.05 m.
///
/// Scene conversion: each wall becomes boxes around its centre line, extended
/// by half its thickness at both ends (so L and T junctions close), minus its
/// openings; an opening leaves a lintel above `top` and a sill below `bottom`.
/// Glass walls get opaque mullions (kOther) every mullion_spacing_m if > 0.

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/sim/scene.hpp"

namespace bevstruct::sim {

/// A gap in a wall, as positions along the wall's centre line.
struct Opening {
  double start_m = 0;    ///< start along p1→p2 [m]
  double end_m = 0;      ///< end along p1→p2 [m], > start_m
  double top_m = 2.05;   ///< top of the opening above the floor [m] (lintel above)
  double bottom_m = 0;   ///< bottom above the floor [m] (> 0: window sill)
};

/// A wall as its centre line.
struct WallSpec {
  Segment2d centre;                   ///< centre line, map frame [m]
  double thickness_m = 0.15;          ///< full thickness [m], > 0
  double height_m = -1;               ///< height [m]; ≤ 0 = the plan's ceiling height
  Material material = Material::kOpaque;  ///< opaque or glass
  float reflectivity = 0.6f;          ///< diffuse reflectivity (0, 1]
  GlassOptics glass{};                ///< optics when glass
  double mullion_spacing_m = 0;       ///< glass only: opaque posts every this [m], 0 = none
  std::vector<Opening> openings;      ///< doors and windows
  bool extend_ends = true;            ///< extend by thickness/2 at both ends (closes corners)
};

/// A column.
struct ColumnSpec {
  Vec2d center_m = Vec2d::Zero();  ///< centre [m]
  double radius_m = 0.25;          ///< radius (round) or half side (square) [m]
  bool square = false;             ///< square section
  double yaw_rad = 0;              ///< square only: orientation [rad]
};

/// A furniture box or a parked car.
struct BoxSpec {
  Vec2d center_m = Vec2d::Zero();      ///< centre [m]
  Vec2d size_m = Vec2d(1.0, 0.6);      ///< full size along its own x and y [m]
  double yaw_rad = 0;                  ///< orientation [rad]
  double z_min_m = 0;                  ///< bottom above the floor [m]
  double height_m = 0.75;              ///< top above the floor [m], > z_min_m
  PrimitiveKind kind = PrimitiveKind::kFurniture;  ///< kFurniture or kVehicle
  float reflectivity = 0.4f;           ///< diffuse reflectivity (0, 1]
};

/// A whole plan. Floor at z = 0.
struct FloorPlan {
  std::vector<WallSpec> walls;            ///< walls
  std::vector<ColumnSpec> columns;        ///< columns
  std::vector<BoxSpec> boxes;             ///< furniture and cars
  std::vector<Pedestrian> pedestrians;    ///< moving people
  double ceiling_height_m = 2.8;          ///< ceiling above the floor [m]; +inf = no ceiling

  /// Cuts a door into every wall whose centre line the segment lies on
  /// (within half the wall thickness + 5 cm, direction within 10°). Returns
  /// the number of walls cut.
  int add_door(const Segment2d& door, double top_m = 2.05) {
    BEVSTRUCT_CHECK(door.is_finite() && door.length() > 0, "FloorPlan.add_door: degenerate door segment");
    int cut = 0;
    for (WallSpec& w : walls) {
      const double L = w.centre.length();
      if (L <= 0) continue;
      const Vec2d t = w.centre.direction(), n(-t.y(), t.x());
      const Vec2d dd = door.direction();
      if (std::abs(t.dot(dd)) < std::cos(10.0 * kPi<double> / 180.0)) continue;
      const double tol = 0.5 * w.thickness_m + 0.05;
      if (std::abs(n.dot(door.p1 - w.centre.p1)) > tol || std::abs(n.dot(door.p2 - w.centre.p1)) > tol) continue;
      double s0 = t.dot(door.p1 - w.centre.p1), s1 = t.dot(door.p2 - w.centre.p1);
      if (s0 > s1) std::swap(s0, s1);
      s0 = std::max(s0, 0.0);
      s1 = std::min(s1, L);
      if (s1 - s0 < 0.05) continue;
      w.openings.push_back({s0, s1, top_m, 0.0});
      ++cut;
    }
    return cut;
  }

  /// Throws bevstruct::Error naming the first bad element.
  void validate() const {
    BEVSTRUCT_CHECK(ceiling_height_m > 0, "FloorPlan.ceiling_height_m must be > 0, got " << ceiling_height_m);
    for (std::size_t i = 0; i < walls.size(); ++i) {
      const WallSpec& w = walls[i];
      BEVSTRUCT_CHECK(w.centre.is_finite() && w.centre.length() > 1e-6, "FloorPlan wall " << i << ": degenerate centre line");
      BEVSTRUCT_CHECK(std::isfinite(w.thickness_m) && w.thickness_m > 0, "FloorPlan wall " << i << ": thickness must be > 0");
      BEVSTRUCT_CHECK(std::isfinite(w.height_m), "FloorPlan wall " << i << ": height must be finite");
      for (const Opening& o : w.openings)
        BEVSTRUCT_CHECK(std::isfinite(o.start_m) && std::isfinite(o.end_m) && o.end_m > o.start_m && o.top_m > o.bottom_m,
                        "FloorPlan wall " << i << ": bad opening [" << o.start_m << ", " << o.end_m << "]");
    }
    for (std::size_t i = 0; i < columns.size(); ++i)
      BEVSTRUCT_CHECK(columns[i].center_m.allFinite() && columns[i].radius_m > 0, "FloorPlan column " << i << ": bad geometry");
    for (std::size_t i = 0; i < boxes.size(); ++i)
      BEVSTRUCT_CHECK(boxes[i].center_m.allFinite() && boxes[i].size_m.x() > 0 && boxes[i].size_m.y() > 0 &&
                          boxes[i].height_m > boxes[i].z_min_m,
                      "FloorPlan box " << i << ": bad geometry");
  }

  /// Builds the simulator scene (indexed with cells of cell_m, 0 = automatic). Prism
  /// source_id: wall index for walls (and their lintels and sills), column
  /// index for columns, box index for boxes.
  Scene build_scene(double cell_m = 0.0) const {
    validate();
    Scene s;
    s.floor_z_m = 0.0;
    s.ceiling_z_m = ceiling_height_m;
    const double ceil_h = std::isfinite(ceiling_height_m) ? ceiling_height_m : 3.0;
    for (std::size_t wi = 0; wi < walls.size(); ++wi) {
      const WallSpec& w = walls[wi];
      const double h = w.height_m > 0 ? w.height_m : ceil_h;
      const double L = w.centre.length();
      const Vec2d t = w.centre.direction();
      const double e = w.extend_ends ? 0.5 * w.thickness_m : 0.0;
      auto piece = [&](double a, double b, double z0, double z1, PrimitiveKind kind) {
        if (b - a < 0.01 || z1 - z0 < 0.01) return;
        const int id = s.add_wall(Segment2d(w.centre.p1 + a * t, w.centre.p1 + b * t), w.thickness_m, z0, z1,
                                  w.material, w.reflectivity, int(wi), kind);
        if (w.material == Material::kGlass) s.set_glass_optics(id, w.glass);
      };
      std::vector<Opening> ops = w.openings;
      std::sort(ops.begin(), ops.end(), [](const Opening& x, const Opening& y) { return x.start_m < y.start_m; });
      double cur = -e;
      for (const Opening& o : ops) {
        const double a = std::max(o.start_m, -e), b = std::min(o.end_m, L + e);
        if (b <= cur) continue;
        piece(cur, std::max(cur, a), 0.0, h, PrimitiveKind::kWall);
        const double lo = std::max(cur, a);
        piece(lo, b, std::min(o.top_m, h), h, PrimitiveKind::kWall);  // lintel
        piece(lo, b, 0.0, std::min(o.bottom_m, h), PrimitiveKind::kWall);  // sill
        cur = b;
      }
      piece(cur, L + e, 0.0, h, PrimitiveKind::kWall);
      if (w.material == Material::kGlass && w.mullion_spacing_m > 0) {
        const int n = int(std::floor(L / w.mullion_spacing_m));
        const Vec2d nn(-t.y(), t.x());
        for (int k = 1; k <= n; ++k) {
          const double sk = k * w.mullion_spacing_m;
          if (L - sk < 0.3) break;
          bool in_opening = false;
          for (const Opening& o : ops) in_opening |= sk > o.start_m - 0.05 && sk < o.end_m + 0.05;
          if (in_opening) continue;
          s.add_box(w.centre.p1 + sk * t, Vec2d(0.03, 0.5 * w.thickness_m + 0.02), std::atan2(t.y(), t.x()), 0.0, h,
                    PrimitiveKind::kOther, Material::kOpaque, 0.5f, int(wi));
          (void)nn;
        }
      }
    }
    for (std::size_t ci = 0; ci < columns.size(); ++ci) {
      const ColumnSpec& c = columns[ci];
      if (c.square)
        s.add_box(c.center_m, Vec2d(c.radius_m, c.radius_m), c.yaw_rad, 0.0, ceil_h, PrimitiveKind::kColumn,
                  Material::kOpaque, 0.6f, int(ci));
      else
        s.add_disc(c.center_m, c.radius_m, 0.0, ceil_h, PrimitiveKind::kColumn, Material::kOpaque, 0.6f, int(ci));
    }
    for (std::size_t bi = 0; bi < boxes.size(); ++bi) {
      const BoxSpec& b = boxes[bi];
      s.add_box(b.center_m, 0.5 * b.size_m, b.yaw_rad, b.z_min_m, b.height_m, b.kind, Material::kOpaque, b.reflectivity,
                int(bi));
    }
    for (const Pedestrian& p : pedestrians) s.add_pedestrian(p);
    s.build_index(cell_m);
    return s;
  }

  /// JSON text in the external-plan format (round-trips through from_json_string).
  std::string to_json(int indent = 1) const {
    nlohmann::json j;
    j["units"] = "m";
    if (std::isfinite(ceiling_height_m)) j["ceiling_height"] = ceiling_height_m;
    j["walls"] = nlohmann::json::array();
    for (const WallSpec& w : walls) {
      nlohmann::json o = {{"p1", {w.centre.p1.x(), w.centre.p1.y()}},
                          {"p2", {w.centre.p2.x(), w.centre.p2.y()}},
                          {"thickness", w.thickness_m},
                          {"material", w.material == Material::kGlass ? "glass" : "opaque"}};
      if (w.height_m > 0) o["height"] = w.height_m;
      if (w.material == Material::kGlass && w.mullion_spacing_m > 0) o["mullion_spacing"] = w.mullion_spacing_m;
      if (!w.extend_ends) o["extend_ends"] = false;
      o["openings"] = nlohmann::json::array();
      for (const Opening& op : w.openings)
        o["openings"].push_back({{"start", op.start_m}, {"end", op.end_m}, {"top", op.top_m}, {"bottom", op.bottom_m}});
      j["walls"].push_back(o);
    }
    j["columns"] = nlohmann::json::array();
    for (const ColumnSpec& c : columns)
      j["columns"].push_back({{"center", {c.center_m.x(), c.center_m.y()}},
                              {"radius", c.radius_m},
                              {"shape", c.square ? "square" : "round"},
                              {"yaw", c.yaw_rad}});
    j["boxes"] = nlohmann::json::array();
    for (const BoxSpec& b : boxes)
      j["boxes"].push_back({{"center", {b.center_m.x(), b.center_m.y()}},
                            {"size", {b.size_m.x(), b.size_m.y()}},
                            {"yaw", b.yaw_rad},
                            {"z_min", b.z_min_m},
                            {"height", b.height_m},
                            {"kind", b.kind == PrimitiveKind::kVehicle ? "vehicle" : "furniture"}});
    return j.dump(indent);
  }

  /// Parses the external-plan JSON (see the file comment). Throws
  /// bevstruct::IoError naming the element on malformed content.
  static FloorPlan from_json_string(const std::string& text) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const std::exception& e) {
      throw IoError(std::string("floor plan: invalid JSON: ") + e.what());
    }
    FloorPlan plan;
    if (j.is_array()) j = nlohmann::json{{"walls", j}};
    BEVSTRUCT_CHECK_IO(j.is_object(), "floor plan: top level must be an object or a list of walls");
    if (j.contains("units")) BEVSTRUCT_CHECK_IO(j["units"] == "m", "floor plan: units must be \"m\"");
    auto num = [](const nlohmann::json& o, const char* key, double def) {
      if (!o.contains(key)) return def;
      BEVSTRUCT_CHECK_IO(o[key].is_number(), "floor plan: '" << key << "' must be a number");
      const double v = o[key].get<double>();
      BEVSTRUCT_CHECK_IO(std::isfinite(v), "floor plan: '" << key << "' must be finite");
      return v;
    };
    auto vec2 = [](const nlohmann::json& o, const char* key) {
      BEVSTRUCT_CHECK_IO(o.contains(key) && o[key].is_array() && o[key].size() == 2 && o[key][0].is_number() &&
                             o[key][1].is_number(),
                         "floor plan: '" << key << "' must be [x, y]");
      return Vec2d(o[key][0].get<double>(), o[key][1].get<double>());
    };
    plan.ceiling_height_m = num(j, "ceiling_height", 2.8);
    if (j.contains("walls")) {
      BEVSTRUCT_CHECK_IO(j["walls"].is_array(), "floor plan: 'walls' must be a list");
      std::size_t i = 0;
      for (const auto& w : j["walls"]) {
        WallSpec spec;
        if (w.is_array()) {
          BEVSTRUCT_CHECK_IO(w.size() == 4 && std::all_of(w.begin(), w.end(), [](const auto& x) { return x.is_number(); }),
                             "floor plan: wall " << i << " must be [x1, y1, x2, y2] or an object");
          spec.centre = Segment2d(w[0].get<double>(), w[1].get<double>(), w[2].get<double>(), w[3].get<double>());
        } else {
          BEVSTRUCT_CHECK_IO(w.is_object(), "floor plan: wall " << i << " must be an object");
          spec.centre = Segment2d(vec2(w, "p1"), vec2(w, "p2"));
          spec.thickness_m = num(w, "thickness", 0.15);
          spec.height_m = num(w, "height", -1.0);
          spec.mullion_spacing_m = num(w, "mullion_spacing", 0.0);
          if (w.contains("extend_ends") && w["extend_ends"].is_boolean()) spec.extend_ends = w["extend_ends"].get<bool>();
          if (w.contains("material")) {
            BEVSTRUCT_CHECK_IO(w["material"] == "glass" || w["material"] == "opaque",
                               "floor plan: wall " << i << ": material must be \"opaque\" or \"glass\"");
            if (w["material"] == "glass") spec.material = Material::kGlass;
          }
          if (w.contains("openings")) {
            BEVSTRUCT_CHECK_IO(w["openings"].is_array(), "floor plan: wall " << i << ": 'openings' must be a list");
            for (const auto& o : w["openings"])
              spec.openings.push_back({num(o, "start", 0), num(o, "end", 0), num(o, "top", 2.05), num(o, "bottom", 0)});
          }
        }
        BEVSTRUCT_CHECK_IO(spec.centre.is_finite() && spec.centre.length() > 1e-6, "floor plan: wall " << i << " is degenerate");
        BEVSTRUCT_CHECK_IO(spec.thickness_m > 0, "floor plan: wall " << i << ": thickness must be > 0");
        for (const Opening& o : spec.openings)
          BEVSTRUCT_CHECK_IO(o.end_m > o.start_m && o.top_m > o.bottom_m, "floor plan: wall " << i << ": bad opening");
        plan.walls.push_back(spec);
        ++i;
      }
    }
    if (j.contains("doors")) {
      BEVSTRUCT_CHECK_IO(j["doors"].is_array(), "floor plan: 'doors' must be a list");
      for (const auto& d : j["doors"]) {
        const Segment2d s(vec2(d, "p1"), vec2(d, "p2"));
        if (s.length() > 0) plan.add_door(s, num(d, "top", 2.05));
      }
    }
    if (j.contains("columns")) {
      for (const auto& c : j["columns"]) {
        ColumnSpec spec;
        spec.center_m = vec2(c, "center");
        spec.radius_m = num(c, "radius", 0.25);
        spec.square = c.contains("shape") && c["shape"] == "square";
        spec.yaw_rad = num(c, "yaw", 0.0);
        BEVSTRUCT_CHECK_IO(spec.radius_m > 0, "floor plan: column radius must be > 0");
        plan.columns.push_back(spec);
      }
    }
    if (j.contains("boxes")) {
      for (const auto& b : j["boxes"]) {
        BoxSpec spec;
        spec.center_m = vec2(b, "center");
        spec.size_m = vec2(b, "size");
        spec.yaw_rad = num(b, "yaw", 0.0);
        spec.z_min_m = num(b, "z_min", 0.0);
        spec.height_m = num(b, "height", 0.75);
        if (b.contains("kind") && b["kind"] == "vehicle") spec.kind = PrimitiveKind::kVehicle;
        BEVSTRUCT_CHECK_IO(spec.size_m.x() > 0 && spec.size_m.y() > 0 && spec.height_m > spec.z_min_m,
                           "floor plan: bad box size or height");
        plan.boxes.push_back(spec);
      }
    }
    return plan;
  }

  /// Reads an external-plan JSON file.
  static FloorPlan from_json_file(const std::string& path) {
    std::ifstream f(path);
    BEVSTRUCT_CHECK_IO(f.good(), "cannot open floor plan '" << path << "'");
    std::stringstream ss;
    ss << f.rdbuf();
    try {
      return from_json_string(ss.str());
    } catch (const IoError& e) {
      throw IoError(path + ": " + e.what());
    }
  }
};

/// Parameters of the procedural floor-plan generator.
struct ProceduralPlanConfig {
  std::string kind = "office";       ///< "office" (rooms off a corridor) or "garage" (column grid, cars)
  double clutter = 1.0;              ///< furniture density multiplier (≥ 0)
  double glass_prob = 0.3;           ///< probability that a room's corridor wall is glass [0, 1]
  double non_manhattan_prob = 0.3;   ///< probability of one slanted partition [0, 1]
  double column_prob = 0.3;          ///< office: probability of columns along the corridor [0, 1]
  int pedestrians = 2;               ///< moving people (≥ 0)
  std::uint64_t seed = 0;            ///< seeds the whole plan

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(kind == "office" || kind == "garage", "ProceduralPlanConfig.kind must be office or garage, got '" << kind << "'");
    check_non_negative(clutter, "ProceduralPlanConfig.clutter");
    BEVSTRUCT_CHECK(glass_prob >= 0 && glass_prob <= 1, "ProceduralPlanConfig.glass_prob must be in [0, 1]");
    BEVSTRUCT_CHECK(non_manhattan_prob >= 0 && non_manhattan_prob <= 1, "ProceduralPlanConfig.non_manhattan_prob must be in [0, 1]");
    BEVSTRUCT_CHECK(column_prob >= 0 && column_prob <= 1, "ProceduralPlanConfig.column_prob must be in [0, 1]");
    BEVSTRUCT_CHECK(pedestrians >= 0 && pedestrians <= 100, "ProceduralPlanConfig.pedestrians must be in [0, 100]");
  }
};

namespace detail {
// Axis-aligned placement helper: rejects boxes that overlap placed ones.
struct Placer {
  std::vector<std::pair<Vec2d, Vec2d>> taken;  // (min, max)
  bool free(const Vec2d& lo, const Vec2d& hi, double margin) const {
    for (const auto& r : taken)
      if (lo.x() < r.second.x() + margin && hi.x() > r.first.x() - margin && lo.y() < r.second.y() + margin &&
          hi.y() > r.first.y() - margin)
        return false;
    return true;
  }
};

// Furniture in the axis-aligned room [lo, hi] (inner faces), avoiding the
// `keep_clear` rectangles (doorways).
inline void furnish_room(FloorPlan& plan, const Vec2d& lo, const Vec2d& hi, double clutter, std::mt19937_64& rng,
                         Placer& placer) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto u = [&](double a, double b) { return a + (b - a) * U(rng); };
  const double area = (hi - lo).prod();
  const int n = int(std::round(clutter * area / 4.0 * u(0.5, 1.5)));
  for (int k = 0; k < n; ++k) {
    BoxSpec b;
    const double r = U(rng);
    bool against_wall = false;
    if (r < 0.35) {  // desk
      b.size_m = Vec2d(u(1.0, 1.8), u(0.6, 0.8));
      b.height_m = u(0.70, 0.78);
    } else if (r < 0.6) {  // shelf / cabinet against a wall
      b.size_m = Vec2d(u(0.6, 2.0), u(0.3, 0.5));
      b.height_m = u(0.9, 2.1);
      against_wall = true;
    } else if (r < 0.8) {  // equipment / boxes
      b.size_m = Vec2d(u(0.3, 0.9), u(0.3, 0.9));
      b.height_m = u(0.3, 1.4);
    } else {  // chair / bin
      b.size_m = Vec2d(u(0.4, 0.55), u(0.4, 0.55));
      b.height_m = u(0.45, 1.0);
    }
    for (int tries = 0; tries < 20; ++tries) {
      const bool rot = U(rng) < 0.5;
      const Vec2d half = 0.5 * (rot ? Vec2d(b.size_m.y(), b.size_m.x()) : b.size_m);
      if (hi.x() - lo.x() < 2 * half.x() + 0.1 || hi.y() - lo.y() < 2 * half.y() + 0.1) continue;
      Vec2d c(u(lo.x() + half.x(), hi.x() - half.x()), u(lo.y() + half.y(), hi.y() - half.y()));
      if (against_wall) {
        const int side = int(U(rng) * 4);
        if (side == 0) c.x() = lo.x() + half.x() + 0.02;
        if (side == 1) c.x() = hi.x() - half.x() - 0.02;
        if (side == 2) c.y() = lo.y() + half.y() + 0.02;
        if (side == 3) c.y() = hi.y() - half.y() - 0.02;
      }
      if (!placer.free(c - half, c + half, 0.15)) continue;
      placer.taken.emplace_back(c - half, c + half);
      b.center_m = c;
      b.yaw_rad = (rot ? kPi<double> / 2 : 0.0) + u(-0.05, 0.05);
      b.reflectivity = float(u(0.2, 0.8));
      plan.boxes.push_back(b);
      break;
    }
  }
}
}  // namespace detail

/// A random plan. "office": a W × H building (10–30 × 7–16 m), a corridor of
/// 1.5–2.6 m along x, rooms of 2.5–6 m on both sides with thin partitions,
/// one door per room onto the corridor, some glass corridor walls, optional
/// corridor columns, optionally one slanted (non-Manhattan) partition, and
/// furniture. "garage": a 20–45 × 12–30 m hall, a column grid (7.5–8.5 ×
/// 5–8 m), cars parked in the bays, a wide gateway.
inline FloorPlan generate_floor_plan(const ProceduralPlanConfig& cfg) {
  cfg.validate();
  std::mt19937_64 rng(cfg.seed * 0x9E3779B97F4A7C15ULL + 12345);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto u = [&](double a, double b) { return a + (b - a) * U(rng); };
  FloorPlan plan;
  detail::Placer placer;
  auto wall = [&](double x1, double y1, double x2, double y2, double th) {
    WallSpec w;
    w.centre = Segment2d(x1, y1, x2, y2);
    w.thickness_m = th;
    plan.walls.push_back(w);
    return int(plan.walls.size()) - 1;
  };
  auto door_in = [&](int wi, double width) {
    WallSpec& w = plan.walls[wi];
    const double L = w.centre.length();
    if (L < width + 0.6) return;
    const double s = u(0.3, L - width - 0.3);
    w.openings.push_back({s, s + width, u(2.0, 2.2), 0.0});
    const Vec2d t = w.centre.direction();
    const Vec2d a = w.centre.p1 + s * t, b = w.centre.p1 + (s + width) * t;
    placer.taken.emplace_back(a.cwiseMin(b) - Vec2d(0.8, 0.8), a.cwiseMax(b) + Vec2d(0.8, 0.8));
  };
  if (cfg.kind == "garage") {
    const double W = u(20, 45), H = u(12, 30), th = 0.3;
    plan.ceiling_height_m = u(2.5, 3.2);
    wall(0, 0, W, 0, th);
    wall(W, 0, W, H, th);
    const int top = wall(W, H, 0, H, th);
    wall(0, H, 0, 0, th);
    door_in(top, u(3.0, 6.0));
    const double sx = u(7.5, 8.5), sy = u(5.0, 8.0);
    const bool square = U(rng) < 0.6;
    const double cr = square ? u(0.25, 0.35) : u(0.2, 0.35);
    for (double x = u(3, sx); x < W - 2; x += sx)
      for (double y = u(3, sy); y < H - 2; y += sy) {
        plan.columns.push_back({Vec2d(x, y), cr, square, 0.0});
        placer.taken.emplace_back(Vec2d(x - cr, y - cr), Vec2d(x + cr, y + cr));
      }
    // Cars: rows along the long walls and between column rows, nose to the wall.
    const double car_w = 2.5;
    for (int side = 0; side < 2; ++side)
      for (double x = 1.0; x + car_w < W - 0.5; x += car_w) {
        if (U(rng) > 0.65 * std::min(1.0, cfg.clutter)) continue;
        BoxSpec b;
        b.kind = PrimitiveKind::kVehicle;
        b.size_m = Vec2d(u(4.2, 4.9), u(1.7, 1.9));
        b.height_m = u(1.4, 1.9);
        b.yaw_rad = kPi<double> / 2 + u(-0.06, 0.06);
        const double y = side == 0 ? 0.15 + 0.5 * b.size_m.x() + u(0.2, 0.6) : H - 0.15 - 0.5 * b.size_m.x() - u(0.2, 0.6);
        const Vec2d c(x + 0.5 * car_w, y);
        const Vec2d half(0.5 * b.size_m.y(), 0.5 * b.size_m.x());
        if (!placer.free(c - half, c + half, 0.2)) continue;
        placer.taken.emplace_back(c - half, c + half);
        b.center_m = c;
        b.reflectivity = float(u(0.1, 0.9));
        plan.boxes.push_back(b);
      }
    for (int k = 0; k < cfg.pedestrians; ++k) {
      Pedestrian p;
      p.a_m = Vec2d(u(2, W - 2), H * u(0.35, 0.65));
      p.b_m = Vec2d(u(2, W - 2), H * u(0.35, 0.65));
      p.speed_mps = u(0.8, 1.5);
      p.phase = U(rng);
      plan.pedestrians.push_back(p);
    }
    return plan;
  }
  // Office.
  const double W = u(10, 30), Hb = u(7, 16), tho = u(0.2, 0.3);
  plan.ceiling_height_m = u(2.5, 3.0);
  const double cw = u(1.5, 2.6);
  const double yc = u(3.0, std::max(3.0, Hb - cw - 3.0));  // corridor [yc, yc + cw]
  const double H = std::max(Hb, yc + cw + 3.0);
  wall(0, 0, W, 0, tho);
  wall(W, 0, W, H, tho);
  wall(W, H, 0, H, tho);
  const int west = wall(0, H, 0, 0, tho);
  if (U(rng) < 0.5) door_in(west, 1.2);
  const double thi = U(rng) < 0.5 ? u(0.06, 0.1) : u(0.1, 0.18);
  for (int side = 0; side < 2; ++side) {
    const double y0 = side == 0 ? 0.0 : yc + cw, y1 = side == 0 ? yc : H;
    const double yw = side == 0 ? yc : yc + cw;  // corridor wall of this side
    double x = 0;
    std::vector<double> cuts{0.0};
    while (x < W) {
      x += u(2.5, 6.0);
      cuts.push_back(x < W - 2.0 ? x : W);
      if (x >= W - 2.0) break;
    }
    for (std::size_t r = 0; r + 1 < cuts.size(); ++r) {
      const double xa = cuts[r], xb = cuts[r + 1];
      const int cwall = wall(xa, yw, xb, yw, thi);
      if (U(rng) < cfg.glass_prob) {
        WallSpec& g = plan.walls[cwall];
        g.material = Material::kGlass;
        g.thickness_m = 0.02;
        g.mullion_spacing_m = U(rng) < 0.5 ? u(1.0, 1.6) : 0.0;
      }
      door_in(cwall, u(0.8, 1.0));
      if (r + 1 < cuts.size() - 1) {
        const int pw = wall(xb, y0, xb, y1, thi);
        if (U(rng) < 0.3) door_in(pw, 0.9);
      }
      const Vec2d lo(xa + 0.5 * (r == 0 ? tho : thi) + 0.02, y0 + 0.5 * (side == 0 ? tho : thi) + 0.02);
      const Vec2d hi(xb - 0.5 * thi - 0.02, y1 - 0.5 * (side == 0 ? thi : tho) - 0.02);
      detail::furnish_room(plan, lo, hi, cfg.clutter, rng, placer);
    }
  }
  if (U(rng) < cfg.non_manhattan_prob) {  // a slanted partition across one room corner
    const double x0 = u(1.0, W - 4.0), a = u(1.5, 3.0);
    WallSpec w;
    w.centre = Segment2d(x0, 0.5 * tho, x0 + a, std::min(yc - 0.5, a * u(0.5, 1.5)));
    w.thickness_m = thi;
    w.extend_ends = false;
    plan.walls.push_back(w);
    // Furniture crossing it is harmless for the simulation (both are prisms).
  }
  if (U(rng) < cfg.column_prob) {
    const bool square = U(rng) < 0.5;
    const double cr = u(0.15, 0.25);
    for (double x = u(2, 4); x < W - 1; x += u(4, 7)) {
      const double y = U(rng) < 0.5 ? yc + cr + 0.5 * thi : yc + cw - cr - 0.5 * thi;
      plan.columns.push_back({Vec2d(x, y), cr, square, 0.0});
    }
  }
  for (int k = 0; k < cfg.pedestrians; ++k) {
    Pedestrian p;
    const double y = yc + cw * u(0.3, 0.7);
    p.a_m = Vec2d(u(0.5, W * 0.5), y);
    p.b_m = Vec2d(u(W * 0.5, W - 0.5), y);
    p.speed_mps = u(0.8, 1.5);
    p.phase = U(rng);
    plan.pedestrians.push_back(p);
  }
  return plan;
}

}  // namespace bevstruct::sim
