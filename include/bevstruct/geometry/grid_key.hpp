#pragma once
/// @file Keys of a square 2D grid: a coordinate's cell index and a packed
/// (cx, cy) key that sorts by cx, then cy. The flatten stage's height cells,
/// the height memory and global fusion's observer places share them.

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace bevstruct {

/// Cell index of a coordinate: floor(v·inv), clamped to the int32 range
/// before the cast (a float → int cast out of range is UB: points ~1e20 m
/// away with a huge max_range_m, found by tests/fuzz/fuzz_pipeline); beyond
/// ±2^31 cells all share the edge cell.
inline std::int32_t grid_cell_of(double v, double inv) {
  return static_cast<std::int32_t>(std::clamp(std::floor(v * inv), -2147483648.0, 2147483647.0));
}
/// (cx, cy) packed so that keys sort by cx, then cy: (cx + 2^31) · 2^32 + (cy + 2^31).
inline std::uint64_t grid_cell_pack(std::int32_t cx, std::int32_t cy) {
  return (std::uint64_t(std::uint32_t(cx) ^ 0x80000000u) << 32) | std::uint64_t(std::uint32_t(cy) ^ 0x80000000u);
}
/// The (cx, cy) of a packed key: the inverse of grid_cell_pack.
inline void grid_cell_unpack(std::uint64_t key, std::int32_t& cx, std::int32_t& cy) {
  cx = std::int32_t(std::uint32_t(key >> 32) ^ 0x80000000u);
  cy = std::int32_t(std::uint32_t(key & 0xffffffffu) ^ 0x80000000u);
}
/// Key of the cell that holds (x, y) [m] on a grid of 1/inv metres.
inline std::uint64_t grid_cell_key(double x, double y, double inv) {
  return grid_cell_pack(grid_cell_of(x, inv), grid_cell_of(y, inv));
}

}  // namespace bevstruct
