#pragma once
/// @file Post-processing of the tracked map into the output map.
///
/// Global fusion (map/global_map.hpp) tracks walls and columns. What a user
/// sees is that tracked map after seven stages, each `{Config, run(map, …) → map}`:
///  1. ReflectionFilter   (reflection_filter.hpp): mirror phantoms behind glass → reflection_ids;
///     first, because it needs the glass walls whatever their height evidence;
///  2. ClutterFilter      (clutter_filter.hpp): furniture and vehicles by height evidence → clutter_ids;
///  3. ColumnFilter       (column_filter.hpp): columns on a wall → on_wall_column_ids, columns whose
///     core the sensor saw free → seen_through_ids;
///  4. HiddenStretchTrimmer (hidden_stretch.hpp): end stretches no observer saw directly;
///  5. SupportTrimmer     (support_trim.hpp): end stretches no return lies beside → unsupported_ids;
///  6. ManhattanOptimizer (manhattan.hpp): dominant direction, snapping, corners;
///  7. Rooms (rooms.hpp): from the free space the sensor saw and the walls
///     (room_segmentation.hpp, with doors) when the evidence holds a free-space
///     grid, else the wall graph's faces (RoomConfig.method); RoomTracker and
///     DoorTracker keep the ids stable across outputs. Relations always come
///     from the wall graph.
/// PostProcessor composes them. It is not const: the room tracker remembers
/// the rooms it handed out, so that a room keeps its id from one output to
/// the next.

#include <algorithm>
#include <cmath>
#include <map>
#include <utility>

#include "bevstruct/map/structural_map.hpp"
#include "bevstruct/postprocess/clutter_filter.hpp"
#include "bevstruct/map/evidence.hpp"
#include "bevstruct/postprocess/hidden_stretch.hpp"
#include "bevstruct/postprocess/manhattan.hpp"
#include "bevstruct/postprocess/reflection_filter.hpp"
#include "bevstruct/postprocess/rooms.hpp"
#include "bevstruct/postprocess/support_trim.hpp"
#include "bevstruct/postprocess/column_filter.hpp"

namespace bevstruct {

/// The output stages' configs, in the order they run.
struct PostProcessConfig {
  ReflectionConfig reflections{};  ///< withholds mirror phantoms behind glass
  ClutterConfig clutter{};         ///< withholds low clutter by its height evidence
  ColumnFilterConfig columns{};    ///< withholds columns on a wall and columns the sensor saw through
  HiddenStretchConfig hidden{};    ///< trims stretches seen only through several mapped walls
  SupportTrimConfig support{};     ///< trims end stretches no return lies beside
  ManhattanConfig manhattan{};     ///< dominant direction, snapping, corner closure
  RoomConfig rooms{};              ///< rooms and relations (rooms.enabled = false: none)
  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    reflections.validate();
    clutter.validate();
    columns.validate();
    hidden.validate();
    support.validate();
    manhattan.validate();
    rooms.validate();
  }
};

/// The composed output stages.
class PostProcessor {
 public:
  using Config = PostProcessConfig;
  PostProcessor() = default;
  /// Validates and keeps the config.
  explicit PostProcessor(const PostProcessConfig& cfg)
      : cfg_((cfg.validate(), cfg)),
        reflections_(cfg_.reflections),
        clutter_(cfg_.clutter),
        columns_(cfg_.columns),
        hidden_(cfg_.hidden),
        support_(cfg_.support),
        manhattan_(cfg_.manhattan),
        rooms_(cfg_.rooms),
        segmenter_(cfg_.rooms.segmentation) {}
  const PostProcessConfig& config() const { return cfg_; }

  /// The output map from the tracked map and its evidence.
  StructuralMap run(StructuralMap tracked, const MapEvidence& ev = {}) {
    StructuralMap m = reflections_.run(std::move(tracked));
    m = clutter_.run(std::move(m), ev);
    m = columns_.run(std::move(m), ev);
    m = hidden_.run(std::move(m), ev);
    m = support_.run(std::move(m), ev);
    m.dominant_angle_rad = manhattan_.run(m.walls).dominant_angle_rad;
    if (cfg_.rooms.enabled) {
      const bool have_free = ev.free_space != nullptr && ev.free_space->tiles() > 0;
      const RoomMethod method = cfg_.rooms.method;
      const bool use_free = method == RoomMethod::kFreeSpace || (method == RoomMethod::kAuto && have_free);
      RoomsResult rr = rooms_.run(m.walls, m.columns, /*with_rooms=*/!use_free);  // the relations either way
      std::vector<Door> doors;
      if (use_free) {
        m.rooms_method = "free_space";
        if (have_free) {
          RoomSegmentation seg = segmenter_.run(m, *ev.free_space, ev.observers);
          rr.rooms = std::move(seg.rooms);
          doors = std::move(seg.doors);
        }
      } else {
        m.rooms_method = "wall_graph";
      }
      const std::map<int, int> renamed = room_tracker_.assign(rr.rooms, cfg_.rooms.room_match_jaccard);
      for (Door& d : doors) {
        d.rooms = {renamed.at(d.rooms[0]), renamed.at(d.rooms[1])};
        if (d.rooms[0] > d.rooms[1]) std::swap(d.rooms[0], d.rooms[1]);
      }
      door_tracker_.assign(doors);
      link_doors_to_rooms(rr.rooms, doors);  // under the tracked ids
      m.rooms = std::move(rr.rooms);
      m.doors = std::move(doors);
      m.relations = std::move(rr.relations);
      m.column_relations = std::move(rr.column_relations);
      link_walls_to_rooms(m.walls, m.rooms);
    }
    return m;
  }

  /// Forgets the room ids handed out (they restart at 1).
  void reset() {
    room_tracker_.reset();
    door_tracker_.reset();
  }

 private:
  PostProcessConfig cfg_{};
  ReflectionFilter reflections_{};
  ClutterFilter clutter_{};
  ColumnFilter columns_{};
  HiddenStretchTrimmer hidden_{};
  SupportTrimmer support_{};
  ManhattanOptimizer manhattan_{};
  RoomExtractor rooms_{};
  FreeSpaceRoomSegmenter segmenter_{};
  RoomTracker room_tracker_{};
  DoorTracker door_tracker_{};
};

}  // namespace bevstruct
