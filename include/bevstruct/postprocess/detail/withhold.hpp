#pragma once
/// @file Shared by the output filters: moves walls out of a map, keeping their ids, and cuts a wall to a new extent.

#include <algorithm>
#include <cstddef>
#include <utility>
#include <vector>

#include "bevstruct/map/structural_map.hpp"

namespace bevstruct::detail {

/// Compacts `walls` in order, moving out those for which drop(index, wall)
/// is true (it may also edit a wall it keeps) and appending their ids to `ids`.
/// `index` is the wall's position before compaction.
template <class Drop>
void withhold_walls(std::vector<MapWall>& walls, std::vector<int>& ids, Drop&& drop) {
  std::size_t k = 0;
  for (std::size_t i = 0; i < walls.size(); ++i) {
    if (drop(i, walls[i])) {
      ids.push_back(walls[i].id);
    } else {
      if (k != i) walls[k] = std::move(walls[i]);
      ++k;
    }
  }
  walls.resize(k);
}

/// Cuts `w` to the stretch [lo, hi] along its segment, measured from p1 in the
/// direction `u` of p1 → p2 (unit): its polar extent and its endpoints.
inline void keep_extent(MapWall& w, const Vec2d& p1, const Vec2d& u, double lo, double hi) {
  const double d1 = w.line.project(p1 + u * lo), d2 = w.line.project(p1 + u * hi);
  w.line.d1 = std::min(d1, d2);
  w.line.d2 = std::max(d1, d2);
  w.segment = w.line.to_segment();
}

}  // namespace bevstruct::detail
