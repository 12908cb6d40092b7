#pragma once
/// @file The output of global fusion: a plain value a C++ consumer reads
/// directly (no JSON needed). Everything is in the `map` frame, metres and
/// radians.
///
/// Invariants:
///  - ids are positive, unique within their kind, stable for the whole run and
///    never reused after an element is removed;
///  - every wall's `segment` equals `line.to_segment()` (ρ ≥ 0, α ∈ (−π, π], d1 ≤ d2);
///  - `room_ids` of a wall and `wall_ids` of a room agree.

#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// What kind of structure an element is.
enum class ElementCategory { kWall = 0, kColumn = 1 };

/// Life-cycle state of a map element.
enum class ElementStatus { kCandidate = 0, kConfirmed = 1 };

/// "wall" / "column".
inline const char* to_string(ElementCategory c) { return c == ElementCategory::kWall ? "wall" : "column"; }
/// "candidate" / "confirmed".
inline const char* to_string(ElementStatus s) { return s == ElementStatus::kCandidate ? "candidate" : "confirmed"; }

/// One wall of the map.
struct MapWall {
  int id = 0;                                              ///< stable id, > 0, never reused
  ElementCategory category = ElementCategory::kWall;       ///< always kWall
  ElementStatus status = ElementStatus::kCandidate;        ///< life-cycle state
  PolarSegmentd line;                                      ///< polar state (ρ ≥ 0, α, d1 ≤ d2), map frame
  Segment2d segment;                                       ///< endpoints p1 = point_at(d1), p2 = point_at(d2) [m]
  Mat2<double> cov = Mat2<double>::Zero();                 ///< covariance of (ρ [m], α [rad])
  Eigen::Matrix4d cov4 = Eigen::Matrix4d::Zero();          ///< covariance of (ρ, α, d1, d2); (d, d) block = extent variances
  int hits = 0;                                            ///< frames in which it was matched
  int misses = 0;                                          ///< frames in which it should have been seen but was not
  int first_frame = -1;                                    ///< first frame index in which it was seen
  int last_frame = -1;                                     ///< last frame index in which it was seen
  double thickness_m = std::numeric_limits<double>::quiet_NaN();  ///< faces at ±t/2 from the line (seen from both
                                                                 ///< sides); NaN: the line is the one face seen
  double tall_m = 0.0;  ///< summed height evidence: length seen reaching the height band's top [m] (height/height_stage.hpp)
  double low_m = 0.0;   ///< summed height evidence: length seen stopping short of the visible top [m], plus
                        ///< the length over places the height memory holds as low (added by the clutter filter when a height memory is kept)
  std::vector<int> room_ids;                               ///< rooms this wall bounds (filled by rooms extraction)
  Vec2d observer_m = Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());  ///< mean sensor position of the frames
                                                                               ///< that saw it [m]; NaN = unknown
  Vec2d nearest_observer_m = Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());  ///< the sensor position of those
                                                                                       ///< frames closest to it [m]; NaN = unknown

  /// Length [m].
  double length_m() const { return line.length(); }
};

/// One column of the map.
struct MapColumn {
  int id = 0;                                              ///< stable id, > 0, never reused
  ElementCategory category = ElementCategory::kColumn;     ///< always kColumn
  ElementStatus status = ElementStatus::kCandidate;        ///< life-cycle state
  Vec2d center_m = Vec2d::Zero();                          ///< centre [m]
  double radius_m = 0.0;                                   ///< radius [m]
  Mat2<double> center_cov = Mat2<double>::Zero();          ///< covariance of the centre estimate [m²]
  double radius_var = 0.0;                                 ///< variance of the radius estimate [m²]
  int hits = 0;                                            ///< frames in which it was matched
  int misses = 0;                                          ///< frames in which it should have been seen but was not
  int first_frame = -1;                                    ///< first frame it was seen
  int last_frame = -1;                                     ///< last frame it was seen
};

/// A room: closed space the sensor saw (free-space segmentation), or one
/// bounded face of the planar wall graph (StructuralMap::rooms_method).
struct Room {
  int id = 0;                    ///< stable id while its bounding walls persist; never reused
  std::vector<Vec2d> polygon;    ///< counter-clockwise vertices [m], not repeated at the end
  double area_m2 = 0.0;          ///< polygon area [m²], > 0
  std::vector<int> wall_ids;     ///< walls along the boundary (sorted, unique)
  std::vector<int> door_ids;     ///< doors into it (sorted; free-space rooms only)
};

/// A doorway: a gap of door width in the wall outline, joining two rooms.
struct Door {
  int id = 0;                         ///< > 0; stable while it stays within its width of where it was
  Segment2d segment;                  ///< jamb to jamb [m]
  double width_m = 0.0;               ///< segment length [m]
  std::array<int, 2> rooms{0, 0};     ///< the two rooms it joins (ids, rooms[0] < rooms[1])
};

/// Kind of a wall–wall relation.
enum class RelationKind { kCorner = 0, kParallel = 1, kPerpendicular = 2 };
/// "corner" / "parallel" / "perpendicular".
inline const char* to_string(RelationKind k) {
  return k == RelationKind::kCorner ? "corner" : (k == RelationKind::kParallel ? "parallel" : "perpendicular");
}

/// An edge of the relation graph between two walls (a < b).
struct WallRelation {
  int wall_a = 0;                  ///< wall id
  int wall_b = 0;                  ///< wall id, > wall_a
  RelationKind kind = RelationKind::kParallel;
  double angle_rad = 0.0;          ///< undirected angle between the lines, [0, π/2]
  double distance_m = 0.0;         ///< parallel: line separation at the overlap; else closest segment distance
  Vec2d point_m = Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());  ///< corner point (kCorner only)
};

/// Distance from a column to its nearest wall.
struct ColumnRelation {
  int column = 0;        ///< column id
  int wall = 0;          ///< nearest wall id (0 if the map has no wall)
  double distance_m = 0; ///< centre → wall segment distance minus radius [m]
};

/// The structural map: confirmed elements by default.
struct StructuralMap {
  std::string frame = "map";                 ///< coordinate frame name
  int frame_index = -1;                      ///< last frame integrated
  std::vector<MapWall> walls;                ///< sorted by id
  /// Short walls (GlobalMapConfig::min_short_length_m): confirmed, shorter
  /// than a wall the output shows; the room stage closes doorways at their
  /// ends. Not written to map.json. Sorted by id.
  std::vector<MapWall> short_walls;
  std::vector<MapColumn> columns;            ///< sorted by id
  std::vector<Room> rooms;                   ///< sorted by id
  std::vector<Door> doors;                   ///< sorted by id; the room graph's edges
  std::string rooms_method;                  ///< how the rooms were made: "free_space", "wall_graph" or "" (none)
  std::vector<WallRelation> relations;       ///< wall–wall relation graph
  std::vector<ColumnRelation> column_relations;  ///< column → nearest wall
  std::vector<int> reflection_ids;           ///< ids of walls withheld as mirror images behind glass (sorted)
  std::vector<int> clutter_ids;              ///< ids of walls withheld as low clutter by their height evidence (sorted)
  std::vector<int> unsupported_ids;          ///< ids of walls withheld: no return beside them (postprocess/support_trim.hpp; sorted)
  std::vector<int> on_wall_column_ids;       ///< ids of columns withheld: a piece of a mapped wall (sorted)
  std::vector<int> seen_through_ids;         ///< ids of columns withheld: the sensor later saw free space inside them (sorted)
  double dominant_angle_rad = std::numeric_limits<double>::quiet_NaN();  ///< Manhattan axis in [0, π/2); NaN = not computed

  /// The wall with this id, or nullptr.
  const MapWall* find_wall(int id) const {
    for (const auto& w : walls)
      if (w.id == id) return &w;
    return nullptr;
  }
  /// The column with this id, or nullptr.
  const MapColumn* find_column(int id) const {
    for (const auto& c : columns)
      if (c.id == id) return &c;
    return nullptr;
  }
  /// The room with this id, or nullptr.
  const Room* find_room(int id) const {
    for (const auto& r : rooms)
      if (r.id == id) return &r;
    return nullptr;
  }
};

}  // namespace bevstruct
