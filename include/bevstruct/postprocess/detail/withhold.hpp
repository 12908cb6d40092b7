#pragma once
/// @file Shared by the output filters: moves walls out of a map, keeping their ids.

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

}  // namespace bevstruct::detail
