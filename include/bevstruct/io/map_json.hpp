#pragma once
/// @file map.json (the schema of shared CONTRACTS.md, plus extra fields) and
/// the floor-plan pictures map.svg / map.png.
///
/// Contract fields (never change meaning):
///   {"frame": "map", "units": "m",
///    "walls":   [{"id", "p1": [x, y], "p2": [x, y], "rho", "alpha", "hits", "cov": [[ρρ, ρα], [αρ, αα]]}],
///    "columns": [{"id", "center": [x, y], "radius"}],
///    "rooms":   [{"id", "polygon": [[x, y], ...], "walls": [ids]}]}
/// Extra fields written here: walls: category, status, d1, d2, misses,
/// first_frame, last_frame, thickness (the wall's faces lie at ±thickness/2
/// from its line, shared CONTRACTS.md; null: the line is the one face seen),
/// cov4, rooms;
/// columns: category, status, hits, misses, first_frame, last_frame,
/// center_cov, radius_var; rooms: area, doors (ids); top level: frame_index,
/// rooms_method ("free_space" or "wall_graph"), doors ([{"id", "p1", "p2",
/// "width", "rooms": [a, b]}], the room graph's edges),
/// dominant_angle (null = none), relations, column_relations, reflections
/// (ids of walls withheld as mirror images behind glass), clutter (ids of walls
/// withheld as low clutter), columns_on_walls and seen_through (ids of columns
/// withheld: a piece of a wall; their core was seen free); walls also get tall and low (summed height
/// evidence [m], 0 when not measured),
/// observer and nearest_observer (sensor positions, when known).
/// The reader needs only the contract fields; extras default when absent.

#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>

#include "bevstruct/core/error.hpp"
#include "bevstruct/map/structural_map.hpp"

namespace bevstruct {

namespace detail {
inline nlohmann::json xy(const Vec2d& p) { return nlohmann::json::array({p.x(), p.y()}); }
inline nlohmann::json num_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
template <int R, int C>
inline nlohmann::json matrix_json(const Eigen::Matrix<double, R, C>& M) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < R; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < C; ++c) row.push_back(M(r, c));
    a.push_back(row);
  }
  return a;
}
inline double get_num(const nlohmann::json& o, const char* key, const std::string& where) {
  BEVSTRUCT_CHECK_IO(o.contains(key) && o[key].is_number(), "map.json: " << where << " needs a number '" << key << "'");
  return o[key].get<double>();
}
inline double opt_num(const nlohmann::json& o, const char* key, double dflt) {
  return o.contains(key) && o[key].is_number() ? o[key].get<double>() : dflt;
}
/// An integer JSON value that fits an int; anything else (a float such as 1e300,
/// whose conversion to int would be undefined, or a 64-bit value that would
/// wrap) is an IoError naming `where` and `key`.
inline int get_int(const nlohmann::json& v, const std::string& where, const char* key) {
  BEVSTRUCT_CHECK_IO(v.is_number_integer(), "map.json: " << where << " '" << key << "' must be an integer");
  const bool fits = v.is_number_unsigned()
                        ? v.get<std::uint64_t>() <= std::uint64_t(std::numeric_limits<int>::max())
                        : v.get<std::int64_t>() >= std::numeric_limits<int>::min() &&
                              v.get<std::int64_t>() <= std::numeric_limits<int>::max();
  BEVSTRUCT_CHECK_IO(fits, "map.json: " << where << " '" << key << "' = " << v.dump() << " is outside the int range");
  return int(v.get<std::int64_t>());
}
/// An optional integer field: `dflt` when absent or not an integer; an integer
/// outside the int range is an IoError (see get_int).
inline int opt_int(const nlohmann::json& o, const char* key, int dflt, const std::string& where = "") {
  return o.contains(key) && o[key].is_number_integer() ? get_int(o[key], where, key) : dflt;
}
/// Largest |coordinate| a map.json may hold, in metres: the bound GlobalMapper puts on
/// poses (1e9 m is far beyond any building). A file beyond it is refused, so the room
/// and relation steps never walk an astronomically large cell range.
inline constexpr double kMaxMapCoordM = 1e9;
/// Checks that a coordinate read from map.json is finite and within kMaxMapCoordM.
inline double checked_coord(double v, const std::string& where, const char* key) {
  BEVSTRUCT_CHECK_IO(std::isfinite(v) && std::abs(v) <= kMaxMapCoordM,
                     "map.json: " << where << " '" << key << "' = " << v << " is not a finite coordinate within 1e9 m");
  return v;
}
inline Vec2d get_xy(const nlohmann::json& o, const char* key, const std::string& where) {
  BEVSTRUCT_CHECK_IO(o.contains(key) && o[key].is_array() && o[key].size() == 2 && o[key][0].is_number() &&
                         o[key][1].is_number(),
                     "map.json: " << where << " needs '" << key << "': [x, y]");
  return Vec2d(checked_coord(o[key][0].get<double>(), where, key), checked_coord(o[key][1].get<double>(), where, key));
}
template <int R, int C>
inline bool read_matrix(const nlohmann::json& o, const char* key, Eigen::Matrix<double, R, C>& M, const std::string& where) {
  if (!o.contains(key)) return false;
  const auto& a = o[key];
  BEVSTRUCT_CHECK_IO(a.is_array() && a.size() == R, "map.json: " << where << " '" << key << "' must be " << R << "x" << C);
  for (int r = 0; r < R; ++r) {
    BEVSTRUCT_CHECK_IO(a[r].is_array() && a[r].size() == C, "map.json: " << where << " '" << key << "' must be " << R << "x" << C);
    for (int c = 0; c < C; ++c) {
      BEVSTRUCT_CHECK_IO(a[r][c].is_number(), "map.json: " << where << " '" << key << "' holds a non-number");
      M(r, c) = a[r][c].get<double>();
    }
  }
  return true;
}
}  // namespace detail

/// The map as a JSON value (contract schema + extras).
inline nlohmann::json map_to_json(const StructuralMap& m) {
  using nlohmann::json;
  json j;
  j["frame"] = m.frame;
  j["units"] = "m";
  j["frame_index"] = m.frame_index;
  j["dominant_angle"] = detail::num_or_null(m.dominant_angle_rad);
  j["walls"] = json::array();
  for (const MapWall& w : m.walls) {
    json o;
    o["id"] = w.id;
    o["category"] = to_string(w.category);
    o["status"] = to_string(w.status);
    o["p1"] = detail::xy(w.segment.p1);
    o["p2"] = detail::xy(w.segment.p2);
    o["rho"] = w.line.rho;
    o["alpha"] = w.line.alpha;
    o["d1"] = w.line.d1;
    o["d2"] = w.line.d2;
    o["hits"] = w.hits;
    o["misses"] = w.misses;
    o["first_frame"] = w.first_frame;
    o["last_frame"] = w.last_frame;
    o["cov"] = detail::matrix_json<2, 2>(w.cov);
    o["cov4"] = detail::matrix_json<4, 4>(w.cov4);
    o["thickness"] = detail::num_or_null(w.thickness_m);
    o["tall"] = w.tall_m;
    o["low"] = w.low_m;
    o["rooms"] = w.room_ids;
    if (w.observer_m.allFinite()) o["observer"] = detail::xy(w.observer_m);
    if (w.nearest_observer_m.allFinite()) o["nearest_observer"] = detail::xy(w.nearest_observer_m);
    j["walls"].push_back(o);
  }
  j["columns"] = json::array();
  for (const MapColumn& c : m.columns) {
    json o;
    o["id"] = c.id;
    o["category"] = to_string(c.category);
    o["status"] = to_string(c.status);
    o["center"] = detail::xy(c.center_m);
    o["radius"] = c.radius_m;
    o["hits"] = c.hits;
    o["misses"] = c.misses;
    o["first_frame"] = c.first_frame;
    o["last_frame"] = c.last_frame;
    o["center_cov"] = detail::matrix_json<2, 2>(c.center_cov);
    o["radius_var"] = c.radius_var;
    j["columns"].push_back(o);
  }
  j["rooms"] = json::array();
  for (const Room& r : m.rooms) {
    json o;
    o["id"] = r.id;
    o["polygon"] = json::array();
    for (const auto& p : r.polygon) o["polygon"].push_back(detail::xy(p));
    o["walls"] = r.wall_ids;
    o["area"] = r.area_m2;
    o["doors"] = r.door_ids;
    j["rooms"].push_back(o);
  }
  j["rooms_method"] = m.rooms_method;
  j["doors"] = json::array();
  for (const Door& d : m.doors)
    j["doors"].push_back({{"id", d.id},
                          {"p1", detail::xy(d.segment.p1)},
                          {"p2", detail::xy(d.segment.p2)},
                          {"width", d.width_m},
                          {"rooms", {d.rooms[0], d.rooms[1]}}});
  j["relations"] = json::array();
  for (const WallRelation& r : m.relations) {
    json o;
    o["a"] = r.wall_a;
    o["b"] = r.wall_b;
    o["kind"] = to_string(r.kind);
    o["angle"] = r.angle_rad;
    o["distance"] = r.distance_m;
    if (r.kind == RelationKind::kCorner) o["point"] = detail::xy(r.point_m);
    j["relations"].push_back(o);
  }
  j["column_relations"] = json::array();
  for (const ColumnRelation& r : m.column_relations)
    j["column_relations"].push_back({{"column", r.column}, {"wall", r.wall}, {"distance", r.distance_m}});
  j["reflections"] = m.reflection_ids;
  j["clutter"] = m.clutter_ids;
  j["unsupported"] = m.unsupported_ids;
  j["columns_on_walls"] = m.on_wall_column_ids;
  j["seen_through"] = m.seen_through_ids;
  return j;
}

/// The map as JSON text (`indent` < 0: one line).
inline std::string map_to_json_string(const StructuralMap& m, int indent = 1) { return map_to_json(m).dump(indent); }

namespace detail {
inline StructuralMap map_from_json_unchecked(const nlohmann::json& j);
}
/// Parses a map from a JSON value; throws bevstruct::IoError naming the bad field.
inline StructuralMap map_from_json(const nlohmann::json& j) {
  try {
    return detail::map_from_json_unchecked(j);
  } catch (const nlohmann::json::exception& e) {  // a value of the wrong type deep inside
    throw IoError(std::string("map.json: ") + e.what());
  }
}
inline StructuralMap detail::map_from_json_unchecked(const nlohmann::json& j) {
  BEVSTRUCT_CHECK_IO(j.is_object(), "map.json: top level is not an object");
  BEVSTRUCT_CHECK_IO(j.contains("units") && j["units"] == "m", "map.json: 'units' must be \"m\"");
  BEVSTRUCT_CHECK_IO(j.contains("frame") && j["frame"].is_string(), "map.json: missing string 'frame'");
  StructuralMap m;
  m.frame = j["frame"].get<std::string>();
  m.frame_index = detail::opt_int(j, "frame_index", -1, "top level");
  m.dominant_angle_rad = detail::opt_num(j, "dominant_angle", std::numeric_limits<double>::quiet_NaN());
  for (const char* key : {"walls", "columns", "rooms"})
    BEVSTRUCT_CHECK_IO(j.contains(key) && j[key].is_array(), "map.json: missing array '" << key << "'");
  for (std::size_t i = 0; i < j["walls"].size(); ++i) {
    const auto& o = j["walls"][i];
    const std::string where = "walls[" + std::to_string(i) + "]";
    BEVSTRUCT_CHECK_IO(o.is_object() && o.contains("id") && o["id"].is_number_integer(), "map.json: " << where << " needs an integer 'id'");
    MapWall w;
    w.id = detail::get_int(o["id"], where, "id");
    const Vec2d p1 = detail::get_xy(o, "p1", where), p2 = detail::get_xy(o, "p2", where);
    BEVSTRUCT_CHECK_IO((p2 - p1).norm() > 0, "map.json: " << where << " has equal endpoints");
    w.line = PolarSegmentd::from_segment(Segment2d(p1, p2));
    w.segment = w.line.to_segment();
    w.hits = detail::opt_int(o, "hits", 0, where);
    w.misses = detail::opt_int(o, "misses", 0, where);
    w.first_frame = detail::opt_int(o, "first_frame", -1, where);
    w.last_frame = detail::opt_int(o, "last_frame", -1, where);
    w.status = o.contains("status") && o["status"] == "candidate" ? ElementStatus::kCandidate : ElementStatus::kConfirmed;
    w.thickness_m = detail::opt_num(o, "thickness", std::numeric_limits<double>::quiet_NaN());
    w.tall_m = detail::opt_num(o, "tall", 0.0);
    w.low_m = detail::opt_num(o, "low", 0.0);
    if (o.contains("observer")) w.observer_m = detail::get_xy(o, "observer", where);
    if (o.contains("nearest_observer")) w.nearest_observer_m = detail::get_xy(o, "nearest_observer", where);
    detail::read_matrix<2, 2>(o, "cov", w.cov, where);
    if (!detail::read_matrix<4, 4>(o, "cov4", w.cov4, where)) w.cov4.topLeftCorner<2, 2>() = w.cov;
    if (o.contains("rooms") && o["rooms"].is_array())
      for (const auto& r : o["rooms"]) w.room_ids.push_back(detail::get_int(r, where, "rooms"));
    m.walls.push_back(std::move(w));
  }
  for (std::size_t i = 0; i < j["columns"].size(); ++i) {
    const auto& o = j["columns"][i];
    const std::string where = "columns[" + std::to_string(i) + "]";
    BEVSTRUCT_CHECK_IO(o.is_object() && o.contains("id") && o["id"].is_number_integer(), "map.json: " << where << " needs an integer 'id'");
    MapColumn c;
    c.id = detail::get_int(o["id"], where, "id");
    c.center_m = detail::get_xy(o, "center", where);
    c.radius_m = detail::get_num(o, "radius", where);
    BEVSTRUCT_CHECK_IO(std::isfinite(c.radius_m) && c.radius_m >= 0 && c.radius_m <= detail::kMaxMapCoordM,
                       "map.json: " << where << " 'radius' = " << c.radius_m << " must be finite, >= 0 and within 1e9 m");
    c.hits = detail::opt_int(o, "hits", 0, where);
    c.misses = detail::opt_int(o, "misses", 0, where);
    c.first_frame = detail::opt_int(o, "first_frame", -1, where);
    c.last_frame = detail::opt_int(o, "last_frame", -1, where);
    c.status = o.contains("status") && o["status"] == "candidate" ? ElementStatus::kCandidate : ElementStatus::kConfirmed;
    detail::read_matrix<2, 2>(o, "center_cov", c.center_cov, where);
    c.radius_var = detail::opt_num(o, "radius_var", 0.0);
    m.columns.push_back(c);
  }
  for (std::size_t i = 0; i < j["rooms"].size(); ++i) {
    const auto& o = j["rooms"][i];
    const std::string where = "rooms[" + std::to_string(i) + "]";
    BEVSTRUCT_CHECK_IO(o.is_object() && o.contains("id") && o["id"].is_number_integer(), "map.json: " << where << " needs an integer 'id'");
    BEVSTRUCT_CHECK_IO(o.contains("polygon") && o["polygon"].is_array(), "map.json: " << where << " needs 'polygon'");
    Room r;
    r.id = detail::get_int(o["id"], where, "id");
    for (const auto& p : o["polygon"]) {
      BEVSTRUCT_CHECK_IO(p.is_array() && p.size() == 2 && p[0].is_number() && p[1].is_number(),
                         "map.json: " << where << " polygon vertices must be [x, y]");
      r.polygon.emplace_back(detail::checked_coord(p[0].get<double>(), where, "polygon"),
                             detail::checked_coord(p[1].get<double>(), where, "polygon"));
    }
    if (o.contains("walls") && o["walls"].is_array())
      for (const auto& w : o["walls"]) r.wall_ids.push_back(detail::get_int(w, where, "walls"));
    if (o.contains("doors") && o["doors"].is_array())
      for (const auto& d : o["doors"]) r.door_ids.push_back(detail::get_int(d, where, "doors"));
    double a = 0;
    for (std::size_t k = 0, n = r.polygon.size(); k < n; ++k) {
      const Vec2d& p = r.polygon[k];
      const Vec2d& q = r.polygon[(k + 1) % n];
      a += p.x() * q.y() - q.x() * p.y();
    }
    r.area_m2 = detail::opt_num(o, "area", 0.5 * std::abs(a));
    m.rooms.push_back(std::move(r));
  }
  if (j.contains("rooms_method") && j["rooms_method"].is_string()) m.rooms_method = j["rooms_method"].get<std::string>();
  if (j.contains("doors") && j["doors"].is_array())
    for (std::size_t i = 0; i < j["doors"].size(); ++i) {
      const auto& o = j["doors"][i];
      const std::string where = "doors[" + std::to_string(i) + "]";
      BEVSTRUCT_CHECK_IO(o.is_object() && o.contains("id") && o["id"].is_number_integer(),
                         "map.json: " << where << " needs an integer 'id'");
      Door d;
      d.id = detail::get_int(o["id"], where, "id");
      d.segment = Segment2d(detail::get_xy(o, "p1", where), detail::get_xy(o, "p2", where));
      d.width_m = d.segment.length();
      BEVSTRUCT_CHECK_IO(o.contains("rooms") && o["rooms"].is_array() && o["rooms"].size() == 2,
                         "map.json: " << where << " needs 'rooms': [a, b]");
      d.rooms = {detail::get_int(o["rooms"][0], where, "rooms"), detail::get_int(o["rooms"][1], where, "rooms")};
      m.doors.push_back(d);
    }
  if (j.contains("reflections") && j["reflections"].is_array())
    for (const auto& v : j["reflections"]) {
      m.reflection_ids.push_back(detail::get_int(v, "top level", "reflections"));
    }
  if (j.contains("clutter") && j["clutter"].is_array())
    for (const auto& v : j["clutter"]) m.clutter_ids.push_back(detail::get_int(v, "top level", "clutter"));
  if (j.contains("unsupported") && j["unsupported"].is_array())
    for (const auto& v : j["unsupported"]) m.unsupported_ids.push_back(detail::get_int(v, "top level", "unsupported"));
  if (j.contains("columns_on_walls") && j["columns_on_walls"].is_array())
    for (const auto& v : j["columns_on_walls"])
      m.on_wall_column_ids.push_back(detail::get_int(v, "top level", "columns_on_walls"));
  if (j.contains("seen_through") && j["seen_through"].is_array())
    for (const auto& v : j["seen_through"]) m.seen_through_ids.push_back(detail::get_int(v, "top level", "seen_through"));
  if (j.contains("relations") && j["relations"].is_array())
    for (const auto& o : j["relations"]) {
      WallRelation r;
      r.wall_a = detail::opt_int(o, "a", 0, "relations");
      r.wall_b = detail::opt_int(o, "b", 0, "relations");
      const std::string k = o.contains("kind") && o["kind"].is_string() ? o["kind"].get<std::string>() : "parallel";
      r.kind = k == "corner" ? RelationKind::kCorner : (k == "perpendicular" ? RelationKind::kPerpendicular : RelationKind::kParallel);
      r.angle_rad = detail::opt_num(o, "angle", 0.0);
      r.distance_m = detail::opt_num(o, "distance", 0.0);
      if (o.contains("point")) r.point_m = detail::get_xy(o, "point", "relations");
      m.relations.push_back(r);
    }
  if (j.contains("column_relations") && j["column_relations"].is_array())
    for (const auto& o : j["column_relations"])
      m.column_relations.push_back({detail::opt_int(o, "column", 0, "column_relations"),
                                    detail::opt_int(o, "wall", 0, "column_relations"), detail::opt_num(o, "distance", 0.0)});
  return m;
}

/// Parses map.json text; throws bevstruct::IoError on invalid JSON or schema.
inline StructuralMap map_from_json_string(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw IoError(std::string("map.json: invalid JSON: ") + e.what());
  }
  return map_from_json(j);
}

/// Writes map.json; throws bevstruct::IoError when the file cannot be written.
inline void write_map_json(const StructuralMap& m, const std::string& path) {
  std::ofstream f(path);
  BEVSTRUCT_CHECK_IO(f.good(), "cannot open '" << path << "' for writing");
  f << map_to_json_string(m) << "\n";
  BEVSTRUCT_CHECK_IO(f.good(), "failed writing '" << path << "'");
}

/// Reads map.json; throws bevstruct::IoError naming the file.
inline StructuralMap read_map_json(const std::string& path) {
  std::ifstream f(path);
  BEVSTRUCT_CHECK_IO(f.good(), "cannot open map file '" << path << "'");
  std::stringstream ss;
  ss << f.rdbuf();
  try {
    return map_from_json_string(ss.str());
  } catch (const IoError& e) {
    throw IoError(path + ": " + e.what());
  }
}

// ------------------------------------------------------------------ pictures

namespace detail {
// Bounding box of everything in the map, with a margin [m].
inline void map_bounds(const StructuralMap& m, double margin_m, Vec2d& lo, Vec2d& hi) {
  lo = Vec2d::Constant(std::numeric_limits<double>::infinity());
  hi = -lo;
  for (const auto& w : m.walls) {
    lo = lo.cwiseMin(w.segment.p1).cwiseMin(w.segment.p2);
    hi = hi.cwiseMax(w.segment.p1).cwiseMax(w.segment.p2);
  }
  for (const auto& c : m.columns) {
    lo = lo.cwiseMin(c.center_m - Vec2d::Constant(c.radius_m));
    hi = hi.cwiseMax(c.center_m + Vec2d::Constant(c.radius_m));
  }
  for (const auto& r : m.rooms)
    for (const auto& p : r.polygon) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  if (!lo.allFinite()) {
    lo = Vec2d(-1, -1);
    hi = Vec2d(1, 1);
  }
  lo -= Vec2d::Constant(margin_m);
  hi += Vec2d::Constant(margin_m);
}
}  // namespace detail

/// The floor plan as SVG text: x right, y up (SVG y = −y), 1 user unit = 1 m.
/// Rooms are filled, walls are lines (candidates dashed), doors green lines, columns circles, ids labelled.
inline std::string map_to_svg(const StructuralMap& m, double margin_m = 1.0) {
  Vec2d lo, hi;
  detail::map_bounds(m, margin_m, lo, hi);
  const Vec2d size = hi - lo;
  const double font = std::max(0.15, 0.012 * std::max(size.x(), size.y()));
  std::ostringstream s;
  s.precision(6);
  s << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
    << "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"" << lo.x() << " " << -hi.y() << " " << size.x() << " "
    << size.y() << "\" width=\"" << std::min(4000.0, 50 * size.x()) << "\" height=\"" << std::min(4000.0, 50 * size.y())
    << "\">\n<rect x=\"" << lo.x() << "\" y=\"" << -hi.y() << "\" width=\"" << size.x() << "\" height=\"" << size.y()
    << "\" fill=\"white\"/>\n<g id=\"rooms\">\n";
  for (const auto& r : m.rooms) {
    s << "<polygon fill=\"#dbe9f6\" stroke=\"none\" points=\"";
    Vec2d c = Vec2d::Zero();
    for (const auto& p : r.polygon) {
      s << p.x() << "," << -p.y() << " ";
      c += p;
    }
    c /= double(std::max<std::size_t>(1, r.polygon.size()));
    s << "\"/>\n<text x=\"" << c.x() << "\" y=\"" << -c.y() << "\" font-size=\"" << 1.5 * font
      << "\" fill=\"#5a7fa8\" text-anchor=\"middle\">room " << r.id << " (" << r.area_m2 << " m²)</text>\n";
  }
  s << "</g>\n<g id=\"walls\" stroke-linecap=\"round\">\n";
  for (const auto& w : m.walls) {
    s << "<line x1=\"" << w.segment.p1.x() << "\" y1=\"" << -w.segment.p1.y() << "\" x2=\"" << w.segment.p2.x()
      << "\" y2=\"" << -w.segment.p2.y() << "\" stroke=\"" << (w.status == ElementStatus::kConfirmed ? "#222" : "#c33")
      << "\" stroke-width=\"0.08\"" << (w.status == ElementStatus::kConfirmed ? "" : " stroke-dasharray=\"0.2,0.15\"")
      << "/>\n";
    const Vec2d c = w.segment.midpoint();
    s << "<text x=\"" << c.x() << "\" y=\"" << -c.y() << "\" font-size=\"" << font << "\" fill=\"#a33\">" << w.id
      << "</text>\n";
  }
  s << "</g>\n<g id=\"doors\" stroke=\"#3ca03c\" stroke-width=\"0.08\">\n";
  for (const auto& d : m.doors)
    s << "<line x1=\"" << d.segment.p1.x() << "\" y1=\"" << -d.segment.p1.y() << "\" x2=\"" << d.segment.p2.x()
      << "\" y2=\"" << -d.segment.p2.y() << "\"/>\n";
  s << "</g>\n<g id=\"columns\">\n";
  for (const auto& c : m.columns)
    s << "<circle cx=\"" << c.center_m.x() << "\" cy=\"" << -c.center_m.y() << "\" r=\"" << c.radius_m
      << "\" fill=\"#777\"/>\n<text x=\"" << c.center_m.x() << "\" y=\"" << -c.center_m.y() - c.radius_m
      << "\" font-size=\"" << font << "\" fill=\"#333\">c" << c.id << "</text>\n";
  s << "</g>\n</svg>\n";
  return s.str();
}

/// Writes map.svg; throws bevstruct::IoError when the file cannot be written.
inline void save_map_svg(const StructuralMap& m, const std::string& path, double margin_m = 1.0) {
  std::ofstream f(path);
  BEVSTRUCT_CHECK_IO(f.good(), "cannot open '" << path << "' for writing");
  f << map_to_svg(m, margin_m);
  BEVSTRUCT_CHECK_IO(f.good(), "failed writing '" << path << "'");
}

/// The floor plan as a BGR CV_8UC3 image at `resolution_m_per_px` (x right, y
/// up; the image is at most max_side_px on a side, else bevstruct::Error).
inline cv::Mat render_map_image(const StructuralMap& m, double resolution_m_per_px = 0.05, double margin_m = 1.0,
                                int max_side_px = 8192) {
  check_positive(resolution_m_per_px, "resolution_m_per_px");
  Vec2d lo, hi;
  detail::map_bounds(m, margin_m, lo, hi);
  const int W = int(std::ceil((hi.x() - lo.x()) / resolution_m_per_px));
  const int H = int(std::ceil((hi.y() - lo.y()) / resolution_m_per_px));
  BEVSTRUCT_CHECK(W <= max_side_px && H <= max_side_px,
                  "render_map_image: the picture would be " << W << "x" << H << " px (max " << max_side_px
                                                            << "); use a coarser resolution_m_per_px");
  cv::Mat img(std::max(H, 1), std::max(W, 1), CV_8UC3, cv::Scalar(255, 255, 255));
  auto px = [&](const Vec2d& p) {
    return cv::Point(int(std::lround((p.x() - lo.x()) / resolution_m_per_px)),
                     int(std::lround((hi.y() - p.y()) / resolution_m_per_px)));
  };
  for (const auto& r : m.rooms) {
    std::vector<cv::Point> poly;
    for (const auto& p : r.polygon) poly.push_back(px(p));
    if (poly.size() >= 3) cv::fillPoly(img, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(246, 233, 219));
  }
  const int thick = std::max(1, int(std::lround(0.08 / resolution_m_per_px)));
  for (const auto& w : m.walls)
    cv::line(img, px(w.segment.p1), px(w.segment.p2),
             w.status == ElementStatus::kConfirmed ? cv::Scalar(34, 34, 34) : cv::Scalar(51, 51, 204), thick, cv::LINE_AA);
  for (const auto& c : m.columns)
    cv::circle(img, px(c.center_m), std::max(1, int(std::lround(c.radius_m / resolution_m_per_px))),
               cv::Scalar(119, 119, 119), cv::FILLED, cv::LINE_AA);
  for (const auto& d : m.doors)
    cv::line(img, px(d.segment.p1), px(d.segment.p2), cv::Scalar(60, 160, 60), thick, cv::LINE_AA);
  return img;
}

/// Writes map.png (cv::imwrite); throws bevstruct::IoError on failure.
inline void save_map_png(const StructuralMap& m, const std::string& path, double resolution_m_per_px = 0.05,
                         double margin_m = 1.0) {
  const cv::Mat img = render_map_image(m, resolution_m_per_px, margin_m);
  bool ok = false;
  try {
    ok = cv::imwrite(path, img);
  } catch (const cv::Exception& e) {
    throw IoError("cannot write PNG '" + path + "': " + e.what());
  }
  BEVSTRUCT_CHECK_IO(ok, "cannot write PNG '" << path << "'");
}

}  // namespace bevstruct
