#pragma once
/// @file Rooms from the walls and the free space the sensor saw.
///
/// A room is closed space that the sensor saw. On a raster of
/// `segment_cell_m` cells (the free-space grid pooled, map/free_space.hpp):
///  1. Barriers: every wall is drawn as an 8-connected line as wide as its
///     thickness (at least one cell), extended by `wall_extend_m` at each end
///     so that corners the map leaves a few centimetres open close; every
///     cell a return landed in is one too (`use_occupied`: the walls the map
///     lacks still part the rooms).
///  2. Doorways: from each free wall end (one that is not a junction: no other
///     wall that crosses its line lies within `junction_m` of it, beyond half
///     that wall's thickness, so the T-junctions of partitions on a corridor
///     wall are never the jambs of a door across the corridor), looking on
///     along the wall, the nearest
///     other wall within `door_max_m` closes the gap: a collinear wall whose
///     near end lies within `door_offset_m` of the line (a gap in a wall), or
///     a wall across the ray at `door_cross_min_rad` or more (a door beside a
///     side wall). A gap of door width [door_min_m, door_max_m] is a door
///     candidate; a narrower one is closed as wall. Either is drawn as a
///     barrier.
///  3. Regions: the seen-free, non-barrier cells (4-connected; an
///     8-connected line separates 4-connected regions), split at passages
///     narrower than `split_width_m` (a priority flood over the distance
///     transform, seeded by the cells farther than half that from any
///     barrier, and by the spines at half that depth more than that away
///     from every such core (of 0.25 m² or more), so a corridor as narrow as
///     its doors is a room of its own: the
///     distance-transform method of room segmentation); two
///     regions are one when a connected piece of their shared boundary is
///     longer than `door_max_m` (an open boundary); each shorter piece is a
///     door candidate. `regions` picks the split: that flood
///     (kDistanceFlood, the default), the Voronoi critical points of the free
///     space instead (kVoronoi: cuts across the passages where the free
///     space's Voronoi graph is narrowest and widens on both sides; regions
///     under `min_room_area_m2` join the region across their cut, the other
///     cuts are door candidates), or both (kFloodAndVoronoi: the cuts close the
///     free space, then the flood). A region is
///     a room when its area is at least `min_room_area_m2`, its inscribed
///     circle at least `min_room_width_m` across (so the strip between the
///     two faces of a thick wall is not one) and, when the places the sensor
///     has been are given, it holds one (`require_visit`).
///  4. Each room grows `grow_m` into the cells around it that are in no room
///     (the unseen rim along a wall, the occupied cells of an unmapped wall),
///     onto a mapped wall's line but not past it, so that it ends where the
///     map's walls are; its polygon is the outline of its cells (label_polygons;
///     holes left by furniture shadows are filled), simplified by one cell.
///  5. A door candidate is a door when the cells on its two sides belong to
///     two different rooms (probed up to `door_probe_m` off its midpoint).
/// The walls a room lists are those with room cells beside them.
/// Cost: linear in the raster's cells plus the walls' neighbourhood queries;
/// the Voronoi split adds a disc of `voronoi_neighbourhood_m` around each
/// ridge cell of door width and one of `voronoi_reach_m` around each cell
/// that is the narrowest in its disc.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <numeric>
#include <utility>
#include <span>
#include <unordered_map>
#include <set>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/detail/segment_grid.hpp"
#include "bevstruct/map/free_space.hpp"
#include "bevstruct/map/structural_map.hpp"

namespace bevstruct {

/// How the free space is split into regions (RoomSegmentationConfig::regions).
enum class RoomRegions {
  /// A priority flood over the distance transform, seeded where the free
  /// space is wider than split_width_m: regions meet at narrower passages.
  kDistanceFlood = 0,
  /// Critical points of the free space's Voronoi graph (Thrun 1998; Bormann
  /// et al., ICRA 2016): cuts across the passages where the graph is
  /// narrowest and widens on both sides.
  kVoronoi = 1,
  /// Both: the Voronoi cuts close the free space, then the flood splits it.
  kFloodAndVoronoi = 2,
};
/// "flood" / "voronoi" / "flood_and_voronoi".
inline const char* to_string(RoomRegions r) {
  return r == RoomRegions::kDistanceFlood ? "flood" : r == RoomRegions::kVoronoi ? "voronoi" : "flood_and_voronoi";
}

/// Parameters of the free-space room segmentation (RoomConfig.segmentation).
struct RoomSegmentationConfig {
  double segment_cell_m = 0.10;            ///< raster cell [m]; a whole multiple of the free-space cell
  double door_min_m = 0.6;                 ///< narrower gaps in the wall outline are closed as wall [m]
  double door_max_m = 2.5;                 ///< wider gaps are open space, not doors [m] (r2v tuning plans: 1.6 → 2.5 m, room F1 0.51 → 0.58)
  double door_offset_m = 0.3;              ///< collinear jambs: the far wall's end within this of the line [m]
  double door_parallel_rad = deg2rad(10.0);   ///< collinear jambs: |Δθ| at most this [rad]
  double door_cross_min_rad = deg2rad(60.0);  ///< a side wall across the ray at this angle or more [rad]
  double door_probe_m = 0.8;               ///< how far off a door's midpoint its two rooms are looked for [m]
  double wall_extend_m = 0.15;             ///< walls are drawn this much longer at each end [m]
  double junction_m = 0.25;                ///< a wall end this near a crossing wall is a junction, not a jamb [m]; 0 = off
  double min_room_area_m2 = 1.0;           ///< smaller components are not rooms [m²]
  double min_room_width_m = 0.6;           ///< components whose inscribed circle is narrower are not rooms [m]
  /// Rooms grow this far into the cells around them (the unseen rim, the occupied cells of a wall) [m].
  /// Chosen on the tuning halves of benchmarks/rooms.py, where the truth ends at the wall faces: r2v
  /// 0.611 → 0.616 room F1 (matched IoU 0.755 → 0.768) against 0.2; the generator's buildings equal.
  double grow_m = 0.10;
  double split_width_m = 0.9;              ///< free-space passages narrower than this split rooms (watershed) [m]; 0 = off
  bool use_occupied = true;                ///< cells a return landed in are barriers too (walls the map lacks)
  /// An 8-connected blob of occupied cells at most this across, none of its
  /// cells within one cell of a mapped wall's line, is an object standing in
  /// the room (a person who stood still, a bin, a chair): it is neither a
  /// barrier nor a narrowing of the free space [m]; 0 = every occupied cell
  /// is a barrier. Chosen on the tuning halves of benchmarks/rooms.py: the
  /// generator's buildings 0.623 → 0.714 room F1 (0.4: 0.676, 0.8: 0.735),
  /// where people who stood still split corridors; r2v 0.615 → 0.611 (0.8:
  /// 0.599).
  double obstacle_max_m = 0.6;
  bool require_visit = true;               ///< a room must hold a place the sensor has been (when they are given)
  RoomRegions regions = RoomRegions::kDistanceFlood;  ///< how the free space splits into regions
  /// kVoronoi: a critical point is the narrowest Voronoi cell within this radius [m] ...
  double voronoi_neighbourhood_m = 0.6;
  /// ... the graph widens by at least this on both sides of it [m] ...
  double voronoi_widening_m = 0.2;
  /// ... within this radius [m]; its two nearest closed cells lie at least
  /// voronoi_min_angle_rad apart as seen from it (opposite jambs, not a corner).
  double voronoi_reach_m = 1.5;
  double voronoi_min_angle_rad = deg2rad(140.0);

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(std::isfinite(segment_cell_m) && segment_cell_m >= 0.01 && segment_cell_m <= 1.0,
                    "RoomSegmentationConfig.segment_cell_m must be in [0.01, 1] m, got " << segment_cell_m);
    check_non_negative(door_min_m, "RoomSegmentationConfig.door_min_m");
    BEVSTRUCT_CHECK(std::isfinite(door_max_m) && door_max_m >= door_min_m && door_max_m <= 10,
                    "RoomSegmentationConfig.door_max_m must be in [door_min_m, 10] m, got " << door_max_m);
    check_non_negative(door_offset_m, "RoomSegmentationConfig.door_offset_m");
    BEVSTRUCT_CHECK(std::isfinite(door_parallel_rad) && door_parallel_rad >= 0 && door_parallel_rad < kPi<double> / 4,
                    "RoomSegmentationConfig.door_parallel_rad must be in [0, pi/4), got " << door_parallel_rad);
    BEVSTRUCT_CHECK(std::isfinite(door_cross_min_rad) && door_cross_min_rad > door_parallel_rad &&
                        door_cross_min_rad <= kPi<double> / 2,
                    "RoomSegmentationConfig.door_cross_min_rad must be in (door_parallel_rad, pi/2], got "
                        << door_cross_min_rad);
    check_positive(door_probe_m, "RoomSegmentationConfig.door_probe_m");
    check_non_negative(wall_extend_m, "RoomSegmentationConfig.wall_extend_m");
    BEVSTRUCT_CHECK(std::isfinite(junction_m) && junction_m >= 0 && junction_m <= 2,
                    "RoomSegmentationConfig.junction_m must be in [0, 2] m, got " << junction_m);
    check_non_negative(min_room_area_m2, "RoomSegmentationConfig.min_room_area_m2");
    check_non_negative(min_room_width_m, "RoomSegmentationConfig.min_room_width_m");
    check_non_negative(grow_m, "RoomSegmentationConfig.grow_m");
    BEVSTRUCT_CHECK(std::isfinite(split_width_m) && split_width_m >= 0 && split_width_m <= 10,
                    "RoomSegmentationConfig.split_width_m must be in [0, 10] m, got " << split_width_m);
    BEVSTRUCT_CHECK(std::isfinite(obstacle_max_m) && obstacle_max_m >= 0 && obstacle_max_m <= 5,
                    "RoomSegmentationConfig.obstacle_max_m must be in [0, 5] m, got " << obstacle_max_m);
    BEVSTRUCT_CHECK(regions == RoomRegions::kDistanceFlood || regions == RoomRegions::kVoronoi ||
                        regions == RoomRegions::kFloodAndVoronoi,
                    "RoomSegmentationConfig.regions must be kDistanceFlood, kVoronoi or kFloodAndVoronoi, got "
                        << int(regions));
    BEVSTRUCT_CHECK(std::isfinite(voronoi_neighbourhood_m) && voronoi_neighbourhood_m > 0 && voronoi_neighbourhood_m <= 5,
                    "RoomSegmentationConfig.voronoi_neighbourhood_m must be in (0, 5] m, got " << voronoi_neighbourhood_m);
    BEVSTRUCT_CHECK(std::isfinite(voronoi_widening_m) && voronoi_widening_m >= 0 && voronoi_widening_m <= 5,
                    "RoomSegmentationConfig.voronoi_widening_m must be in [0, 5] m, got " << voronoi_widening_m);
    BEVSTRUCT_CHECK(std::isfinite(voronoi_reach_m) && voronoi_reach_m > 0 && voronoi_reach_m <= 10,
                    "RoomSegmentationConfig.voronoi_reach_m must be in (0, 10] m, got " << voronoi_reach_m);
    BEVSTRUCT_CHECK(std::isfinite(voronoi_min_angle_rad) && voronoi_min_angle_rad >= kPi<double> / 2 &&
                        voronoi_min_angle_rad <= kPi<double>,
                    "RoomSegmentationConfig.voronoi_min_angle_rad must be in [pi/2, pi], got " << voronoi_min_angle_rad);
  }
};

/// Signed shoelace area of a closed polygon (CCW > 0) [m²].
inline double polygon_signed_area(const std::vector<Vec2d>& poly) {
  double a = 0;
  for (std::size_t i = 0, n = poly.size(); i < n; ++i) {
    const Vec2d& p = poly[i];
    const Vec2d& q = poly[(i + 1) % n];
    a += p.x() * q.y() - q.x() * p.y();
  }
  return 0.5 * a;
}
/// Area of a simple polygon [m²], either orientation.
inline double polygon_area(const std::vector<Vec2d>& poly) { return std::abs(polygon_signed_area(poly)); }

/// Fills each room's door_ids (sorted) from the doors' room pairs. Every
/// room id a door names must be among `rooms` (bevstruct::Error otherwise).
inline void link_doors_to_rooms(std::vector<Room>& rooms, const std::vector<Door>& doors) {
  std::map<int, std::size_t> at;
  for (std::size_t i = 0; i < rooms.size(); ++i) {
    rooms[i].door_ids.clear();
    at[rooms[i].id] = i;
  }
  for (const Door& d : doors)
    for (int r : d.rooms) {
      const auto it = at.find(r);
      BEVSTRUCT_CHECK(it != at.end(), "door " << d.id << " names room " << r << ", which is not in the map");
      rooms[it->second].door_ids.push_back(d.id);
    }
  for (Room& r : rooms) std::sort(r.door_ids.begin(), r.door_ids.end());
}

/// The outer contour of each label 1..max_label of `labels` (CV_32S, row v =
/// y, column u = x, cell (u, v) centred at origin + (u + ½, v + ½)·cell) as a
/// counter-clockwise polygon [m] along the outer edges of its boundary
/// cells, simplified by `simplify_cells` (cv::findContours through the
/// boundary cells' centres, cv::approxPolyDP, then each vertex moved half a
/// cell out along its mitred normal; the largest contour when a label has
/// several pieces; holes are filled). A label with no cells gets an empty
/// polygon. A rectangle of w × h cells gives exactly w·h·cell²; a concave
/// corner is cut by about one cell's diagonal (the 8-connected contour).
inline std::vector<std::vector<Vec2d>> label_polygons(const cv::Mat& labels, int max_label, const Vec2d& origin,
                                                      double cell, double simplify_cells = 1.0) {
  BEVSTRUCT_CHECK(labels.empty() || labels.type() == CV_32SC1, "label_polygons: labels must be CV_32S");
  BEVSTRUCT_CHECK(max_label >= 0, "label_polygons: max_label must be >= 0, got " << max_label);
  BEVSTRUCT_CHECK(std::isfinite(cell) && cell > 0, "label_polygons: cell must be > 0, got " << cell);
  std::vector<std::vector<Vec2d>> out(static_cast<std::size_t>(max_label));
  std::vector<cv::Point> lo(std::size_t(max_label) + 1, cv::Point(labels.cols, labels.rows)),
      hi(std::size_t(max_label) + 1, cv::Point(-1, -1));
  for (int v = 0; v < labels.rows; ++v) {
    const int* l = labels.ptr<int>(v);
    for (int u = 0; u < labels.cols; ++u) {
      const int k = l[u];
      if (k <= 0 || k > max_label) continue;
      lo[std::size_t(k)].x = std::min(lo[std::size_t(k)].x, u);
      lo[std::size_t(k)].y = std::min(lo[std::size_t(k)].y, v);
      hi[std::size_t(k)].x = std::max(hi[std::size_t(k)].x, u);
      hi[std::size_t(k)].y = std::max(hi[std::size_t(k)].y, v);
    }
  }
  for (int k = 1; k <= max_label; ++k) {
    if (hi[std::size_t(k)].x < 0) continue;
    // One cell of margin so that contours never touch the ROI's edge.
    const cv::Rect roi(cv::Point(std::max(0, lo[std::size_t(k)].x - 1), std::max(0, lo[std::size_t(k)].y - 1)),
                       cv::Point(std::min(labels.cols, hi[std::size_t(k)].x + 2), std::min(labels.rows, hi[std::size_t(k)].y + 2)));
    const cv::Mat mask = labels(roi) == k;
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE, roi.tl());
    if (contours.empty()) continue;
    const auto best = std::max_element(contours.begin(), contours.end(), [](const auto& a, const auto& b) {
      return cv::contourArea(a) < cv::contourArea(b);
    });
    std::vector<cv::Point> simple;
    cv::approxPolyDP(*best, simple, simplify_cells, true);
    auto& poly = out[std::size_t(k - 1)];
    for (const cv::Point& q : simple) poly.push_back(origin + Vec2d((q.x + 0.5) * cell, (q.y + 0.5) * cell));
    if (polygon_signed_area(poly) < 0) std::reverse(poly.begin(), poly.end());
    // From the boundary cells' centres out to their outer edges: each vertex moves half a cell
    // along the mitred outward normal of its two edges (exact for axis-aligned outlines).
    const std::size_t m = poly.size();
    if (m < 3) continue;
    std::vector<Vec2d> moved(m);
    for (std::size_t i = 0; i < m; ++i) {
      const Vec2d e1 = poly[i] - poly[(i + m - 1) % m], e2 = poly[(i + 1) % m] - poly[i];
      const Vec2d n1 = Vec2d(e1.y(), -e1.x()).normalized(), n2 = Vec2d(e2.y(), -e2.x()).normalized();
      const double k = 1.0 + n1.dot(n2);
      const Vec2d miter = k > 0.25 ? Vec2d((n1 + n2) / k) : Vec2d(n1 + n2).normalized() * 2.0;  // sharp spikes: at most 2 cells' halves
      moved[i] = poly[i] + 0.5 * cell * miter;
    }
    poly = std::move(moved);
  }
  return out;
}

/// A gap in the wall outline that step 2 closes.
struct WallGap {
  Segment2d segment;   ///< from the wall end across the gap [m]
  int wall_a = 0;      ///< the wall whose end it starts from (id)
  int wall_b = 0;      ///< the wall it reaches (id)
  bool door = false;   ///< of door width (else closed as wall)
};

/// Rooms, doors and the raster they came from.
struct RoomSegmentation {
  std::vector<Room> rooms;     ///< ids 1..k; door_ids filled
  std::vector<Door> doors;     ///< ids 1..m; rooms are the room ids above
  std::vector<WallGap> gaps;   ///< every gap closed between walls (doors or not), then the narrow passages
                               ///< the split found (wall_a = wall_b = 0; not barriers, the flood's boundaries)
  cv::Mat labels;              ///< CV_32S room id per raster cell (0 = none)
  Vec2d origin_m = Vec2d::Zero();
  double cell_m = 0.0;
};

/// The free-space room segmentation stage.
class FreeSpaceRoomSegmenter {
 public:
  /// Door candidates of one room pair whose midpoints lie closer than this are one door (the two
  /// faces of a thick wall give each doorway twice) [m].
  static constexpr double kSameDoorM = 0.5;
  using Config = RoomSegmentationConfig;
  FreeSpaceRoomSegmenter() = default;
  explicit FreeSpaceRoomSegmenter(const RoomSegmentationConfig& cfg) : cfg_((cfg.validate(), cfg)) {}
  const RoomSegmentationConfig& config() const { return cfg_; }

  /// Rooms and doors from the map's walls and the seen-free raster `fr`
  /// (at `segment_cell_m`; FreeSpaceGrid::raster(factor) makes it).
  /// The whole factor by which `fs` cells pool into `seg.segment_cell_m` cells; throws
  /// bevstruct::Error when there is none that divides fs.tile_cells.
  static int pooling_factor(const RoomSegmentationConfig& seg, const FreeSpaceConfig& fs) {
    const double f = seg.segment_cell_m / fs.cell_m;
    const int k = int(std::lround(f));
    BEVSTRUCT_CHECK(k >= 1 && std::abs(f - k) < 1e-6 && fs.tile_cells % k == 0,
                    "segment_cell_m (" << seg.segment_cell_m << ") must be a whole multiple of the free space's cell_m ("
                                       << fs.cell_m << ") that divides its tile_cells (" << fs.tile_cells << ")");
    return k;
  }

  /// Rooms and doors from the map's walls and a free-space grid, pooled to `segment_cell_m`.
  RoomSegmentation run(const std::vector<MapWall>& walls, const FreeSpaceGrid& free, std::span<const Vec2d> visited = {}) {
    return run(walls, free.raster(pooling_factor(cfg_, free.config())), visited);
  }

  /// Rooms and doors of a map: its walls and its short walls
  /// (StructuralMap::short_walls: door jambs and stubs too short to be shown)
  /// bound the rooms and close doorways; the rooms list only `map.walls`.
  RoomSegmentation run(const StructuralMap& map, const FreeSpaceGrid& free, std::span<const Vec2d> visited = {}) {
    if (map.short_walls.empty()) return run(map.walls, free, visited);
    all_walls_.assign(map.walls.begin(), map.walls.end());
    all_walls_.insert(all_walls_.end(), map.short_walls.begin(), map.short_walls.end());
    RoomSegmentation seg = run(all_walls_, free, visited);
    for (Room& r : seg.rooms)  // map.walls is sorted by id
      std::erase_if(r.wall_ids, [&](int id) { return !std::ranges::binary_search(map.walls, id, {}, &MapWall::id); });
    return seg;
  }

  /// `visited`: the places the sensor has been (map frame); when given, only
  /// regions that hold one are rooms.
  RoomSegmentation run(const std::vector<MapWall>& walls, const FreeRaster& fr, std::span<const Vec2d> visited = {}) {
    RoomSegmentation out;
    out.cell_m = fr.cell_m;
    out.origin_m = fr.origin_m;
    if (fr.free.empty()) return out;
    BEVSTRUCT_CHECK(fr.free.type() == CV_8UC1, "FreeSpaceRoomSegmenter: the free raster must be CV_8UC1");
    BEVSTRUCT_CHECK(std::isfinite(fr.cell_m) && fr.cell_m > 0, "FreeSpaceRoomSegmenter: bad raster cell " << fr.cell_m);
    origin_ = fr.origin_m;
    cell_ = fr.cell_m;
    find_gaps(walls, out.gaps);
    // 1-2: barriers.
    barrier_.create(fr.free.size(), CV_8UC1);
    barrier_.setTo(0);
    for (const MapWall& w : walls) {
      if (!w.segment.is_finite() || w.segment.length() <= 0) continue;
      const Vec2d u = w.segment.direction();
      const double t = std::isfinite(w.thickness_m) ? std::max(0.0, w.thickness_m) : 0.0;
      const int px = std::max(1, int(std::lround(t / cell_)));
      draw(barrier_, w.segment.p1 - cfg_.wall_extend_m * u, w.segment.p2 + cfg_.wall_extend_m * u, px);
    }
    for (const WallGap& g : out.gaps) draw(barrier_, g.segment.p1, g.segment.p2, 1);
    barrier_.copyTo(lines_);  // the map's own lines: rooms grow onto them, not past them
    const bool occupied = cfg_.use_occupied && !fr.occupied.empty();
    const bool objects = occupied && cfg_.obstacle_max_m > 0;  // small blobs apart from the walls are open space
    if (occupied) {
      BEVSTRUCT_CHECK(fr.occupied.size() == fr.free.size() && fr.occupied.type() == CV_8UC1,
                      "FreeSpaceRoomSegmenter: the occupied raster must be CV_8UC1 of the free raster's size");
      if (objects) {
        mark_obstacles(fr.occupied);
        cv::bitwise_and(fr.occupied, ~obstacles_, scratch_);
        cv::bitwise_or(barrier_, scratch_, barrier_);
      } else {
        cv::bitwise_or(barrier_, fr.occupied, barrier_);
      }
    }
    // 3: regions of free, non-barrier cells (an object standing in a room counts as free).
    cv::bitwise_and(fr.free, ~barrier_, open_);
    if (objects) {
      cv::bitwise_and(obstacles_, ~barrier_, scratch_);
      cv::bitwise_or(open_, scratch_, open_);
    }
    cv::distanceTransform(open_, dist_, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    if (cfg_.regions == RoomRegions::kFloodAndVoronoi) {  // the Voronoi cuts close the open cells, then the flood
      voronoi_cuts();
      cv::bitwise_and(open_, ~cuts_, open_);
      cv::distanceTransform(open_, dist_, cv::DIST_L2, cv::DIST_MASK_PRECISE);
      for (const auto& [p, q] : cut_ends_) out.gaps.push_back(cut_door(p, q));
    }
    const int n = cfg_.regions == RoomRegions::kVoronoi ? voronoi_regions(out.gaps)
                  : cfg_.split_width_m > 0                ? watershed_regions(out.gaps)
                                                          : cv::connectedComponents(open_, comp_, 4, CV_32S);
    std::vector<float> inradius(std::size_t(std::max(n, 1)), 0.f);
    std::vector<long long> cells(std::size_t(std::max(n, 1)), 0);
    for (int v = 0; v < comp_.rows; ++v) {
      const int* c = comp_.ptr<int>(v);
      const float* d = dist_.ptr<float>(v);
      for (int u = 0; u < comp_.cols; ++u)
        if (c[u] > 0) {
          inradius[std::size_t(c[u])] = std::max(inradius[std::size_t(c[u])], d[u]);
          ++cells[std::size_t(c[u])];
        }
    }
    const bool check_visits = cfg_.require_visit && !visited.empty();
    std::vector<char> entered(std::size_t(std::max(n, 1)), check_visits ? 0 : 1);
    for (const Vec2d& p : check_visits ? visited : std::span<const Vec2d>{}) {
      if (!p.allFinite()) continue;
      const cv::Point c = cell_of(p);
      if (c.x >= 0 && c.y >= 0 && c.x < comp_.cols && c.y < comp_.rows) entered[std::size_t(comp_.at<int>(c.y, c.x))] = 1;
    }
    std::vector<int> room_of(std::size_t(std::max(n, 1)), 0);
    int rooms = 0;
    for (int k = 1; k < n; ++k) {
      const double area = double(cells[std::size_t(k)]) * cell_ * cell_;
      const double width = 2.0 * double(inradius[std::size_t(k)]) * cell_;
      if (area >= cfg_.min_room_area_m2 && width >= cfg_.min_room_width_m && entered[std::size_t(k)])
        room_of[std::size_t(k)] = ++rooms;
    }
    out.labels = cv::Mat::zeros(comp_.size(), CV_32S);
    for (int v = 0; v < comp_.rows; ++v) {
      const int* c = comp_.ptr<int>(v);
      int* l = out.labels.ptr<int>(v);
      for (int u = 0; u < comp_.cols; ++u) l[u] = room_of[std::size_t(c[u])];
    }
    // 4: grow into the barrier cells, one cell per pass.
    const int passes = int(std::lround(cfg_.grow_m / cell_));
    for (int p = 0; p < passes; ++p) grow_once(out.labels);
    // Polygons.
    const std::vector<std::vector<Vec2d>> polys = label_polygons(out.labels, rooms, origin_, cell_);
    for (int r = 1; r <= rooms; ++r) {
      Room room;
      room.id = r;
      room.polygon = polys[std::size_t(r - 1)];
      if (room.polygon.size() < 3) continue;
      room.area_m2 = polygon_area(room.polygon);
      if (room.area_m2 <= 0) continue;
      out.rooms.push_back(std::move(room));
    }
    // Keep only rooms that got a polygon; renumber 1..k.
    std::vector<int> renum(std::size_t(rooms) + 1, 0);
    for (std::size_t i = 0; i < out.rooms.size(); ++i) {
      renum[std::size_t(out.rooms[i].id)] = int(i) + 1;
      out.rooms[i].id = int(i) + 1;
    }
    for (int v = 0; v < out.labels.rows; ++v) {
      int* l = out.labels.ptr<int>(v);
      for (int u = 0; u < out.labels.cols; ++u) l[u] = renum[std::size_t(l[u])];
    }
    wall_lists(walls, out);
    // 5: doors.
    for (const WallGap& g : out.gaps) {
      if (!g.door) continue;
      const Vec2d m = g.segment.midpoint();
      const Vec2d d = g.segment.direction();
      const Vec2d nrm(-d.y(), d.x());
      const int a = probe(out.labels, m, nrm), b = probe(out.labels, m, -nrm);
      if (a == 0 || b == 0 || a == b) continue;
      const auto [lo, hi] = std::minmax(a, b);
      bool dup = false;  // the two faces of one thick wall give one doorway twice
      for (const Door& o : out.doors)
        if (o.rooms[0] == lo && o.rooms[1] == hi && (o.segment.midpoint() - m).norm() < kSameDoorM) dup = true;
      if (dup) continue;
      Door door;
      door.id = int(out.doors.size()) + 1;
      door.segment = g.segment;
      door.width_m = g.segment.length();
      door.rooms = {lo, hi};
      out.doors.push_back(door);
    }
    link_doors_to_rooms(out.rooms, out.doors);
    return out;
  }

 private:
  cv::Point cell_of(const Vec2d& p) const {
    const Vec2d q = (p - origin_) / cell_;
    return cv::Point(int(std::floor(q.x())), int(std::floor(q.y())));
  }
  // An 8-connected line of `px` cells' width, in 1/16-cell fixed point.
  void draw(cv::Mat& img, const Vec2d& a, const Vec2d& b, int px) const {
    constexpr int kShift = 4;
    auto fx = [&](const Vec2d& p) {
      const Vec2d q = (p - origin_) / cell_ - Vec2d(0.5, 0.5);  // cell centres at integer coordinates
      return cv::Point(int(std::lround(q.x() * (1 << kShift))), int(std::lround(q.y() * (1 << kShift))));
    };
    cv::line(img, fx(a), fx(b), cv::Scalar(255), px, cv::LINE_8, kShift);
  }
  int label_at(const cv::Mat& labels, const Vec2d& p) const {
    const cv::Point c = cell_of(p);
    if (c.x < 0 || c.y < 0 || c.x >= labels.cols || c.y >= labels.rows) return 0;
    return labels.at<int>(c.y, c.x);
  }
  // From beyond the door line's cell and the rims grown into it.
  int probe(const cv::Mat& labels, const Vec2d& m, const Vec2d& dir) const {
    for (double s = cfg_.grow_m + 1.5 * cell_; s <= cfg_.door_probe_m + 1e-9; s += 0.5 * cell_)
      if (const int l = label_at(labels, m + s * dir)) return l;
    return 0;
  }
  // Splits the open cells at their narrow passages: the cores (cells farther
  // than split_width_m / 2 from anything closed) seed a priority flood over
  // the distance transform; an open component with no core is one region. Two
  // regions whose shared boundary is longer than door_max_m are merged (an
  // open boundary, not a doorway); a shorter one becomes a door candidate.
  // Fills comp_ with 1..n−1; returns n.
  int watershed_regions(std::vector<WallGap>& gaps) {
    const float r = float(0.5 * cfg_.split_width_m / cell_);
    core_ = dist_ >= r;
    int nc = cv::connectedComponents(core_, markers_, 4, CV_32S);  // 4: never across a diagonal wall line
    // Narrow spaces (a corridor as wide as its doors) have no such core: the spines at half the
    // depth, away from the cores, seed regions of their own.
    {
      // Farther than one core radius from every core (a doorway's spine joins a corridor to its room).
      const int k = 2 * int(std::ceil(r)) + 1;
      cv::Mat near_core, spine, spine_lab, stats, centroids;
      cv::dilate(core_, near_core, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
      cv::bitwise_and(dist_ >= 0.5f * r, ~near_core, spine);
      const int ns = cv::connectedComponentsWithStats(spine, spine_lab, stats, centroids, 4, CV_32S);
      const double min_cells = 0.25 / (cell_ * cell_);  // a spine of at least 0.25 m²
      std::vector<int> id(std::size_t(ns), 0);
      for (int j = 1; j < ns; ++j)
        if (stats.at<int>(j, cv::CC_STAT_AREA) >= min_cells) id[std::size_t(j)] = nc++;
      for (int v = 0; v < spine_lab.rows; ++v) {
        const int* sl = spine_lab.ptr<int>(v);
        int* m = markers_.ptr<int>(v);
        for (int u = 0; u < spine_lab.cols; ++u)
          if (sl[u] > 0 && id[std::size_t(sl[u])] > 0) m[u] = id[std::size_t(sl[u])];
      }
    }
    // Open components with neither: each its own seed.
    const int n4 = cv::connectedComponents(open_, comp_, 4, CV_32S);
    std::vector<int> seed_of(std::size_t(n4), 0);
    for (int v = 0; v < comp_.rows; ++v) {
      const int* c = comp_.ptr<int>(v);
      const std::uint8_t* k = core_.ptr<std::uint8_t>(v);
      for (int u = 0; u < comp_.cols; ++u)
        if (c[u] > 0 && (k[u] || markers_.at<int>(v, u) > 0)) seed_of[std::size_t(c[u])] = -1;
    }
    for (int k = 1; k < n4; ++k)
      if (seed_of[std::size_t(k)] == 0) seed_of[std::size_t(k)] = nc++;
    const int bg = nc;  // labels ≥ bg: none (closed and unseen cells after the flood)
    for (int v = 0; v < comp_.rows; ++v) {
      const int* c = comp_.ptr<int>(v);
      int* m = markers_.ptr<int>(v);
      for (int u = 0; u < comp_.cols; ++u)
        if (m[u] == 0 && c[u] > 0 && seed_of[std::size_t(c[u])] > 0) m[u] = seed_of[std::size_t(c[u])];
    }
    // Priority flood over the distance transform (Meyer's watershed): the open cell farthest from
    // anything closed first, so the basins grow from the wide places and meet at the passages; a
    // cell reached by two basins is a boundary (−1) and floods no further. (cv::watershed ranks by
    // the colour step between neighbours, not by height, so it cannot do this.)
    flood(bg);
    // Shared boundaries: the watershed lines (−1) between two regions.
    std::map<std::pair<int, int>, std::vector<cv::Point>> shared;
    for (int v = 0; v < markers_.rows; ++v)
      for (int u = 0; u < markers_.cols; ++u) {
        if (markers_.at<int>(v, u) != -1) continue;
        int a = 0, b = 0;
        for (const cv::Point d : {cv::Point(1, 0), cv::Point(-1, 0), cv::Point(0, 1), cv::Point(0, -1)}) {
          const int x = u + d.x, y = v + d.y;
          if (x < 0 || y < 0 || x >= markers_.cols || y >= markers_.rows) continue;
          const int l = markers_.at<int>(y, x);
          if (l <= 0 || l == bg) continue;
          if (!a) a = l;
          else if (l != a) b = l;
        }
        if (a && b) shared[std::minmax(a, b)].push_back(cv::Point(u, v));
      }
    std::vector<int> root(std::size_t(bg) + 1);
    std::iota(root.begin(), root.end(), 0);
    auto find = [&](int x) {
      while (root[std::size_t(x)] != x) x = root[std::size_t(x)] = root[std::size_t(root[std::size_t(x)])];
      return x;
    };
    std::vector<std::pair<cv::Point, cv::Point>> narrow;
    const int W = markers_.cols;
    for (const auto& [ab, pts] : shared) {
      // Each 8-connected piece of the pair's boundary on its own: two doorways between the same two
      // regions are two narrow pieces, not one long boundary.
      std::unordered_map<int, int> at;  // cell → index in pts
      for (std::size_t i = 0; i < pts.size(); ++i) at.emplace(pts[i].y * W + pts[i].x, int(i));
      std::vector<char> seen(pts.size(), 0);
      std::vector<int> piece, stack;
      bool open_boundary = false;
      std::vector<std::pair<cv::Point, cv::Point>> doors_here;
      for (std::size_t s0 = 0; s0 < pts.size(); ++s0) {
        if (seen[s0]) continue;
        piece.clear();
        stack.assign(1, int(s0));
        seen[s0] = 1;
        while (!stack.empty()) {
          const int i = stack.back();
          stack.pop_back();
          piece.push_back(i);
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const auto it = at.find((pts[std::size_t(i)].y + dy) * W + pts[std::size_t(i)].x + dx);
              if (it != at.end() && !seen[std::size_t(it->second)]) {
                seen[std::size_t(it->second)] = 1;
                stack.push_back(it->second);
              }
            }
        }
        // The piece's two farthest cells (its extent).
        cv::Point p = pts[std::size_t(piece.front())], q = p;
        double best = 0;
        for (int i : piece)
          if (const double d = cv::norm(pts[std::size_t(i)] - pts[std::size_t(piece.front())]); d > best) {
            best = d;
            p = pts[std::size_t(i)];
          }
        best = 0;
        for (int i : piece)
          if (const double d = cv::norm(pts[std::size_t(i)] - p); d > best) {
            best = d;
            q = pts[std::size_t(i)];
          }
        if ((best + 1.0) * cell_ > cfg_.door_max_m) open_boundary = true;
        else doors_here.emplace_back(p, q);
      }
      if (open_boundary) root[std::size_t(find(ab.first))] = find(ab.second);
      else narrow.insert(narrow.end(), doors_here.begin(), doors_here.end());
    }
    // Final labels 1..n−1: merged regions share one; their watershed lines join them.
    std::vector<int> id(std::size_t(bg) + 1, 0);
    int n = 1;
    for (int l = 1; l < bg; ++l)
      if (find(l) == l) id[std::size_t(l)] = n++;
    for (int v = 0; v < markers_.rows; ++v) {
      const int* m = markers_.ptr<int>(v);
      int* c = comp_.ptr<int>(v);
      for (int u = 0; u < markers_.cols; ++u) {
        const int l = m[u];
        c[u] = l > 0 && l < bg ? id[std::size_t(find(l))] : 0;
      }
    }
    for (int v = 0; v < markers_.rows; ++v)
      for (int u = 0; u < markers_.cols; ++u) {
        if (markers_.at<int>(v, u) != -1) continue;
        int a = -1;
        bool one = true;
        for (const cv::Point d : {cv::Point(1, 0), cv::Point(-1, 0), cv::Point(0, 1), cv::Point(0, -1)}) {
          const int x = u + d.x, y = v + d.y;
          if (x < 0 || y < 0 || x >= markers_.cols || y >= markers_.rows) continue;
          const int l = markers_.at<int>(y, x);
          if (l <= 0 || l == bg) continue;
          const int f = id[std::size_t(find(l))];
          if (a < 0) a = f;
          else if (f != a) one = false;
        }
        if (a > 0 && one) comp_.at<int>(v, u) = a;
      }
    // Narrow shared boundaries of regions that stayed apart: door candidates across the passage.
    for (const auto& [p, q] : narrow) {
      const Vec2d a = cell_centre(p), b = cell_centre(q);
      WallGap g;
      // A one-cell boundary has no direction of its own: across the line between the two regions'
      // seeds is unknown here, so it takes the axis along which its neighbours differ (see below).
      Vec2d d = (b - a).norm() > 0 ? Vec2d((b - a).normalized()) : Vec2d(1, 0);
      if ((b - a).norm() == 0) {
        const int l = p.x > 0 ? markers_.at<int>(p.y, p.x - 1) : 0, r = p.x + 1 < markers_.cols ? markers_.at<int>(p.y, p.x + 1) : 0;
        if (l > 0 && r > 0 && l != r && l < bg && r < bg) d = Vec2d(0, 1);  // regions left and right: the door runs along y
      }
      g.segment = Segment2d(a - 0.5 * cell_ * d, b + 0.5 * cell_ * d);
      g.door = true;
      gaps.push_back(g);
    }
    return n;
  }

  // The Voronoi critical-point split (regions = kVoronoi). On the open cells:
  //  - the nearest closed cell b(p) of each open cell p (distanceTransform's pixel labels);
  //  - the Voronoi graph: open cells p with a 4-neighbour q whose nearest closed cell lies on the
  //    other side of p ((b(p) − p)·(b(q) − p) < 0);
  //  - ridge cells: graph cells whose two nearest closed cells are at least
  //    voronoi_min_angle_rad apart as seen from p (a passage, not a branch into a corner);
  //  - critical points: ridge cells whose passage 2·d(p) is of door width [door_min_m,
  //    door_max_m], that are the narrowest ridge cell within voronoi_neighbourhood_m (ties: the
  //    lower index) and beside which the graph widens by voronoi_widening_m on both
  //    sides of the cut within voronoi_reach_m;
  //  - each critical point cuts the open cells along the line between its two nearest closed cells;
  //    a region under min_room_area_m2 joins the region across its cut (the smallest first).
  // Each remaining cut between two regions is a door candidate. Fills comp_ with 1..n−1; returns n.
  int voronoi_regions(std::vector<WallGap>& gaps) {
    voronoi_cuts();
    return voronoi_labels(gaps);
  }

  // The critical points' cuts (cuts_, cut_ends_) of open_ and dist_.
  void voronoi_cuts() {
    const int W = open_.cols, H = open_.rows;
    BEVSTRUCT_CHECK(open_.isContinuous() && dist_.isContinuous(), "FreeSpaceRoomSegmenter: rasters must be contiguous");
    cv::distanceTransform(open_, vdist_, vlab_, cv::DIST_L2, cv::DIST_MASK_5, cv::DIST_LABEL_PIXEL);
    // Label → its closed cell (each closed cell has a label of its own).
    basis_.assign(std::size_t(W) * std::size_t(H) + 1, -1);
    const std::uint8_t* op = open_.ptr<std::uint8_t>(0);
    const int* lb = vlab_.ptr<int>(0);
    const float* ds = dist_.ptr<float>(0);
    const int N = W * H;
    for (int i = 0; i < N; ++i)
      if (!op[i] && lb[i] >= 0 && lb[i] <= N) basis_[std::size_t(lb[i])] = i;
    auto near_of = [&](int i) { return basis_[std::size_t(std::clamp(lb[i], 0, N))]; };
    auto xy = [W](int i) { return Vec2d(i % W, i / W); };
    // The graph, with each cell's most opposite pair of nearest closed cells.
    graph_.assign(std::size_t(N), 0);
    pair_.assign(std::size_t(N), {-1, -1});
    cosang_.assign(std::size_t(N), 1.f);
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const int i = v * W + u;
        if (!op[i]) continue;
        const int bi = near_of(i);
        if (bi < 0) continue;
        const Vec2d p = xy(i), a = xy(bi) - p;
        const int nb[4] = {u + 1 < W ? i + 1 : -1, u > 0 ? i - 1 : -1, v + 1 < H ? i + W : -1, v > 0 ? i - W : -1};
        for (int j : nb) {
          if (j < 0 || !op[j]) continue;
          const int bj = near_of(j);
          if (bj < 0 || bj == bi) continue;
          const Vec2d b = xy(bj) - p;
          const double na = a.norm(), nbn = b.norm();
          if (na <= 0 || nbn <= 0 || a.dot(b) >= 0) continue;
          graph_[std::size_t(i)] = 1;
          const float c = float(a.dot(b) / (na * nbn));
          if (c < cosang_[std::size_t(i)]) {
            cosang_[std::size_t(i)] = c;
            pair_[std::size_t(i)] = {bi, bj};
          }
        }
      }
    const int rn = std::max(1, int(std::lround(cfg_.voronoi_neighbourhood_m / cell_)));
    const int rr = std::max(1, int(std::lround(cfg_.voronoi_reach_m / cell_)));
    const float widen = float(cfg_.voronoi_widening_m / cell_);
    const float cmax = float(std::cos(cfg_.voronoi_min_angle_rad));
    const float dmin = float(0.5 * cfg_.door_min_m / cell_), dmax = float(0.5 * cfg_.door_max_m / cell_);
    // A graph cell between opposite closed cells (a passage, not a branch into a corner).
    auto ridge = [&](int i) { return graph_[std::size_t(i)] && cosang_[std::size_t(i)] <= cmax; };
    cuts_.create(open_.size(), CV_8UC1);
    cuts_.setTo(0);
    cut_ends_.clear();
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const int i = v * W + u;
        if (!ridge(i)) continue;
        const float d = ds[i];
        if (d < dmin || d > dmax) continue;
        bool narrowest = true;
        for (int y = std::max(0, v - rn); y <= std::min(H - 1, v + rn) && narrowest; ++y)
          for (int x = std::max(0, u - rn); x <= std::min(W - 1, u + rn); ++x) {
            const int j = y * W + x;
            if (j == i || !ridge(j) || (x - u) * (x - u) + (y - v) * (y - v) > rn * rn) continue;
            if (ds[j] < d || (ds[j] == d && j < i)) {
              narrowest = false;
              break;
            }
          }
        if (!narrowest) continue;
        const auto [b1, b2] = pair_[std::size_t(i)];
        const Vec2d p = xy(i), cut = xy(b2) - xy(b1);
        float side_max[2] = {0.f, 0.f};
        for (int y = std::max(0, v - rr); y <= std::min(H - 1, v + rr); ++y)
          for (int x = std::max(0, u - rr); x <= std::min(W - 1, u + rr); ++x) {
            const int j = y * W + x;
            if (!graph_[std::size_t(j)] || (x - u) * (x - u) + (y - v) * (y - v) > rr * rr) continue;
            const Vec2d q = Vec2d(x, y) - p;
            const double side = cut.x() * q.y() - cut.y() * q.x();
            if (side == 0) continue;
            float& m = side_max[side > 0 ? 0 : 1];
            m = std::max(m, ds[j]);
          }
        if (side_max[0] < d + widen || side_max[1] < d + widen) continue;
        const cv::Point c1(b1 % W, b1 / W), c2(b2 % W, b2 / W);
        cv::line(cuts_, c1, c2, cv::Scalar(255), 1, cv::LINE_8);
        cut_ends_.emplace_back(c1, c2);
      }
  }

  // Regions of open_ minus cuts_; the small ones join their neighbours across a cut; the other cuts
  // become door candidates. Fills comp_ with 1..n−1; returns n.
  int voronoi_labels(std::vector<WallGap>& gaps) {
    const int W = open_.cols, H = open_.rows;
    cv::bitwise_and(open_, ~cuts_, scratch_);
    const int n0 = cv::connectedComponents(scratch_, comp_, 4, CV_32S);
    std::vector<long long> area(std::size_t(std::max(n0, 1)), 0);
    for (int v = 0; v < H; ++v) {
      const int* c = comp_.ptr<int>(v);
      for (int u = 0; u < W; ++u) ++area[std::size_t(c[u])];
    }
    // The two regions each cut parts: the labels 4-adjacent to its open cells, by side.
    struct Cut {
      int a = 0, b = 0;
      cv::Point p, q;
    };
    std::vector<Cut> cuts;
    for (const auto& [c1, c2] : cut_ends_) {
      Cut k{0, 0, c1, c2};
      const Vec2d dir = Vec2d(c2.x - c1.x, c2.y - c1.y);
      cv::LineIterator it(cuts_, c1, c2, 8);
      for (int s = 0; s < it.count; ++s, ++it) {
        const cv::Point c = it.pos();
        for (const cv::Point o : {cv::Point(1, 0), cv::Point(-1, 0), cv::Point(0, 1), cv::Point(0, -1)}) {
          const cv::Point z = c + o;
          if (z.x < 0 || z.y < 0 || z.x >= W || z.y >= H) continue;
          const int l = comp_.at<int>(z.y, z.x);
          if (l <= 0) continue;
          const double side = dir.x() * o.y - dir.y() * o.x;
          if (side > 0 && !k.a) k.a = l;
          if (side < 0 && !k.b) k.b = l;
        }
      }
      if (k.a && k.b && k.a != k.b) cuts.push_back(k);
    }
    std::vector<int> root(std::size_t(std::max(n0, 1)));
    std::iota(root.begin(), root.end(), 0);
    auto find = [&](int x) {
      while (root[std::size_t(x)] != x) x = root[std::size_t(x)] = root[std::size_t(root[std::size_t(x)])];
      return x;
    };
    const double min_cells = cfg_.min_room_area_m2 / (cell_ * cell_);
    for (bool changed = true; changed;) {  // the smallest region first, into its largest neighbour across a cut
      changed = false;
      int small = -1, into = -1;
      for (const Cut& k : cuts) {
        const int a = find(k.a), b = find(k.b);
        if (a == b) continue;
        const auto [lo, hi] = area[std::size_t(a)] <= area[std::size_t(b)] ? std::pair(a, b) : std::pair(b, a);
        if (double(area[std::size_t(lo)]) >= min_cells) continue;
        if (small < 0 || area[std::size_t(lo)] < area[std::size_t(small)] ||
            (lo == small && area[std::size_t(hi)] > area[std::size_t(into)])) {
          small = lo;
          into = hi;
        }
      }
      if (small >= 0) {
        root[std::size_t(small)] = into;
        area[std::size_t(into)] += area[std::size_t(small)];
        changed = true;
      }
    }
    std::vector<int> id(std::size_t(std::max(n0, 1)), 0);
    int n = 1;
    for (int l = 1; l < n0; ++l)
      if (find(l) == l) id[std::size_t(l)] = n++;
    for (int v = 0; v < H; ++v) {
      int* c = comp_.ptr<int>(v);
      for (int u = 0; u < W; ++u) c[u] = c[u] > 0 ? id[std::size_t(find(c[u]))] : 0;
    }
    // The cut cells of merged regions join them; the other cuts are door candidates.
    for (const Cut& k : cuts) {
      const bool merged = find(k.a) == find(k.b);
      if (merged) {
        cv::LineIterator it(cuts_, k.p, k.q, 8);
        for (int s = 0; s < it.count; ++s, ++it) {
          const cv::Point c = it.pos();
          if (open_.at<std::uint8_t>(c.y, c.x)) comp_.at<int>(c.y, c.x) = id[std::size_t(find(k.a))];
        }
        continue;
      }
      gaps.push_back(cut_door(k.p, k.q));
    }
    return n;
  }

  // The map position of a raster cell's centre.
  Vec2d cell_centre(const cv::Point& c) const { return origin_ + Vec2d((c.x + 0.5) * cell_, (c.y + 0.5) * cell_); }
  // A Voronoi cut between the closed cells p and q as a door candidate.
  WallGap cut_door(const cv::Point& p, const cv::Point& q) const {
    WallGap g;
    g.segment = Segment2d(cell_centre(p), cell_centre(q));
    g.door = true;
    return g;
  }

  // markers_: seeds > 0 on open cells, 0 elsewhere; after: every open cell a seed reaches holds its
  // label or −1 (where two meet), every closed cell `bg`.
  void flood(int bg) {
    const int W = markers_.cols, H = markers_.rows;
    // Contiguous rasters (cv::Mat::create allocates them so): cell i = y·W + x.
    BEVSTRUCT_CHECK(markers_.isContinuous() && open_.isContinuous() && dist_.isContinuous(),
                    "FreeSpaceRoomSegmenter: rasters must be contiguous");
    int* mk = markers_.ptr<int>(0);
    const std::uint8_t* op = open_.ptr<std::uint8_t>(0);
    const float* ds = dist_.ptr<float>(0);
    // A max-heap of (distance, cell), the larger cell index first among equal distances, in a buffer
    // kept between runs: one 64-bit key each, the distance's bits (a float ≥ 0 orders as its bit
    // pattern) over the cell index.
    heap_.clear();
    auto key = [](float d, int j) {
      std::uint32_t b;
      std::memcpy(&b, &d, sizeof b);
      return (std::uint64_t(b) << 32) | std::uint32_t(j);
    };
    queued_.assign(std::size_t(W) * std::size_t(H), 0);
    // Cell i's 4-neighbours (right, left, down, up), −1 off the raster.
    auto neighbours = [W, H](int i) {
      const int u = i % W, v = i / W;
      return std::array<int, 4>{u + 1 < W ? i + 1 : -1, u > 0 ? i - 1 : -1, v + 1 < H ? i + W : -1, v > 0 ? i - W : -1};
    };
    auto push_neighbours = [&](int i) {
      for (int j : neighbours(i))
        if (j >= 0 && op[j] && mk[j] == 0 && !queued_[std::size_t(j)]) {
          queued_[std::size_t(j)] = 1;
          heap_.push_back(key(ds[j] > 0.f ? ds[j] : 0.f, j));
          std::push_heap(heap_.begin(), heap_.end());
        }
    };
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u)
        if (mk[v * W + u] > 0) push_neighbours(v * W + u);
    while (!heap_.empty()) {
      std::pop_heap(heap_.begin(), heap_.end());
      const int i = int(heap_.back() & 0xffffffffu);
      heap_.pop_back();
      int a = 0;
      bool two = false;
      for (int j : neighbours(i)) {
        if (j < 0) continue;
        const int l = mk[j];
        if (l <= 0) continue;
        if (!a) a = l;
        else if (l != a) two = true;
      }
      if (two || !a) {
        mk[i] = -1;
        continue;
      }
      mk[i] = a;
      push_neighbours(i);
    }
    const std::size_t n = std::size_t(W) * std::size_t(H);
    for (std::size_t i = 0; i < n; ++i)
      if (!op[i]) mk[i] = bg;
  }

  // Every cell outside the rooms that touches one (4-neighbours) joins it, unless that neighbour
  // lies on a wall line or a closed gap (lines_): a room reaches the map's lines, not past them.
  void grow_once(cv::Mat& labels) {
    labels.copyTo(grown_);
    const int W = labels.cols, H = labels.rows;
    for (int v = 0; v < H; ++v) {
      int* g = grown_.ptr<int>(v);
      const int* lc = labels.ptr<int>(v);
      const int* lu = v > 0 ? labels.ptr<int>(v - 1) : nullptr;
      const int* ld = v + 1 < H ? labels.ptr<int>(v + 1) : nullptr;
      const std::uint8_t* nc = lines_.ptr<std::uint8_t>(v);
      const std::uint8_t* nu = v > 0 ? lines_.ptr<std::uint8_t>(v - 1) : nullptr;
      const std::uint8_t* nd = v + 1 < H ? lines_.ptr<std::uint8_t>(v + 1) : nullptr;
      for (int u = 0; u < W; ++u) {
        if (g[u] != 0) continue;
        // The first labelled neighbour off the lines, in the order left, right, up, down.
        int l = 0;
        if (u > 0 && !nc[u - 1]) l = lc[u - 1];
        if (!l && u + 1 < W && !nc[u + 1]) l = lc[u + 1];
        if (!l && lu && !nu[u]) l = lu[u];
        if (!l && ld && !nd[u]) l = ld[u];
        g[u] = l;
      }
    }
    std::swap(labels, grown_);
  }

  void find_gaps(const std::vector<MapWall>& walls, std::vector<WallGap>& gaps) {
    const int n = int(walls.size());
    grid_.reset(2.0);
    for (int i = 0; i < n; ++i)
      if (walls[i].segment.is_finite()) grid_.set(i, walls[i].segment);
    for (int i = 0; i < n; ++i) {
      const Segment2d& S = walls[i].segment;
      if (!S.is_finite() || S.length() <= 0) continue;
      const Vec2d u = S.direction();
      const Vec2d nrm(-u.y(), u.x());
      for (int e = 0; e < 2; ++e) {
        const Vec2d p = e == 0 ? S.p2 : S.p1;
        const Vec2d d = e == 0 ? u : Vec2d(-u);
        if (junction(walls, i, p)) continue;
        const Segment2d ray(p, p + cfg_.door_max_m * d);
        near_.clear();
        grid_.query_segment(ray, cfg_.door_offset_m + 0.1, near_);
        double best = std::numeric_limits<double>::infinity();
        Vec2d end = p;
        int with = -1;
        for (int j : near_) {
          if (j == i) continue;
          const Segment2d& R = walls[j].segment;
          if (!R.is_finite() || R.length() <= 0) continue;
          const double ang = line_angle_diff(walls[i].line.alpha, walls[j].line.alpha);
          if (ang <= cfg_.door_parallel_rad) {
            // The near end q of a collinear wall that lies on beyond p.
            const double a1 = (R.p1 - p).dot(d), a2 = (R.p2 - p).dot(d);
            const Vec2d q = a1 <= a2 ? R.p1 : R.p2;
            const double along = std::min(a1, a2);
            if (along <= 0 || along > cfg_.door_max_m) continue;
            if (std::abs((q - p).dot(nrm)) > cfg_.door_offset_m) continue;
            if (along < best) {
              best = along;
              end = p + along * d;
              with = j;
            }
          } else if (ang >= cfg_.door_cross_min_rad) {
            // The ray's crossing with a wall across it (its extent widened by the wall extension).
            const Vec2d r = R.direction();
            const double den = d.x() * r.y() - d.y() * r.x();
            if (std::abs(den) < 1e-9) continue;
            const Vec2d w = R.p1 - p;
            const double s = (w.x() * r.y() - w.y() * r.x()) / den;
            const double t = (w.x() * d.y() - w.y() * d.x()) / den;
            if (s <= 0 || s > cfg_.door_max_m) continue;
            if (t < -cfg_.wall_extend_m || t > R.length() + cfg_.wall_extend_m) continue;
            if (s < best) {
              best = s;
              end = p + s * d;
              with = j;
            }
          }
        }
        if (with < 0 || best <= cfg_.wall_extend_m) continue;  // touching: the extension closes it
        WallGap g;
        g.segment = Segment2d(p, end);
        g.wall_a = walls[i].id;
        g.wall_b = walls[with].id;
        g.door = best >= cfg_.door_min_m;
        bool dup = false;  // both jambs of one gap look at each other
        for (const WallGap& o : gaps)
          if (((o.segment.p1 - g.segment.p2).norm() < 0.1 && (o.segment.p2 - g.segment.p1).norm() < cfg_.door_offset_m) ||
              ((o.segment.p1 - g.segment.p1).norm() < 0.1 && (o.segment.p2 - g.segment.p2).norm() < 0.1))
            dup = true;
        if (!dup) gaps.push_back(g);
      }
    }
  }

  // obstacles_ = the cells of the occupied blobs at most obstacle_max_m across (box side) that keep one cell
  // clear of the map's lines (lines_: the walls and the gaps closed between them).
  void mark_obstacles(const cv::Mat& occupied) {
    const int n = cv::connectedComponentsWithStats(occupied, obst_lab_, obst_stats_, obst_cent_, 8, CV_32S);
    cv::dilate(lines_, obst_near_, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
    const double max_px = cfg_.obstacle_max_m / cell_;
    obst_keep_.assign(std::size_t(std::max(n, 1)), 0);
    for (int k = 1; k < n; ++k)
      obst_keep_[std::size_t(k)] = std::max(obst_stats_.at<int>(k, cv::CC_STAT_WIDTH),
                                            obst_stats_.at<int>(k, cv::CC_STAT_HEIGHT)) <= max_px;
    for (int v = 0; v < obst_lab_.rows; ++v) {
      const int* l = obst_lab_.ptr<int>(v);
      const std::uint8_t* near = obst_near_.ptr<std::uint8_t>(v);
      for (int u = 0; u < obst_lab_.cols; ++u)
        if (l[u] > 0 && near[u] != 0) obst_keep_[std::size_t(l[u])] = 0;  // touches a wall: part of it
    }
    obstacles_.create(occupied.size(), CV_8UC1);
    for (int v = 0; v < obst_lab_.rows; ++v) {
      const int* l = obst_lab_.ptr<int>(v);
      std::uint8_t* o = obstacles_.ptr<std::uint8_t>(v);
      for (int u = 0; u < obst_lab_.cols; ++u) o[u] = l[u] > 0 && obst_keep_[std::size_t(l[u])] ? 255 : 0;
    }
  }

  // True when the end p of wall i lies within junction_m (beyond half its thickness) of another wall that crosses
  // wall i's line at door_cross_min_rad or more: a T or L junction.
  bool junction(const std::vector<MapWall>& walls, int i, const Vec2d& p) {
    if (cfg_.junction_m <= 0) return false;
    junction_near_.clear();
    grid_.query_segment(Segment2d(p, p), cfg_.junction_m + 0.5, junction_near_);
    for (int j : junction_near_) {
      if (j == i) continue;
      const Segment2d& R = walls[j].segment;
      if (!R.is_finite() || R.length() <= 0) continue;
      if (line_angle_diff(walls[i].line.alpha, walls[j].line.alpha) < cfg_.door_cross_min_rad) continue;
      const double half = std::isfinite(walls[j].thickness_m) ? 0.5 * std::max(0.0, walls[j].thickness_m) : 0.0;
      if (point_segment_distance(p, R) <= half + cfg_.junction_m) return true;
    }
    return false;
  }

  void wall_lists(const std::vector<MapWall>& walls, RoomSegmentation& out) const {
    std::vector<std::set<int>> of(out.rooms.size() + 1);
    for (const MapWall& w : walls) {
      if (!w.segment.is_finite() || w.segment.length() <= 0) continue;
      const Vec2d u = w.segment.direction();
      const Vec2d nrm(-u.y(), u.x());
      const double t = std::isfinite(w.thickness_m) ? std::max(0.0, w.thickness_m) : 0.0;
      const double off = 0.5 * t + cfg_.grow_m + 1.0 * cell_;
      const double L = w.segment.length();
      std::map<int, int> seen;
      for (double s = 0; s <= L; s += 0.5 * cell_)
        for (double side : {-1.0, 1.0})
          if (const int l = label_at(out.labels, w.segment.p1 + s * u + side * off * nrm)) ++seen[l];
      for (const auto& [room, cnt] : seen)
        if (cnt * 0.5 * cell_ >= 0.3) of[std::size_t(room)].insert(w.id);  // 0.3 m of the wall beside the room
    }
    for (Room& r : out.rooms) r.wall_ids.assign(of[std::size_t(r.id)].begin(), of[std::size_t(r.id)].end());
  }

  RoomSegmentationConfig cfg_{};
  Vec2d origin_ = Vec2d::Zero();
  double cell_ = 0.1;
  detail::SegmentGrid grid_;
  std::vector<int> near_, junction_near_;
  cv::Mat obstacles_, scratch_, obst_lab_, obst_stats_, obst_cent_, obst_near_;
  std::vector<std::uint8_t> obst_keep_;
  cv::Mat barrier_, lines_, open_, comp_, dist_, grown_, core_, markers_;
  std::vector<char> queued_;
  std::vector<MapWall> all_walls_;  // run(map, …): the shown and the short walls
  std::vector<std::uint64_t> heap_;  // flood's priority queue, kept between runs
  // The Voronoi split's buffers, kept between runs.
  cv::Mat vdist_, vlab_, cuts_;
  std::vector<int> basis_;
  std::vector<std::uint8_t> graph_;
  std::vector<std::pair<int, int>> pair_;
  std::vector<float> cosang_;
  std::vector<std::pair<cv::Point, cv::Point>> cut_ends_;
};

}  // namespace bevstruct
