#pragma once
/// @file What the output filters read besides the tracked map itself.
///
/// Global fusion (map/global_map.hpp) yields the tracked map: its confirmed
/// walls and columns, each wall with the sensor positions that saw it
/// (observer_m, nearest_observer_m); the height stage (height/height_stage.hpp)
/// writes its summed height evidence (tall_m, low_m) into it. The filters also
/// read the places the sensor has been and, when the height stage keeps one,
/// the map-frame height memory.
/// The evidence only points at data owned by its producers: keep them alive
/// while a filter runs.

#include <limits>
#include <span>

#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/height/height_memory.hpp"
#include "bevstruct/map/free_space.hpp"

namespace bevstruct {

struct MapEvidence {
  /// The places the sensor has been, one per observer cell (map frame) [m].
  std::span<const Vec2d> observers{};
  /// Range within which a place could see a wall (the tracker's visibility range) [m].
  double visibility_range_m = std::numeric_limits<double>::infinity();
  /// Low places remembered in the map frame; nullptr = none kept.
  const HeightMemory* height_memory = nullptr;
  /// The free space the sensor saw (map/free_space.hpp); nullptr = none kept.
  const FreeSpaceGrid* free_space = nullptr;
};

}  // namespace bevstruct
