#pragma once
/// @file A small reader for the walls and columns of gt.json and map.json
/// (schemas in shared CONTRACTS.md):
///   gt.json:  {"units": "m", "frame": "map", "walls": [{"p1": [x, y], "p2": [x, y]}],
///              "columns": [{"center": [x, y], "radius": r}]}
///   map.json: the same fields, plus extra ones (id, rho, alpha, hits, cov, rooms) that
///              this reader ignores. A wall's optional "thickness" (metres, null =
///              unknown) is read: its faces lie at ±thickness/2 (CONTRACTS.md).
///              The full map reader/writer is io/map_json.hpp.
/// Only the fields the evaluation needs are read. "walls" and "columns" may be
/// absent (= empty). "units", when present, must be "m". Any other deviation
/// (not an object, a point that is not two finite numbers, a negative radius)
/// throws bevstruct::IoError naming the file and the field, e.g.
/// "gt.json: walls[3].p2 must be an array of 2 finite numbers".
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "bevstruct/core/error.hpp"
#include "bevstruct/eval/structure.hpp"

namespace bevstruct {

namespace detail {
inline Vec2d json_point(const nlohmann::json& j, const std::string& where) {
  BEVSTRUCT_CHECK_IO(j.is_array() && j.size() == 2 && j[0].is_number() && j[1].is_number(),
                     where << " must be an array of 2 finite numbers, got " << j.dump());
  const Vec2d p(j[0].get<double>(), j[1].get<double>());
  BEVSTRUCT_CHECK_IO(p.allFinite(), where << " must be an array of 2 finite numbers, got " << j.dump());
  return p;
}
}  // namespace detail

/// Parses the walls and columns of a gt.json or map.json document.
/// `source` names the document in error messages (a file name).
inline StructureSetd parse_structure_json(const nlohmann::json& doc, const std::string& source = "json") {
  BEVSTRUCT_CHECK_IO(doc.is_object(), source << ": the top level must be a JSON object");
  StructureSetd out;
  if (doc.contains("units")) {
    BEVSTRUCT_CHECK_IO(doc["units"].is_string() && doc["units"].get<std::string>() == "m",
                       source << ": units must be \"m\", got " << doc["units"].dump());
  }
  if (doc.contains("frame")) {
    BEVSTRUCT_CHECK_IO(doc["frame"].is_string(), source << ": frame must be a string, got " << doc["frame"].dump());
    out.frame = doc["frame"].get<std::string>();
  }
  if (doc.contains("walls") && !doc["walls"].is_null()) {
    const auto& walls = doc["walls"];
    BEVSTRUCT_CHECK_IO(walls.is_array(), source << ": walls must be an array");
    out.walls.reserve(walls.size());
    for (std::size_t i = 0; i < walls.size(); ++i) {
      const std::string w = source + ": walls[" + std::to_string(i) + "]";
      BEVSTRUCT_CHECK_IO(walls[i].is_object() && walls[i].contains("p1") && walls[i].contains("p2"),
                         w << " must be an object with p1 and p2");
      out.walls.emplace_back(detail::json_point(walls[i]["p1"], w + ".p1"), detail::json_point(walls[i]["p2"], w + ".p2"));
      double th = std::numeric_limits<double>::quiet_NaN();
      if (walls[i].contains("thickness") && !walls[i]["thickness"].is_null()) {
        const auto& t = walls[i]["thickness"];
        BEVSTRUCT_CHECK_IO(t.is_number() && std::isfinite(t.get<double>()) && t.get<double>() >= 0.0,
                           w << ".thickness must be null or a finite number >= 0, got " << t.dump());
        th = t.get<double>();
      }
      out.wall_thickness_m.push_back(th);
    }
  }
  if (doc.contains("columns") && !doc["columns"].is_null()) {
    const auto& cols = doc["columns"];
    BEVSTRUCT_CHECK_IO(cols.is_array(), source << ": columns must be an array");
    out.columns.reserve(cols.size());
    for (std::size_t i = 0; i < cols.size(); ++i) {
      const std::string w = source + ": columns[" + std::to_string(i) + "]";
      BEVSTRUCT_CHECK_IO(cols[i].is_object() && cols[i].contains("center") && cols[i].contains("radius"),
                         w << " must be an object with center and radius");
      Circle2d c;
      c.center_m = detail::json_point(cols[i]["center"], w + ".center");
      const auto& r = cols[i]["radius"];
      BEVSTRUCT_CHECK_IO(r.is_number() && std::isfinite(r.get<double>()) && r.get<double>() >= 0.0,
                         w << ".radius must be a finite number >= 0, got " << r.dump());
      c.radius_m = r.get<double>();
      out.columns.push_back(c);
    }
  }
  return out;
}

/// Parses a JSON text (see parse_structure_json); malformed JSON throws IoError.
inline StructureSetd parse_structure_json_text(const std::string& text, const std::string& source = "json") {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range for a number
    // that overflows a double (found by tests/fuzz/fuzz_json_readers: '-0.0004e948575619000002')
    throw IoError(source + ": not valid JSON: " + e.what());
  }
  try {
    return parse_structure_json(doc, source);
  } catch (const nlohmann::json::exception& e) {  // a value of the wrong type deep inside
    throw IoError(source + ": " + e.what());
  }
}

/// Reads the walls and columns of a gt.json or map.json file. Throws IoError
/// when the file cannot be opened or does not follow the schema.
inline StructureSetd read_structure_json(const std::string& path) {
  std::ifstream in(path);
  BEVSTRUCT_CHECK_IO(in.good(), "cannot open " << path);
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_structure_json_text(ss.str(), path);
}

/// Reads a gt.json (ground truth). Same as read_structure_json().
inline StructureSetd read_gt_json(const std::string& path) { return read_structure_json(path); }

}  // namespace bevstruct
