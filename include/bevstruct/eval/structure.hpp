#pragma once
/// @file The structure that evaluation compares: wall segments and round
/// columns in one frame (the map frame for gt.json and map.json).
#include <string>
#include <vector>

#include "bevstruct/geometry/circle.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// Walls and columns in one frame, as gt.json and map.json hold them.
template <class T>
struct StructureSet {
  std::string frame;                ///< the file's "frame" field ("" when absent)
  std::vector<Segment2<T>> walls;   ///< wall faces (gt.json) or wall centre lines (map.json) [m]
  std::vector<Circle2<T>> columns;  ///< columns [m]
  /// One thickness per wall [m] (its faces lie at ±t/2 from the line; NaN: a
  /// plain line), or empty: every wall plain. map.json's "thickness".
  std::vector<T> wall_thickness_m;
};

using StructureSetd = StructureSet<double>;
using StructureSetf = StructureSet<float>;

}  // namespace bevstruct
