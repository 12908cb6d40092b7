// Global fusion: GlobalMapper and its configs, the output stages (PostProcessor), the StructuralMap output
// (simple objects + numpy arrays), map.json / SVG / PNG, association helpers
// and the SE(3) levelling. Every array returned is a new copy; inputs are
// read once into C++ values (one copy, documented per call).
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <cstring>
#include <limits>

#include "bevstruct/cloud/level.hpp"
#include "bevstruct/io/map_json.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/postprocess/postprocess.hpp"
#include "bevstruct/offline/wall_refine.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace {

// SE2 | (3,) [x, y, yaw] | (3, 3) homogeneous SE(2) | (4, 4) or (3, 4) SE(3) (reduced with level_pose).
SE2d pose_from(py::handle h) {
  if (h.is_none()) return SE2d();
  if (py::isinstance<SE2d>(h)) return h.cast<SE2d>();
  py::array arr = py::array::ensure(h);
  if (!arr || (arr.dtype().kind() != 'f' && arr.dtype().kind() != 'i'))
    throw py::type_error("pose: expected an SE2, (x, y, yaw), a 3x3 SE(2) or a 4x4 / 3x4 SE(3) matrix");
  auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(arr);
  if (a.ndim() == 1 && a.shape(0) == 3) return SE2d(a.at(0), a.at(1), a.at(2));
  if (a.ndim() == 2 && a.shape(0) == 3 && a.shape(1) == 3)
    return SE2d(a.at(0, 2), a.at(1, 2), std::atan2(a.at(1, 0), a.at(0, 0)));
  if (a.ndim() == 2 && (a.shape(0) == 4 || a.shape(0) == 3) && a.shape(1) == 4) {
    Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
    for (int r = 0; r < int(a.shape(0)); ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = a.at(r, c);
    return level_pose<double>(M).T_map_level;
  }
  throw py::value_error("pose: expected shape (3,), (3, 3), (3, 4) or (4, 4)");
}

// (N, 4) endpoints x1 y1 x2 y2 → local walls (one copy).
void walls_from_array(py::handle h, LocalFusionResult& out) {
  if (h.is_none()) return;
  auto a = py_detail::float_matrix<double>(h, "walls", 4, 4);
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    const Segment2d s(d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]);
    BEVSTRUCT_CHECK(s.is_finite(), "walls: row " << i << " is not finite");
    BEVSTRUCT_CHECK(s.length() > 0, "walls: row " << i << " has equal endpoints");
    LocalWall w;
    w.line = PolarSegmentd::from_segment(s);
    w.total_length_m = s.length();
    out.walls.push_back(w);
  }
}
// (M, 3) cx cy r → local columns (one copy).
void columns_from_array(py::handle h, LocalFusionResult& out) {
  if (h.is_none()) return;
  auto a = py_detail::float_matrix<double>(h, "columns", 3, 3);
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    LocalColumn c;
    c.center_m = Vec2d(d[3 * i], d[3 * i + 1]);
    c.radius_m = d[3 * i + 2];
    out.columns.push_back(c);
  }
}

py::array_t<double> wall_array(const StructuralMap& m) {
  py::array_t<double> a({py::ssize_t(m.walls.size()), py::ssize_t(9)});
  auto* o = a.mutable_data();
  for (std::size_t i = 0; i < m.walls.size(); ++i) {
    const MapWall& w = m.walls[i];
    const double row[9] = {double(w.id), w.segment.p1.x(), w.segment.p1.y(), w.segment.p2.x(), w.segment.p2.y(),
                           w.line.rho, w.line.alpha, double(w.hits), double(w.misses)};
    std::memcpy(o + 9 * i, row, sizeof(row));
  }
  return a;
}
py::array_t<double> column_array(const StructuralMap& m) {
  py::array_t<double> a({py::ssize_t(m.columns.size()), py::ssize_t(4)});
  auto* o = a.mutable_data();
  for (std::size_t i = 0; i < m.columns.size(); ++i) {
    const MapColumn& c = m.columns[i];
    o[4 * i] = c.id;
    o[4 * i + 1] = c.center_m.x();
    o[4 * i + 2] = c.center_m.y();
    o[4 * i + 3] = c.radius_m;
  }
  return a;
}

py::array_t<std::uint8_t> bgr_to_array(const cv::Mat& img) {
  py::array_t<std::uint8_t> out({py::ssize_t(img.rows), py::ssize_t(img.cols), py::ssize_t(3)});
  for (int r = 0; r < img.rows; ++r) std::memcpy(out.mutable_data(r, 0, 0), img.ptr<std::uint8_t>(r), std::size_t(img.cols) * 3);
  return out;
}

std::string stats_repr(const GlobalUpdateStats& s) {
  return "GlobalUpdateStats(frame_index=" + std::to_string(s.frame_index) + ", walls_in=" + std::to_string(s.walls_in) +
         ", matched=" + std::to_string(s.walls_matched) + ", created=" + std::to_string(s.walls_created) +
         ", missed=" + std::to_string(s.walls_missed) + ", removed=" + std::to_string(s.walls_removed) +
         ", map_walls=" + std::to_string(s.map_walls) + ", map_columns=" + std::to_string(s.map_columns) + ")";
}

}  // namespace

void define_map(py::module_& m) {
  py::enum_<AssociationPolicy>(m, "AssociationPolicy", "Wall/column association: greedy (the method's) or optimal.")
      .value("kGreedy", AssociationPolicy::kGreedy)
      .value("kHungarian", AssociationPolicy::kHungarian);
  py::enum_<WallFilterModel>(m, "WallFilterModel", "Wall state: (rho, alpha) + extent filters, or joint 4-state.")
      .value("kLine2", WallFilterModel::kLine2)
      .value("kJoint4", WallFilterModel::kJoint4);
  py::enum_<ElementStatus>(m, "ElementStatus").value("kCandidate", ElementStatus::kCandidate).value("kConfirmed", ElementStatus::kConfirmed);
  py::enum_<ElementCategory>(m, "ElementCategory").value("kWall", ElementCategory::kWall).value("kColumn", ElementCategory::kColumn);
  py::enum_<RelationKind>(m, "RelationKind")
      .value("kCorner", RelationKind::kCorner)
      .value("kParallel", RelationKind::kParallel)
      .value("kPerpendicular", RelationKind::kPerpendicular);

#define BS_RW(Cls, field, doc) .def_readwrite(#field, &Cls::field, doc)
  py::class_<AssociationConfig>(m, "AssociationConfig", "Gates and policy of association (metres, radians).")
      .def(py::init<>())
      BS_RW(AssociationConfig, max_perpendicular_m, "tau_d: endpoint -> line gate [m]")
      BS_RW(AssociationConfig, max_angle_rad, "tau_theta: angle gate [rad]")
      BS_RW(AssociationConfig, min_overlap_ratio, "tau_o: overlap-ratio gate, [0, 1)")
      BS_RW(AssociationConfig, no_match_cost, "c0: cost of an unmatched measurement (costs are in [0, 1])")
      BS_RW(AssociationConfig, policy, "AssociationPolicy")
      BS_RW(AssociationConfig, column_max_distance_m, "column centre gate [m]")
      .def("validate", &AssociationConfig::validate);
  py::class_<VisibilityConfig>(m, "VisibilityConfig", "Sensor range/FOV and the occlusion test that decides misses.")
      .def(py::init<>())
      BS_RW(VisibilityConfig, bins, "rays per full turn")
      BS_RW(VisibilityConfig, max_range_m, "sensor range [m]")
      BS_RW(VisibilityConfig, fov_rad, "horizontal field of view centred on the sensor x axis [rad]")
      BS_RW(VisibilityConfig, occlusion_tolerance_m, "a surface this close behind the nearest still counts as seen [m]")
      BS_RW(VisibilityConfig, max_incidence_rad, "rays more grazing than this do not count [rad]")
      .def("validate", &VisibilityConfig::validate);
  py::class_<ManhattanConfig>(m, "ManhattanConfig", "Manhattan optimiser of the output map.")
      .def(py::init<>())
      BS_RW(ManhattanConfig, enabled, "False = leave walls untouched")
      BS_RW(ManhattanConfig, histogram_bins, "bins over [0, pi/2)")
      BS_RW(ManhattanConfig, snap_tolerance_rad, "tau_snap [rad]")
      BS_RW(ManhattanConfig, refine_window_rad, "walls within this of the peak refine theta0 [rad]")
      BS_RW(ManhattanConfig, close_corners, "move near-corner endpoints onto the intersection")
      BS_RW(ManhattanConfig, corner_max_gap_m, "corner endpoint distance [m]")
      BS_RW(ManhattanConfig, corner_angle_tolerance_rad, "allowed deviation from perpendicular [rad]")
      .def("validate", &ManhattanConfig::validate);
  py::enum_<RoomMethod>(m, "RoomMethod",
                        "How rooms are made: kAuto (free space when the run kept it, else the wall graph), "
                        "kFreeSpace or kWallGraph.")
      .value("kAuto", RoomMethod::kAuto)
      .value("kFreeSpace", RoomMethod::kFreeSpace)
      .value("kWallGraph", RoomMethod::kWallGraph);
  py::class_<FreeSpaceConfig>(m, "FreeSpaceConfig", "The free space the sensor saw (map/free_space.hpp).")
      .def(py::init<>())
      BS_RW(FreeSpaceConfig, enabled, "False = no free space kept (rooms come from the wall graph)")
      BS_RW(FreeSpaceConfig, cell_m, "cell size [m]")
      BS_RW(FreeSpaceConfig, bearing_bins, "bearing bins per frame (the nearest return of each)")
      BS_RW(FreeSpaceConfig, max_gap_rad, "larger bearing gaps between returns claim nothing [rad]")
      BS_RW(FreeSpaceConfig, max_range_m, "returns beyond this claim nothing [m]")
      BS_RW(FreeSpaceConfig, tile_cells, "tile side [cells]")
      BS_RW(FreeSpaceConfig, max_tiles, "memory bound: tiles kept at most (2 * tile_cells^2 bytes each)")
      BS_RW(FreeSpaceConfig, max_extent_m, "tiles farther than this from the first one are refused [m]")
      BS_RW(FreeSpaceConfig, clear_occupied, "a cell a later frame sees free is no longer occupied")
      .def("validate", &FreeSpaceConfig::validate);
  py::enum_<RoomRegions>(m, "RoomRegions",
                         "How the free space splits into regions: kDistanceFlood (a flood over the distance "
                         "transform), kVoronoi (critical points of the Voronoi graph) or kFloodAndVoronoi (the "
                         "Voronoi cuts, then the flood).")
      .value("kDistanceFlood", RoomRegions::kDistanceFlood)
      .value("kVoronoi", RoomRegions::kVoronoi)
      .value("kFloodAndVoronoi", RoomRegions::kFloodAndVoronoi);
  py::class_<RoomSegmentationConfig>(m, "RoomSegmentationConfig",
                                     "Rooms from the free space and the walls (postprocess/room_segmentation.hpp).")
      .def(py::init<>())
      BS_RW(RoomSegmentationConfig, segment_cell_m, "raster cell [m], a whole multiple of the free-space cell")
      BS_RW(RoomSegmentationConfig, door_min_m, "narrower gaps in the wall outline are closed as wall [m]")
      BS_RW(RoomSegmentationConfig, door_max_m, "wider gaps are open space, not doors [m]")
      BS_RW(RoomSegmentationConfig, door_offset_m, "collinear jambs: the far wall's end within this of the line [m]")
      BS_RW(RoomSegmentationConfig, door_parallel_rad, "collinear jambs: |dtheta| at most this [rad]")
      BS_RW(RoomSegmentationConfig, door_cross_min_rad, "a side wall across the ray at this angle or more [rad]")
      BS_RW(RoomSegmentationConfig, junction_m, "a wall end this near a crossing wall is a junction, not a jamb [m]; 0 = off")
      BS_RW(RoomSegmentationConfig, door_probe_m, "how far off a door's midpoint its two rooms are looked for [m]")
      BS_RW(RoomSegmentationConfig, wall_extend_m, "walls are drawn this much longer at each end [m]")
      BS_RW(RoomSegmentationConfig, min_room_area_m2, "smaller components are not rooms [m^2]")
      BS_RW(RoomSegmentationConfig, min_room_width_m, "components with a narrower inscribed circle are not rooms [m]")
      BS_RW(RoomSegmentationConfig, grow_m, "rooms grow this far into the wall cells around them [m]")
      BS_RW(RoomSegmentationConfig, split_width_m, "free-space passages narrower than this split rooms [m]; 0 = off")
      BS_RW(RoomSegmentationConfig, use_occupied, "cells a return landed in are barriers too")
      BS_RW(RoomSegmentationConfig, obstacle_max_m,
            "an occupied blob at most this across, clear of the walls, is an object in the room [m]; 0 = off")
      BS_RW(RoomSegmentationConfig, require_visit, "a room must hold a place the sensor has been (when given)")
      BS_RW(RoomSegmentationConfig, regions, "RoomRegions: kDistanceFlood, kVoronoi or kFloodAndVoronoi")
      BS_RW(RoomSegmentationConfig, voronoi_neighbourhood_m, "kVoronoi: a critical point is the narrowest ridge cell within this [m]")
      BS_RW(RoomSegmentationConfig, voronoi_widening_m, "kVoronoi: the ridge widens by this on both sides of a cut [m]")
      BS_RW(RoomSegmentationConfig, voronoi_reach_m, "kVoronoi: ... within this radius [m]")
      BS_RW(RoomSegmentationConfig, voronoi_min_angle_rad,
            "kVoronoi: a ridge cell's two nearest closed cells at least this far apart as seen from it [rad]")
      .def("validate", &RoomSegmentationConfig::validate);
  py::class_<RoomConfig>(m, "RoomConfig", "Rooms (free-space segmentation or wall-graph faces) and relations.")
      .def(py::init<>())
      BS_RW(RoomConfig, enabled, "False = no rooms, no relations")
      BS_RW(RoomConfig, method, "RoomMethod: kAuto, kFreeSpace or kWallGraph")
      BS_RW(RoomConfig, segmentation, "RoomSegmentationConfig (free-space rooms and doors)")
      BS_RW(RoomConfig, node_merge_m, "endpoints closer than this are one node [m]")
      BS_RW(RoomConfig, junction_tolerance_m, "endpoint -> wall interior distance of a T junction [m]")
      BS_RW(RoomConfig, min_room_area_m2, "smaller faces are not rooms [m^2]")
      BS_RW(RoomConfig, parallel_tolerance_rad, "parallel pair tolerance [rad]")
      BS_RW(RoomConfig, perpendicular_tolerance_rad, "perpendicular pair tolerance [rad]")
      BS_RW(RoomConfig, relation_max_distance_m, "pairs farther apart are not related [m]")
      BS_RW(RoomConfig, room_match_jaccard, "wall-set overlap that keeps a room id")
      .def("validate", &RoomConfig::validate);
  py::class_<ReflectionConfig>(m, "ReflectionConfig", "Mirror phantoms behind glass (see postprocess/reflection_filter.hpp).")
      .def(py::init<>())
      BS_RW(ReflectionConfig, enabled, "False = keep walls that mirror another wall in a glass pane")
      BS_RW(ReflectionConfig, angle_rad, "mirror image <-> source wall angle gate [rad]")
      BS_RW(ReflectionConfig, distance_m, "mirror image <-> source wall distance gate, least depth behind the glass [m]")
      BS_RW(ReflectionConfig, min_overlap, "least share of the mirror image overlapping the source wall")
      BS_RW(ReflectionConfig, glass_margin_m, "the sight line may cross the glass line this far beyond its ends [m]")
      BS_RW(ReflectionConfig, index_cell_m, "spatial index cell [m]")
      .def("validate", &ReflectionConfig::validate);
  m.def(
      "find_reflections",
      [](py::handle segments, py::handle observers, py::handle second_observers, const ReflectionConfig& cfg) {
        cfg.validate();
        const auto S = py_detail::float_matrix<double>(segments, "segments", 4, 4);
        const auto O = py_detail::float_matrix<double>(observers, "observers", 2, 2);
        if (O.shape(0) != S.shape(0))
          throw py::value_error("observers: expected " + std::to_string(S.shape(0)) + " rows (one per segment), got " +
                                std::to_string(O.shape(0)));
        std::vector<PolarSegmentd> walls;
        std::vector<Vec2d> obs, obs2;
        for (py::ssize_t i = 0; i < S.shape(0); ++i) {
          const Segment2d sg(S.at(i, 0), S.at(i, 1), S.at(i, 2), S.at(i, 3));
          if (!sg.is_finite() || !(sg.length() > 0))
            throw py::value_error("segments: row " + std::to_string(i) + " is not a finite segment of positive length");
          walls.push_back(PolarSegmentd::from_segment(sg));
          obs.emplace_back(O.at(i, 0), O.at(i, 1));
        }
        if (!second_observers.is_none()) {
          const auto O2 = py_detail::float_matrix<double>(second_observers, "second_observers", 2, 2);
          if (O2.shape(0) != S.shape(0))
            throw py::value_error("second_observers: expected " + std::to_string(S.shape(0)) + " rows, got " +
                                  std::to_string(O2.shape(0)));
          for (py::ssize_t i = 0; i < S.shape(0); ++i) obs2.emplace_back(O2.at(i, 0), O2.at(i, 1));
        }
        const auto found = ReflectionFilter(cfg).run(walls, obs, obs2);
        py::array_t<std::int64_t> out({py::ssize_t(found.size()), py::ssize_t(3)});
        for (std::size_t k = 0; k < found.size(); ++k) {
          out.mutable_at(py::ssize_t(k), 0) = found[k].phantom;
          out.mutable_at(py::ssize_t(k), 1) = found[k].glass;
          out.mutable_at(py::ssize_t(k), 2) = found[k].source;
        }
        return out;
      },
      py::arg("segments"), py::arg("observers"), py::arg("second_observers") = py::none(),
      py::arg("config") = ReflectionConfig{},
      "Mirror phantoms behind glass (postprocess/reflection_filter.hpp). segments (N, 4) x1 y1 x2 y2 [m], observers (N, 2) "
      "sensor positions (NaN = unknown), optional second_observers (N, 2). Returns a new (M, 3) int64 array of "
      "(phantom, glass, source) row indices. The inputs are read (copied when not float64 C-contiguous).");
  py::class_<HeightMemoryConfig>(m, "HeightMemoryConfig", "Map-frame height memory (see height/height_memory.hpp).")
      .def(py::init<>())
      BS_RW(HeightMemoryConfig, enabled, "keep the memory while height evidence is measured (the clutter filter reads it)")
      BS_RW(HeightMemoryConfig, cell_m, "map-frame cell [m], > 0")
      BS_RW(HeightMemoryConfig, min_cell_returns, "a frame's height cell with this many returns is a dense view, >= 1")
      BS_RW(HeightMemoryConfig, min_visible_m, "height cells with a lower visible top are not recorded [m]")
      BS_RW(HeightMemoryConfig, min_below_m, "a place is low when its highest return is this far under the highest visible top of its dense views [m]")
      BS_RW(HeightMemoryConfig, min_frames, "dense views a place needs before it can be low, >= 1")
      BS_RW(HeightMemoryConfig, every_n_frames, "frames recorded: every n-th, >= 1")
      BS_RW(HeightMemoryConfig, max_cells, "cells kept at most (64 x 64 tiles); cells in new tiles beyond it are not recorded")
      .def("validate", &HeightMemoryConfig::validate);
  py::class_<ClutterConfig>(m, "ClutterConfig", "Withholds low clutter by its height evidence (see postprocess/clutter_filter.hpp).")
      .def(py::init<>())
      BS_RW(ClutterConfig, min_low_m, "summed low length (over frames) needed to withhold [m]")
      BS_RW(ClutterConfig, max_tall_fraction, "a wall with this share of tall evidence or more is kept")
      BS_RW(ClutterConfig, memory_min_fraction, "the remembered low length counts only when it covers this share of the wall")
      BS_RW(ClutterConfig, corner_gap_m, "a wall with no tall evidence meeting a withheld wall end to end within this is withheld too [m] (0 = off)")
      BS_RW(ClutterConfig, corner_min_low_m, "low length a withheld wall needs to spread its verdict to its corners [m]")
      BS_RW(ClutterConfig, corner_max_length_m, "longer walls are never withheld by the corner rule [m]")
      BS_RW(ClutterConfig, corner_min_angle_rad, "smallest angle between the two walls at such a corner [rad]")
      .def("validate", &ClutterConfig::validate);
  py::class_<ColumnFilterConfig>(m, "ColumnFilterConfig",
                                 "Withholds columns on a wall and columns the sensor saw through (see postprocess/column_filter.hpp).")
      .def(py::init<>())
      BS_RW(ColumnFilterConfig, enabled, "False = keep every column")
      BS_RW(ColumnFilterConfig, on_wall_fraction, "withheld when its centre is this share of its radius or less from a wall; 0 = off")
      BS_RW(ColumnFilterConfig, seen_through, "the seen-through test (needs the free-space grid)")
      BS_RW(ColumnFilterConfig, core_fraction, "the core: cells within this share of the radius of the centre, in [0, 1]")
      BS_RW(ColumnFilterConfig, min_free_fraction, "seen through when this share of the core was seen free, in (0, 1]")
      BS_RW(ColumnFilterConfig, face_margin_m, "the face ring reaches radius + this [m]; an occupied cell in it keeps the column")
      .def("validate", &ColumnFilterConfig::validate);
  py::class_<HiddenStretchConfig>(m, "HiddenStretchConfig",
                                  "Trims wall stretches seen only through several mapped walls (see postprocess/hidden_stretch.hpp).")
      .def(py::init<>())
      BS_RW(HiddenStretchConfig, enabled, "False = keep every stretch")
      BS_RW(HiddenStretchConfig, min_walls_crossed, "mapped walls a sight line must cross to hide a stretch, >= 1")
      BS_RW(HiddenStretchConfig, step_m, "sampling step from each end [m], > 0")
      BS_RW(HiddenStretchConfig, end_margin_m, "crossings this close to the crossed wall's ends do not count [m]")
      BS_RW(HiddenStretchConfig, near_margin_m, "crossings this close to the stretch do not count [m]")
      BS_RW(HiddenStretchConfig, min_length_m, "a wall trimmed below this is withheld (reflection_ids) [m]")
      .def("validate", &HiddenStretchConfig::validate);
  py::class_<SupportTrimConfig>(m, "SupportTrimConfig",
                                "Trims wall ends back to where returns lie beside them (see postprocess/support_trim.hpp).")
      .def(py::init<>())
      BS_RW(SupportTrimConfig, enabled, "False = keep every stretch")
      BS_RW(SupportTrimConfig, tol_m, "a hit cell's centre (FreeSpaceGrid hit) this close to a wall face [m], > 0")
      BS_RW(SupportTrimConfig, along_m, "... and this close to the sample along the wall [m], >= 0")
      BS_RW(SupportTrimConfig, step_m, "sampling step from each end [m], > 0")
      BS_RW(SupportTrimConfig, min_length_m, "a wall trimmed below this is withheld (unsupported_ids) [m]")
      BS_RW(SupportTrimConfig, min_supported_share,
            "a wall with fewer supported samples between its ends than this share is withheld, [0, 1]; 0 = off")
      .def("validate", &SupportTrimConfig::validate);
  py::class_<GlobalMapConfig>(m, "GlobalMapConfig", "Parameters of global fusion (see map/global_map.hpp).")
      .def(py::init<>())
      BS_RW(GlobalMapConfig, association, "AssociationConfig")
      BS_RW(GlobalMapConfig, visibility, "VisibilityConfig")
      BS_RW(GlobalMapConfig, confirm_hits, "N: hits that confirm a candidate")
      BS_RW(GlobalMapConfig, candidate_max_misses, "misses that prune a candidate")
      BS_RW(GlobalMapConfig, candidate_max_idle_frames, "frames unseen that prune a candidate")
      BS_RW(GlobalMapConfig, confirmed_max_consecutive_misses, "cap on the consecutive misses that remove a confirmed element")
      BS_RW(GlobalMapConfig, max_drift_m, "observed this far from its first observation = dynamic [m]")
      BS_RW(GlobalMapConfig, min_wall_length_m, "shorter local walls are ignored [m]")
      BS_RW(GlobalMapConfig, min_confirm_length_m, "shortest confirmable wall [m]")
      BS_RW(GlobalMapConfig, min_short_length_m, "shortest short wall (a door jamb kept for the room stage, not shown) [m]")
      BS_RW(GlobalMapConfig, extent_support_hits, "measurements that must reach past the extent gate before an end moves out, in [1, 4]")
      BS_RW(GlobalMapConfig, min_visible_length_m, "visible length needed for a miss [m]")
      BS_RW(GlobalMapConfig, min_visible_column_rays, "rays reaching a column needed for a miss")
      BS_RW(GlobalMapConfig, wall_filter, "WallFilterModel (kLine2 default, kJoint4 the method's)")
      BS_RW(GlobalMapConfig, sigma_rho_m, "sigma_r at the wall midpoint [m]")
      BS_RW(GlobalMapConfig, sigma_alpha_rad, "sigma_alpha [rad]")
      BS_RW(GlobalMapConfig, sigma_extent_m, "endpoint error along the wall [m]")
      BS_RW(GlobalMapConfig, extent_gate_m, "a measured end within this refines the estimate [m]")
      BS_RW(GlobalMapConfig, process_noise_rho_m, "random walk per update at the midpoint [m]")
      BS_RW(GlobalMapConfig, process_noise_alpha_rad, "random walk per update of the angle [rad]")
      BS_RW(GlobalMapConfig, process_noise_extent_m, "random walk per update of the endpoints [m]")
      BS_RW(GlobalMapConfig, use_local_covariance, "use LocalWall.cov instead of sigma_rho_m / sigma_alpha_rad")
      BS_RW(GlobalMapConfig, column_min_radius_m, "smaller local columns are ignored [m]")
      BS_RW(GlobalMapConfig, column_max_radius_m, "larger local columns are ignored [m]")
      BS_RW(GlobalMapConfig, column_max_average_count, "running-mean window cap")
      BS_RW(GlobalMapConfig, sigma_column_m, "initial column centre std [m]")
      BS_RW(GlobalMapConfig, merge_duplicates, "merge duplicate collinear walls of the state")
      BS_RW(GlobalMapConfig, merge_angle_rad, "duplicate angle tolerance [rad]")
      BS_RW(GlobalMapConfig, merge_distance_m, "duplicate endpoint -> line tolerance [m]")
      BS_RW(GlobalMapConfig, merge_max_gap_m, "duplicate largest gap [m]")
      BS_RW(GlobalMapConfig, absorb_duplicates, "an unmatched piece of a matched wall only extends it")
      BS_RW(GlobalMapConfig, index_cell_m, "spatial index cell [m]")
      BS_RW(GlobalMapConfig, use_spatial_index, "False = brute-force association (baseline)")
      BS_RW(GlobalMapConfig, use_angular_buffer, "False = brute-force visibility rays (baseline)")
      BS_RW(GlobalMapConfig, observer_cell_m, "one sensor place is kept per cell of this size [m] (the output stages' evidence)")
      BS_RW(GlobalMapConfig, max_observers, "places kept at most")
      BS_RW(GlobalMapConfig, include_candidates, "tracked_map() lists candidates too")
      .def("validate", &GlobalMapConfig::validate, "Raise ValueError naming the first bad field.");
  py::class_<PostProcessConfig>(m, "PostProcessConfig",
                                "The output stages, in order: reflections, clutter, columns, hidden stretches, support trims, Manhattan, rooms "
                                "(see postprocess/postprocess.hpp).")
      .def(py::init<>())
      BS_RW(PostProcessConfig, reflections, "ReflectionConfig")
      BS_RW(PostProcessConfig, clutter, "ClutterConfig")
      BS_RW(PostProcessConfig, columns, "ColumnFilterConfig")
      BS_RW(PostProcessConfig, hidden, "HiddenStretchConfig")
      BS_RW(PostProcessConfig, support, "SupportTrimConfig")
      BS_RW(PostProcessConfig, manhattan, "ManhattanConfig")
      BS_RW(PostProcessConfig, rooms, "RoomConfig")
      .def("validate", &PostProcessConfig::validate, "Raise ValueError naming the first bad field.");
#undef BS_RW

  py::class_<GlobalUpdateStats>(m, "GlobalUpdateStats", "What one GlobalMapper.update did.")
      .def_readonly("frame_index", &GlobalUpdateStats::frame_index)
      .def_readonly("walls_in", &GlobalUpdateStats::walls_in)
      .def_readonly("walls_matched", &GlobalUpdateStats::walls_matched)
      .def_readonly("walls_absorbed", &GlobalUpdateStats::walls_absorbed)
      .def_readonly("walls_created", &GlobalUpdateStats::walls_created)
      .def_readonly("walls_missed", &GlobalUpdateStats::walls_missed)
      .def_readonly("walls_confirmed", &GlobalUpdateStats::walls_confirmed)
      .def_readonly("walls_removed", &GlobalUpdateStats::walls_removed)
      .def_readonly("walls_merged", &GlobalUpdateStats::walls_merged)
      .def_readonly("columns_in", &GlobalUpdateStats::columns_in)
      .def_readonly("columns_matched", &GlobalUpdateStats::columns_matched)
      .def_readonly("columns_created", &GlobalUpdateStats::columns_created)
      .def_readonly("columns_missed", &GlobalUpdateStats::columns_missed)
      .def_readonly("columns_removed", &GlobalUpdateStats::columns_removed)
      .def_readonly("association_pairs", &GlobalUpdateStats::association_pairs)
      .def_readonly("map_walls", &GlobalUpdateStats::map_walls)
      .def_readonly("map_columns", &GlobalUpdateStats::map_columns)
      .def("__repr__", &stats_repr);

  py::class_<MapWall>(m, "MapWall", "A map wall (map frame). Vectors are float64 numpy copies.")
      .def_readonly("id", &MapWall::id)
      .def_readonly("category", &MapWall::category)
      .def_readonly("status", &MapWall::status)
      .def_property_readonly("p1", [](const MapWall& w) { return Vec2d(w.segment.p1); }, "first endpoint [m]")
      .def_property_readonly("p2", [](const MapWall& w) { return Vec2d(w.segment.p2); }, "second endpoint [m]")
      .def_readonly("line", &MapWall::line, "polar state PolarSegment (rho >= 0)")
      .def_property_readonly("rho", [](const MapWall& w) { return w.line.rho; })
      .def_property_readonly("alpha", [](const MapWall& w) { return w.line.alpha; })
      .def_property_readonly("length_m", &MapWall::length_m)
      .def_readonly("cov", &MapWall::cov, "(2, 2) covariance of (rho, alpha)")
      .def_readonly("cov4", &MapWall::cov4, "(4, 4) covariance of (rho, alpha, d1, d2)")
      .def_readonly("hits", &MapWall::hits)
      .def_readonly("misses", &MapWall::misses)
      .def_readonly("first_frame", &MapWall::first_frame)
      .def_readonly("last_frame", &MapWall::last_frame)
      .def_readonly("thickness_m", &MapWall::thickness_m)
      .def_readonly("tall_m", &MapWall::tall_m, "summed height evidence: length reaching the height band's top [m]")
      .def_readonly("low_m", &MapWall::low_m, "summed height evidence: length stopping short of the visible top [m]")
      .def_readonly("room_ids", &MapWall::room_ids)
      .def_readonly("observer_m", &MapWall::observer_m, "mean sensor position of the frames that saw it [m]; NaN = unknown")
      .def_readonly("nearest_observer_m", &MapWall::nearest_observer_m,
                    "sensor position of the frame that saw it from closest [m]; NaN = unknown")
      .def("__repr__", [](const MapWall& w) {
        return "MapWall(id=" + std::to_string(w.id) + ", p1=(" + std::to_string(w.segment.p1.x()) + ", " +
               std::to_string(w.segment.p1.y()) + "), p2=(" + std::to_string(w.segment.p2.x()) + ", " +
               std::to_string(w.segment.p2.y()) + "), hits=" + std::to_string(w.hits) + ")";
      });
  py::class_<MapColumn>(m, "MapColumn", "A map column (map frame).")
      .def_readonly("id", &MapColumn::id)
      .def_readonly("category", &MapColumn::category)
      .def_readonly("status", &MapColumn::status)
      .def_readonly("center_m", &MapColumn::center_m)
      .def_readonly("radius_m", &MapColumn::radius_m)
      .def_readonly("center_cov", &MapColumn::center_cov)
      .def_readonly("radius_var", &MapColumn::radius_var)
      .def_readonly("hits", &MapColumn::hits)
      .def_readonly("misses", &MapColumn::misses)
      .def_readonly("first_frame", &MapColumn::first_frame)
      .def_readonly("last_frame", &MapColumn::last_frame)
      .def("__repr__", [](const MapColumn& c) {
        return "MapColumn(id=" + std::to_string(c.id) + ", center=(" + std::to_string(c.center_m.x()) + ", " +
               std::to_string(c.center_m.y()) + "), radius=" + std::to_string(c.radius_m) + ")";
      });
  py::class_<Room>(m, "Room", "A room polygon (counter-clockwise) with its bounding walls.")
      .def_readonly("id", &Room::id)
      .def_property_readonly("polygon", [](const Room& r) { return py_detail::to_array<double, 2>(r.polygon); },
                             "(K, 2) float64 vertices [m] (copy)")
      .def_readonly("area_m2", &Room::area_m2)
      .def_readonly("wall_ids", &Room::wall_ids)
      .def_readonly("door_ids", &Room::door_ids)
      .def("__repr__", [](const Room& r) {
        return "Room(id=" + std::to_string(r.id) + ", area_m2=" + std::to_string(r.area_m2) +
               ", walls=" + std::to_string(r.wall_ids.size()) + ")";
      });
  m.def(
      "label_polygons",
      [](py::handle labels, Vec2d origin, double cell_m, double simplify_cells) {
        py::array arr = py::array::ensure(labels);
        if (!arr || arr.dtype().kind() != 'i')
          throw py::type_error("labels: expected an integer array");
        if (arr.ndim() != 2) throw py::value_error("labels: expected a 2-D array, got ndim " + std::to_string(arr.ndim()));
        const auto a = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>::ensure(arr);
        if (!origin.allFinite()) throw py::value_error("origin: must be finite");
        const cv::Mat L(int(a.shape(0)), int(a.shape(1)), CV_32SC1, const_cast<std::int32_t*>(a.data()));
        double mx = 0;
        if (!L.empty()) cv::minMaxLoc(L, nullptr, &mx);
        std::vector<std::vector<Vec2d>> polys;
        {
          py::gil_scoped_release release;
          polys = label_polygons(L, int(mx), origin, cell_m, simplify_cells);
        }
        py::list out;
        for (const auto& p : polys) out.append(py_detail::to_array<double, 2>(p));
        return out;
      },
      py::arg("labels"), py::arg("origin"), py::arg("cell_m"), py::arg("simplify_cells") = 1.0,
      "The outer contour of each label 1..max of an (H, W) integer image (row = y, column = x, cell (u, v)\n"
      "centred at origin + (u + 0.5, v + 0.5) * cell_m) as a counter-clockwise (K, 2) polygon [m]; list\n"
      "index k - 1 holds label k, empty (0, 2) when the label has no cells. Holes are filled.");
  py::class_<FreeSpaceGrid>(m, "FreeSpaceGrid",
                            "The free space the sensor saw, in the map frame (map/free_space.hpp). A Pipeline keeps "
                            "one (Pipeline.free_space).")
      .def(py::init<const FreeSpaceConfig&>(), py::arg("config") = FreeSpaceConfig{})
      .def_property_readonly("config", &FreeSpaceGrid::config)
      .def(
          "integrate",
          [](FreeSpaceGrid& g, py::handle points, const SE2d& T) {
            const auto a = py_detail::float_matrix<float>(points, "points", 2, 2);
            const auto pts = py_detail::as_points<float, 2>(a);
            py::gil_scoped_release release;
            g.integrate(pts, T);
          },
          py::arg("points"), py::arg("T_map_sensor"), "Adds one scan: (N, 2) points [m] in the sensor frame.")
      .def(
          "raster",
          [](const FreeSpaceGrid& g, int factor) {
            const FreeRaster r = g.raster(factor);
            py::dict d;
            d["free"] = r.free.empty() ? py::array_t<std::uint8_t>(std::vector<py::ssize_t>{0, 0}) : py_detail::mat_to_array(r.free);
            d["occupied"] = r.occupied.empty() ? py::array_t<std::uint8_t>(std::vector<py::ssize_t>{0, 0})
                                               : py_detail::mat_to_array(r.occupied);
            d["origin"] = r.origin_m;
            d["cell_m"] = r.cell_m;
            return d;
          },
          py::arg("factor") = 1,
          "{'free', 'occupied': (H, W) uint8 (255 = yes; row = y, column = x), 'origin': the map position of\n"
          "cell (0, 0)'s corner [m], 'cell_m'}; pooled over factor x factor cells (free: half of them, occupied: any).")
      .def_property_readonly("free_area_m2", &FreeSpaceGrid::free_area_m2)
      .def_property_readonly("tiles", &FreeSpaceGrid::tiles)
      .def_property_readonly("memory_bytes", &FreeSpaceGrid::memory_bytes)
      .def_property_readonly("refused_tiles", &FreeSpaceGrid::refused_tiles)
      .def_property_readonly("refused_frames", &FreeSpaceGrid::refused_frames)
      .def("reset", &FreeSpaceGrid::reset);
  m.def(
      "segment_rooms",
      [](const StructuralMap& map, const FreeSpaceGrid& free, const RoomSegmentationConfig& cfg, py::handle visited) {
        std::vector<Vec2d> vis;
        if (!visited.is_none()) {
          const auto a = py_detail::float_matrix<double>(visited, "visited", 2, 2);
          const auto pts = py_detail::as_points<double, 2>(a);
          vis.assign(pts.begin(), pts.end());
        }
        RoomSegmentation r;
        {
          py::gil_scoped_release release;
          FreeSpaceRoomSegmenter seg(cfg);
          r = seg.run(map, free, vis);  // its walls and its short walls
        }
        py::dict d;
        d["rooms"] = r.rooms;
        d["doors"] = r.doors;
        py::list gaps;
        for (const WallGap& g : r.gaps)
          gaps.append(py::dict(py::arg("p1") = g.segment.p1, py::arg("p2") = g.segment.p2, py::arg("wall_a") = g.wall_a,
                               py::arg("wall_b") = g.wall_b, py::arg("door") = g.door));
        d["gaps"] = gaps;
        py::array_t<std::int32_t> lab(std::vector<py::ssize_t>{r.labels.rows, r.labels.cols});
        if (!r.labels.empty()) std::memcpy(lab.mutable_data(), r.labels.data, std::size_t(r.labels.total()) * sizeof(std::int32_t));
        d["labels"] = lab;
        d["origin"] = r.origin_m;
        d["cell_m"] = r.cell_m;
        return d;
      },
      py::arg("map"), py::arg("free_space"), py::arg("config") = RoomSegmentationConfig{}, py::arg("visited") = py::none(),
      "Rooms and doors from a map's walls (and its short walls) and a FreeSpaceGrid (postprocess/room_segmentation.hpp), ids 1..k,\n"
      "with what a notebook needs to look inside: 'rooms', 'doors', 'gaps' (every closed gap: p1, p2, wall_a,\n"
      "wall_b (0 = a narrowing of the free space), door) and 'labels' ((H, W) int32 room id per cell; row = y),\n"
      "'origin', 'cell_m'. visited: (N, 2) places the sensor has been; when given, only regions holding one count.");
  py::class_<Door>(m, "Door", "A doorway joining two rooms: an edge of the room graph.")
      .def_readonly("id", &Door::id)
      .def_property_readonly("p1", [](const Door& d) { return d.segment.p1; }, "jamb [m]")
      .def_property_readonly("p2", [](const Door& d) { return d.segment.p2; }, "jamb [m]")
      .def_property_readonly("midpoint", [](const Door& d) { return Vec2d(d.segment.midpoint()); }, "[m]")
      .def_readonly("width_m", &Door::width_m)
      .def_property_readonly("rooms", [](const Door& d) { return py::make_tuple(d.rooms[0], d.rooms[1]); },
                             "(a, b): the two room ids, a < b")
      .def("__repr__", [](const Door& d) {
        return "Door(id=" + std::to_string(d.id) + ", width_m=" + std::to_string(d.width_m) + ", rooms=(" +
               std::to_string(d.rooms[0]) + ", " + std::to_string(d.rooms[1]) + "))";
      });
  py::class_<WallRelation>(m, "WallRelation", "An edge of the relation graph.")
      .def_readonly("wall_a", &WallRelation::wall_a)
      .def_readonly("wall_b", &WallRelation::wall_b)
      .def_readonly("kind", &WallRelation::kind)
      .def_readonly("angle_rad", &WallRelation::angle_rad)
      .def_readonly("distance_m", &WallRelation::distance_m)
      .def_readonly("point_m", &WallRelation::point_m);
  py::class_<ColumnRelation>(m, "ColumnRelation", "A column and its nearest wall.")
      .def_readonly("column", &ColumnRelation::column)
      .def_readonly("wall", &ColumnRelation::wall)
      .def_readonly("distance_m", &ColumnRelation::distance_m);

  py::class_<StructuralMap>(m, "StructuralMap",
                            "The structural map (map frame). Lists hold copies; arrays are new float64 copies.")
      .def(py::init<>())
      .def_readonly("frame", &StructuralMap::frame)
      .def_readonly("frame_index", &StructuralMap::frame_index)
      .def_readonly("walls", &StructuralMap::walls, "list of MapWall (sorted by id)")
      .def_readonly("short_walls", &StructuralMap::short_walls,
                    "list of MapWall: confirmed, too short to be shown (door jambs, stubs); the room stage uses them")
      .def_readonly("columns", &StructuralMap::columns, "list of MapColumn")
      .def_readonly("rooms", &StructuralMap::rooms, "list of Room")
      .def_readonly("doors", &StructuralMap::doors, "list of Door (the room graph's edges)")
      .def_readonly("rooms_method", &StructuralMap::rooms_method,
                    "how the rooms were made: 'free_space', 'wall_graph' or '' (none)")
      .def_readonly("relations", &StructuralMap::relations, "list of WallRelation")
      .def_readonly("column_relations", &StructuralMap::column_relations, "list of ColumnRelation")
      .def_readonly("reflection_ids", &StructuralMap::reflection_ids,
                    "ids of walls withheld as mirror images behind glass (GlobalMapConfig.reflections)")
      .def_readonly("clutter_ids", &StructuralMap::clutter_ids,
                    "ids of walls withheld as low clutter by their height evidence (GlobalMapConfig.clutter)")
      .def_readonly("unsupported_ids", &StructuralMap::unsupported_ids,
                    "ids of walls withheld: no return beside them (PostProcessConfig.support)")
      .def_readonly("on_wall_column_ids", &StructuralMap::on_wall_column_ids,
                    "ids of columns withheld: a piece of a mapped wall (PostProcessConfig.columns)")
      .def_readonly("seen_through_ids", &StructuralMap::seen_through_ids,
                    "ids of columns withheld: the sensor saw free space in their core (PostProcessConfig.columns)")
      .def_readonly("dominant_angle_rad", &StructuralMap::dominant_angle_rad, "Manhattan axis in [0, pi/2), NaN = none")
      .def("wall_array", &wall_array, "(N, 9) float64: id x1 y1 x2 y2 rho alpha hits misses")
      .def("column_array", &column_array, "(M, 4) float64: id cx cy r")
      .def_property_readonly("wall_segments",
                             [](const StructuralMap& s) {
                               std::vector<Eigen::Matrix<double, 4, 1>> v;
                               for (const auto& w : s.walls) v.emplace_back(w.segment.p1.x(), w.segment.p1.y(), w.segment.p2.x(), w.segment.p2.y());
                               return py_detail::to_array<double, 4>(v);
                             },
                             "(N, 4) float64 x1 y1 x2 y2 [m]")
      .def_property_readonly("wall_ids",
                             [](const StructuralMap& s) {
                               py::array_t<std::int32_t> a(py::ssize_t(s.walls.size()));
                               for (std::size_t i = 0; i < s.walls.size(); ++i) a.mutable_at(py::ssize_t(i)) = s.walls[i].id;
                               return a;
                             },
                             "(N,) int32")
      .def("find_wall", [](const StructuralMap& s, int id) -> py::object {
             const MapWall* w = s.find_wall(id);
             return w ? py::cast(*w) : py::none();
           }, py::arg("id"), "The wall with this id (a copy), or None.")
      .def("to_json", [](const StructuralMap& s, int indent) { return map_to_json_string(s, indent); },
           py::arg("indent") = 1, "map.json text (CONTRACTS.md schema + extra fields).")
      .def_static("from_json", &map_from_json_string, py::arg("text"), "Parse map.json text (RuntimeError when invalid).")
      .def_static("load", &read_map_json, py::arg("path"), "Read a map.json file.")
      .def("save_json", &write_map_json, py::arg("path"), "Write map.json.")
      .def("save_svg", &save_map_svg, py::arg("path"), py::arg("margin_m") = 1.0, "Write map.svg.")
      .def("save_png", &save_map_png, py::arg("path"), py::arg("resolution_m_per_px") = 0.05, py::arg("margin_m") = 1.0,
           "Write map.png (cv::imwrite).")
      .def("render", [](const StructuralMap& s, double res, double margin) { return bgr_to_array(render_map_image(s, res, margin)); },
           py::arg("resolution_m_per_px") = 0.05, py::arg("margin_m") = 1.0, "(H, W, 3) uint8 BGR picture (copy).")
      .def("__len__", [](const StructuralMap& s) { return s.walls.size() + s.columns.size(); })
      .def("__repr__", [](const StructuralMap& s) {
        return "StructuralMap(walls=" + std::to_string(s.walls.size()) + ", columns=" + std::to_string(s.columns.size()) +
               ", rooms=" + std::to_string(s.rooms.size()) + ", doors=" + std::to_string(s.doors.size()) + ")";
      });

  py::class_<GlobalMapper>(m, "GlobalMapper",
                           "Global fusion: a persistent map with stable ids. update() takes one frame's local "
                           "walls/columns in the sensor frame and the pose T_map_sensor.")
      .def(py::init<const GlobalMapConfig&>(), py::arg("config") = GlobalMapConfig{})
      .def_property_readonly("config", [](const GlobalMapper& g) { return g.config(); },
                             "A copy of the config (the mapper's own cannot be changed after construction).")
      .def(
          "update",
          [](GlobalMapper& g, py::object local, py::object pose, py::object frame_index, py::object columns) {
            const SE2d T = pose_from(pose);
            LocalFusionResult owned;
            const LocalFusionResult* lr = nullptr;
            if (py::isinstance<py::array>(local) || py::isinstance<py::list>(local) || local.is_none()) {
              walls_from_array(local, owned);  // one float64 copy
              columns_from_array(columns, owned);
              lr = &owned;
            } else {
              if (!columns.is_none()) throw py::type_error("columns: pass columns inside the LocalFusionResult");
              try {
                lr = &local.cast<const LocalFusionResult&>();  // no copy
              } catch (const py::cast_error&) {
                throw py::type_error("local: expected a LocalFusionResult or an (N, 4) array of walls x1 y1 x2 y2, got " +
                                     std::string(py::str(py::type::handle_of(local))));
              }
            }
            const bool next = frame_index.is_none();
            const int k = next ? 0 : frame_index.cast<int>();
            py::gil_scoped_release nogil;
            return next ? g.run(*lr, T) : g.run(*lr, T, k);
          },
          py::arg("local"), py::arg("pose") = py::none(), py::arg("frame_index") = py::none(),
          py::arg("columns") = py::none(),
          "local: a LocalFusionResult, or (N, 4) walls x1 y1 x2 y2 [m] (sensor frame; copied once) with optional "
          "columns (M, 3) cx cy r. pose: None (static sensor), SE2, (x, y, yaw), a 3x3 SE(2) or a 4x4 / 3x4 SE(3) "
          "matrix (reduced to x, y, yaw; level the cloud with its roll and pitch first). frame_index: None = next. "
          "Returns GlobalUpdateStats.")
      .def(
          "tracked_map",
          [](const GlobalMapper& g, py::object cand) {
            return cand.is_none() ? g.tracked_map() : g.tracked_map(cand.cast<bool>());
          },
          py::arg("include_candidates") = py::none(),
          "StructuralMap of the tracked state (a copy): no output stage has run (see PostProcessor).")
      .def_property_readonly(
          "observers",
          [](const GlobalMapper& g) {
            const auto& o = g.observers();
            py::array_t<double> out({py::ssize_t(o.size()), py::ssize_t(2)});
            for (std::size_t i = 0; i < o.size(); ++i) {
              out.mutable_at(py::ssize_t(i), 0) = o[i].x();
              out.mutable_at(py::ssize_t(i), 1) = o[i].y();
            }
            return out;
          },
          "(K, 2) float64 copy of the places the sensor has been (one per observer cell) [m].")
      .def("wall_array", [](const GlobalMapper& g, bool cand) { return wall_array(g.tracked_map(cand)); },
           py::arg("include_candidates") = false, "(N, 9) float64 id x1 y1 x2 y2 rho alpha hits misses of the state.")
      .def("column_array", [](const GlobalMapper& g, bool cand) { return column_array(g.tracked_map(cand)); },
           py::arg("include_candidates") = false, "(M, 4) float64 id cx cy r of the state.")
      .def_property_readonly("wall_count", &GlobalMapper::wall_count, "live walls in the state (all statuses)")
      .def_property_readonly("column_count", &GlobalMapper::column_count)
      .def_property_readonly("last_wall_id", &GlobalMapper::last_wall_id, "largest wall id handed out")
      .def_property_readonly("last_column_id", &GlobalMapper::last_column_id)
      .def(
          "insert_wall",
          [](GlobalMapper& g, const Vec2d& p1, const Vec2d& p2, int hits, int frame) {
            return g.insert_wall(PolarSegmentd::from_segment(Segment2d(p1, p2)), hits, frame);
          },
          py::arg("p1"), py::arg("p2"), py::arg("hits") = 1, py::arg("frame_index") = 0,
          "Insert a wall in the map frame directly; returns its id.")
      .def("reset", &GlobalMapper::reset, "Forget the map (ids restart at 1).");

  py::class_<PostProcessor>(m, "PostProcessor",
                            "The output stages over a tracked map: reflections, clutter, columns, hidden stretches, support trims, "
                            "Manhattan, rooms. Keeps room ids stable from one run to the next.")
      .def(py::init<const PostProcessConfig&>(), py::arg("config") = PostProcessConfig{})
      .def_property_readonly("config", [](const PostProcessor& p) { return p.config(); }, "A copy of the config.")
      .def(
          "run",
          [](PostProcessor& p, const StructuralMap& tracked, const GlobalMapper* mapper) {
            const MapEvidence ev = mapper ? mapper->evidence() : MapEvidence{};
            py::gil_scoped_release nogil;
            return p.run(tracked, ev);
          },
          py::arg("tracked"), py::arg("mapper") = nullptr,
          "The output map from `tracked` (GlobalMapper.tracked_map(); copied once). With `mapper`, its observer "
          "places and visibility range feed the hidden-stretch trimmer (without, that stage keeps every stretch).")
      .def("reset", &PostProcessor::reset, "Forget the room ids handed out (they restart at 1).");

  py::class_<WallMatchScore>(m, "WallMatchScore", "Parts of a wall matching score.")
      .def_readonly("perpendicular_m", &WallMatchScore::perpendicular_m)
      .def_readonly("angle_rad", &WallMatchScore::angle_rad)
      .def_readonly("overlap_ratio", &WallMatchScore::overlap_ratio)
      .def_readonly("cost", &WallMatchScore::cost, "in [0, 1]; inf when gated")
      .def_property_readonly("gated", &WallMatchScore::gated);
  m.def("wall_match_score",
        static_cast<WallMatchScore (*)(const PolarSegmentd&, const PolarSegmentd&, const AssociationConfig&)>(
            &wall_match_score),
        py::arg("measured"), py::arg("map_wall"),
        py::arg("config") = AssociationConfig{}, "Gated score of a measured PolarSegment against a map wall.");
  m.def(
      "assign",
      [](py::handle cost, double no_match_cost, AssociationPolicy policy) {
        auto a = py_detail::float_matrix<double>(cost, "cost", 0, 1 << 20);
        CostMatrix C;
        C.reset(int(a.shape(0)), int(a.shape(1)));
        std::copy(a.data(), a.data() + C.data.size(), C.data.begin());
        for (double v : C.data) BEVSTRUCT_CHECK(!std::isnan(v), "cost: NaN entry (use inf for a gated pair)");
        check_positive(no_match_cost, "no_match_cost");
        Assigner as;
        const Assignment& r = as.assign(policy, C, no_match_cost);
        return py::make_tuple(r.row_to_col, r.total_cost);
      },
      py::arg("cost"), py::arg("no_match_cost") = 1.0, py::arg("policy") = AssociationPolicy::kHungarian,
      "Assign rows to columns of a (R, C) cost matrix (inf = gated; copied once). Returns (row_to_col with -1 = "
      "no match, total cost = sum matched + no_match_cost * unmatched rows).");

  py::class_<LevelledPose<double>>(m, "LevelledPose", "An SE(3) pose split into tilt and SE(2).")
      .def_readonly("R_level", &LevelledPose<double>::R_level, "(3, 3) p_level = R_level @ p_sensor")
      .def_readonly("T_map_level", &LevelledPose<double>::T_map_level, "SE2 of the levelled sensor frame")
      .def_readonly("z_m", &LevelledPose<double>::z_m)
      .def_readonly("roll_rad", &LevelledPose<double>::roll_rad)
      .def_readonly("pitch_rad", &LevelledPose<double>::pitch_rad);
  m.def(
      "level_pose",
      [](const Eigen::Matrix4d& M) { return level_pose<double>(M); }, py::arg("T_map_sensor"),
      "Split a 4x4 T_map_sensor into R_level (roll, pitch) and SE(2) (x, y, yaw).");
  m.def(
      "level_points",
      [](py::handle pts, const Eigen::Matrix3d& R) {
        auto a = py_detail::float_matrix<double>(pts, "points", 3, 3);
        std::vector<Vec3d> out;
        level_points<double>(py_detail::as_points<double, 3>(a), R, out);
        return py_detail::to_array<double, 3>(out);
      },
      py::arg("points"), py::arg("R_level"), "(N, 3) points -> R_level @ p (float64 copy in, new array out).");

#define BS_RW(Cls, field, doc) .def_readwrite(#field, &Cls::field, doc)
  py::class_<WallRefineConfig>(m, "WallRefineConfig",
                               "Refinement of map walls against accumulated points (see offline/wall_refine.hpp).")
      .def(py::init<>())
      BS_RW(WallRefineConfig, fit_band_m, "points this close to a wall's line are gathered [m]")
      BS_RW(WallRefineConfig, extend_m, "... up to this far past its ends [m]")
      BS_RW(WallRefineConfig, min_points, "fewer gathered points: the wall is kept as it is")
      BS_RW(WallRefineConfig, max_shift_m, "a refit moving an end further is rejected [m]")
      BS_RW(WallRefineConfig, support_band_m, "a point this close to the line supports its bin [m]")
      BS_RW(WallRefineConfig, bin_m, "support bin along the wall [m]")
      BS_RW(WallRefineConfig, max_gap_m, "unsupported stretches up to this long are bridged [m]")
      BS_RW(WallRefineConfig, min_length_m, "shorter pieces are dropped [m]")
      BS_RW(WallRefineConfig, cell_m, "cell of the point index [m]")
      BS_RW(WallRefineConfig, min_scans, "distinct scans a support bin needs (needs scan_ids; 1 = any point)")
      .def("validate", &WallRefineConfig::validate, "Raise ValueError naming the first bad field.");
#undef BS_RW
  m.def(
      "refine_walls",
      [](py::handle walls, py::handle points, const WallRefineConfig& cfg, py::handle scan_ids) {
        const auto W = py_detail::float_matrix<double>(walls, "walls", 4, 4);
        const auto P = py_detail::float_matrix<double>(points, "points", 2, 2);
        std::vector<int> ids;
        if (!scan_ids.is_none()) {
          py::array a = py::array::ensure(scan_ids);
          if (!a || (a.dtype().kind() != 'i' && a.dtype().kind() != 'u'))
            throw py::type_error("scan_ids: expected an integer array");
          if (a.ndim() != 1 || a.shape(0) != P.shape(0))
            throw py::value_error("scan_ids: expected shape (" + std::to_string(P.shape(0)) + ",) like points");
          const auto I = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
          ids.reserve(std::size_t(I.shape(0)));
          for (py::ssize_t i = 0; i < I.shape(0); ++i) {
            const std::int64_t v = I.data()[i];
            if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
              throw py::value_error("scan_ids: entry " + std::to_string(i) + " does not fit in int32");
            ids.push_back(int(v));
          }
        }
        std::vector<Segment2d> segs;
        segs.reserve(std::size_t(W.shape(0)));
        const double* d = W.data();
        for (py::ssize_t i = 0; i < W.shape(0); ++i) segs.emplace_back(d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]);
        std::vector<RefinedWall> out;
        {
          py::gil_scoped_release nogil;
          WallRefiner r(cfg);
          r.set_points(py_detail::as_points<double, 2>(P), ids);
          out = r.run(segs);
        }
        py::array_t<double> a({static_cast<py::ssize_t>(out.size()), py::ssize_t(7)});
        double* o = a.mutable_data();
        for (std::size_t i = 0; i < out.size(); ++i) {
          const auto& r = out[i];
          const double row[7] = {r.segment.p1.x(), r.segment.p1.y(), r.segment.p2.x(), r.segment.p2.y(),
                                 double(r.source), double(r.points), r.refit ? 1.0 : 0.0};
          std::copy(row, row + 7, o + 7 * i);
        }
        return a;
      },
      py::arg("walls"), py::arg("points"), py::arg("config") = WallRefineConfig{}, py::arg("scan_ids") = py::none(),
      "Refine (N, 4) walls x1 y1 x2 y2 against (M, 2) points (map frame; scan_ids: (M,) int, the scan of each "
      "point, needed for config.min_scans > 1): orthogonal refit, then the extent "
      "trimmed and split to the supported stretches. Returns (K, 7) float64 rows x1 y1 x2 y2 source points refit "
      "(source = input row; points = points gathered for it, 0 = kept as it was; refit 1/0).");
}
