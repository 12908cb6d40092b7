#pragma once
/// @file Global fusion: integrates each frame's local walls and columns into
/// one persistent map in which the same real wall keeps the same id.
///
/// Per frame (`GlobalMapper::run`):
///  1. transform the local walls into the map frame, `transform(T_map_sensor, line)`,
///     re-polarised so that ρ ≥ 0; columns by p_map = T_map_sensor · p_sensor;
///  2. associate them with the map (association.hpp; candidates come from a
///     uniform grid index, so the cost is O(n · k) with k the walls near each
///     measurement, not O(n · m));
///  3. update matched walls (Kalman filter on the line, extent kept so a partly
///     seen wall does not shrink) and columns (iterative averaging); unmatched
///     measurements become candidates;
///  4. count a miss for every element that should have been seen but was not:
///     within range and field of view and not occluded by another map wall or
///     column (visibility.hpp: rays from the sensor, an angular depth buffer);
///  5. reject elements that drift (pedestrians: an observation farther than
///     max_drift_m from the first one where the two overlap, or a fused line
///     that has left the first observation's midpoint, for walls; farther
///     from the first centre, for columns), confirm candidates after N hits, prune candidates with too many misses and confirmed elements that
///     are contradicted for long, and merge duplicate collinear walls (pieces
///     of one wall seen apart): the id confirmed first survives, so a wall's
///     id never changes once users have seen it; ids are never reused.
///
/// Measurement noise of a wall. The detector's errors are modelled in the
/// segment's own frame: δr (perpendicular shift at the midpoint), δα (rotation
/// about the midpoint) and δe₁, δe₂ (slides of the endpoints along the line),
/// D = diag(σr², σα², σe², σe²). To first order they move the polar parameters by
///   δρ = δr + d_mid δα,   δα,   δd_i = δe_i − ρ δα          (any frame, any sign of ρ)
/// so R₄ = J D Jᵀ with J = [[1, d_mid, 0, 0], [0, 1, 0, 0], [0, −ρ, 1, 0], [0, −ρ, 0, 1]],
/// and the (ρ, α) filter uses R₂, its top-left block. The initial covariance is
/// the same R of the first observation.
///
/// Wall filters (GlobalMapConfig::wall_filter):
///  - kLine2: KalmanFilter<2,2> on (ρ, α) with the innovation (ρ_z − ρ, wrap(α_z − α))
///    of the measurement re-expressed with its normal within π/2 of the state's
///    (polar_align). The old endpoints are re-projected on the updated line;
///    each end then moves by a 1-D filter when the measured end is within the
///    extent gate, jumps out when the measurement extends it (to the
///    extent_support_hits-th farthest of the measured ends past the gate; the
///    farther ones wait as pending ends), and is left alone when the
///    measurement ends inside it (a partial view never shrinks the wall).
///  - kJoint4 (the method's): KalmanFilter<4,4> on (ρ, α, d1, d2) with R₄; the
///    same three extent cases enter as "observed", "reset" or "unobserved" (R
///    inflated) ends.

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <span>
#include <unordered_set>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/fusion/local_types.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/collinear.hpp"
#include "bevstruct/geometry/grid_key.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/association.hpp"
#include "bevstruct/map/detail/segment_grid.hpp"
#include "bevstruct/map/evidence.hpp"
#include "bevstruct/estimation/kalman.hpp"
#include "bevstruct/map/structural_map.hpp"
#include "bevstruct/map/visibility.hpp"

namespace bevstruct {

/// Which state the wall filter estimates.
enum class WallFilterModel {
  kLine2 = 0,   ///< (ρ, α) Kalman filter + per-end extent filters
  kJoint4 = 1,  ///< joint (ρ, α, d1, d2) Kalman filter (the method's)
};
/// "line2" / "joint4".
inline const char* to_string(WallFilterModel m) { return m == WallFilterModel::kLine2 ? "line2" : "joint4"; }



/// Measured ends a wall keeps, per end, while they wait for the support that
/// moves the end out (GlobalMapConfig::extent_support_hits).
inline constexpr int kMaxPendingEnds = 3;

/// Parameters of global fusion.
struct GlobalMapConfig {
  AssociationConfig association{};  ///< gates and policy of wall/column association
  VisibilityConfig visibility{};    ///< sensor range, field of view and occlusion test for misses

  // --- life cycle
  int confirm_hits = 5;                      ///< N: hits that confirm a candidate
  int candidate_max_misses = 3;              ///< a candidate with this many misses is pruned
  int candidate_max_idle_frames = 200;       ///< a candidate unseen for this many frames is pruned
  int confirmed_max_consecutive_misses = 50; ///< a confirmed element missed min(this, max(hits, candidate_max_misses)) frames in a row is removed
  double max_drift_m = 0.25;                 ///< an element observed this far from its first observation is dynamic and removed [m]
  double min_wall_length_m = 0.20;           ///< shorter local walls are ignored [m]
  double min_confirm_length_m = 0.80;        ///< a wall must be at least this long to be confirmed [m]
  /// A candidate with confirm_hits hits that is at least this long but
  /// shorter than min_confirm_length_m is kept as a *short wall* (a door
  /// jamb, a stub): confirmed for the life cycle, left out of the output
  /// walls until it reaches min_confirm_length_m, and handed to the room
  /// stage (StructuralMap::short_walls), which closes doorways at its ends.
  /// ≥ min_confirm_length_m turns short walls off [m].
  double min_short_length_m = 0.30;
  double min_visible_length_m = 0.80;        ///< a wall is missed only when at least this much of it is visible [m]
  int min_visible_column_rays = 2;           ///< a column is missed only when this many rays reach it

  // --- wall estimation
  WallFilterModel wall_filter = WallFilterModel::kLine2;  ///< filter model (kLine2 measured better; BENCHMARKS.md)
  double sigma_rho_m = 0.03;                 ///< σr: perpendicular error of a detected wall at its midpoint [m]
  double sigma_alpha_rad = deg2rad(1.0);     ///< σα: angular error of a detected wall [rad]
  double sigma_extent_m = 0.10;              ///< σe: error of a detected endpoint along the wall [m]
  double extent_gate_m = 0.30;               ///< a measured end within this of the estimate refines it [m]
  /// An end moves out, past the extent gate, only where this many
  /// measurements reach: the end goes to the extent_support_hits-th farthest
  /// of the measured ends beyond it (the others wait, up to three of them, as
  /// pending ends). 1: one measurement moves it. In [1, 4].
  int extent_support_hits = 1;
  double process_noise_rho_m = 0.002;        ///< per-update random walk of the line at its midpoint [m]
  double process_noise_alpha_rad = 2e-4;     ///< per-update random walk of the line angle [rad]
  double process_noise_extent_m = 0.005;     ///< per-update random walk of the endpoints [m]
  bool use_local_covariance = false;         ///< use LocalWall::cov (sensor (ρ, α)) instead of σr, σα

  // --- columns
  double column_min_radius_m = 0.02;         ///< smaller local columns are ignored [m]
  double column_max_radius_m = 3.0;          ///< larger local columns are ignored [m]
  int column_max_average_count = 200;        ///< the running mean weighs a new observation at least 1/this
  double sigma_column_m = 0.05;              ///< initial standard deviation of a column centre [m]

  // --- maintenance and indexing
  bool merge_duplicates = true;              ///< merge collinear overlapping walls of the state (older id kept)
  double merge_angle_rad = deg2rad(3.0);     ///< duplicate test: angle [rad]
  double merge_distance_m = 0.15;            ///< duplicate test: endpoint → other line [m]
  double merge_max_gap_m = 0.20;             ///< duplicate test: largest gap along the line [m] (a door is wider)
  bool absorb_duplicates = true;             ///< an unmatched measurement gated with an already matched wall only extends it
  double index_cell_m = 2.0;                 ///< cell of the spatial index [m]
  bool use_spatial_index = true;             ///< false = compare every measurement with every wall (baseline)
  bool use_angular_buffer = true;            ///< false = cast every visibility ray against every element (baseline)

  // --- evidence for the output stages (map/evidence.hpp)
  double observer_cell_m = 0.50;             ///< one sensor place is kept per cell of this size [m], > 0
  std::size_t max_observers = 1u << 16;      ///< places kept at most (later places are not added), ≥ 1

  // --- output
  bool include_candidates = false;           ///< tracked_map() also lists candidates

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    association.validate();
    visibility.validate();
    check_positive(observer_cell_m, "GlobalMapConfig.observer_cell_m");
    BEVSTRUCT_CHECK(max_observers >= 1, "GlobalMapConfig.max_observers must be >= 1");
    BEVSTRUCT_CHECK(confirm_hits >= 1, "GlobalMapConfig.confirm_hits must be >= 1, got " << confirm_hits);
    BEVSTRUCT_CHECK(candidate_max_misses >= 1, "GlobalMapConfig.candidate_max_misses must be >= 1, got " << candidate_max_misses);
    BEVSTRUCT_CHECK(candidate_max_idle_frames >= 1,
                    "GlobalMapConfig.candidate_max_idle_frames must be >= 1, got " << candidate_max_idle_frames);
    BEVSTRUCT_CHECK(confirmed_max_consecutive_misses >= 1,
                    "GlobalMapConfig.confirmed_max_consecutive_misses must be >= 1, got " << confirmed_max_consecutive_misses);
    check_positive(max_drift_m, "GlobalMapConfig.max_drift_m");
    check_non_negative(min_wall_length_m, "GlobalMapConfig.min_wall_length_m");
    check_non_negative(min_confirm_length_m, "GlobalMapConfig.min_confirm_length_m");
    check_non_negative(min_short_length_m, "GlobalMapConfig.min_short_length_m");
    check_non_negative(min_visible_length_m, "GlobalMapConfig.min_visible_length_m");
    BEVSTRUCT_CHECK(min_visible_column_rays >= 1,
                    "GlobalMapConfig.min_visible_column_rays must be >= 1, got " << min_visible_column_rays);
    check_positive(sigma_rho_m, "GlobalMapConfig.sigma_rho_m");
    check_positive(sigma_alpha_rad, "GlobalMapConfig.sigma_alpha_rad");
    check_positive(sigma_extent_m, "GlobalMapConfig.sigma_extent_m");
    check_positive(extent_gate_m, "GlobalMapConfig.extent_gate_m");
    BEVSTRUCT_CHECK(extent_support_hits >= 1 && extent_support_hits <= kMaxPendingEnds + 1,
                    "GlobalMapConfig.extent_support_hits must be in [1, " << kMaxPendingEnds + 1 << "], got "
                                                                         << extent_support_hits);
    check_non_negative(process_noise_rho_m, "GlobalMapConfig.process_noise_rho_m");
    check_non_negative(process_noise_alpha_rad, "GlobalMapConfig.process_noise_alpha_rad");
    check_non_negative(process_noise_extent_m, "GlobalMapConfig.process_noise_extent_m");
    check_non_negative(column_min_radius_m, "GlobalMapConfig.column_min_radius_m");
    check_positive(column_max_radius_m, "GlobalMapConfig.column_max_radius_m");
    BEVSTRUCT_CHECK(column_min_radius_m < column_max_radius_m,
                    "GlobalMapConfig: column_min_radius_m must be < column_max_radius_m");
    BEVSTRUCT_CHECK(column_max_average_count >= 1,
                    "GlobalMapConfig.column_max_average_count must be >= 1, got " << column_max_average_count);
    check_positive(sigma_column_m, "GlobalMapConfig.sigma_column_m");
    BEVSTRUCT_CHECK(std::isfinite(merge_angle_rad) && merge_angle_rad >= 0 && merge_angle_rad < kPi<double> / 4,
                    "GlobalMapConfig.merge_angle_rad must be in [0, pi/4), got " << merge_angle_rad);
    check_non_negative(merge_distance_m, "GlobalMapConfig.merge_distance_m");
    check_non_negative(merge_max_gap_m, "GlobalMapConfig.merge_max_gap_m");
    check_positive(index_cell_m, "GlobalMapConfig.index_cell_m");
  }
};

/// What one update did.
struct GlobalUpdateStats {
  int frame_index = -1;
  int walls_in = 0;            ///< local walls used (after the length filter)
  int walls_matched = 0;       ///< matched to a map wall
  int walls_absorbed = 0;      ///< extended an already matched wall
  int walls_created = 0;       ///< new candidates
  int walls_missed = 0;        ///< misses counted this frame
  int walls_confirmed = 0;     ///< candidates confirmed this frame
  int walls_removed = 0;       ///< pruned, dynamic or merged away this frame
  int walls_merged = 0;        ///< duplicates merged this frame
  int columns_in = 0, columns_matched = 0, columns_created = 0, columns_missed = 0, columns_removed = 0;
  int association_pairs = 0;   ///< score evaluations done (index effect)
  int map_walls = 0;           ///< walls in the state (all statuses) after the update
  int map_columns = 0;         ///< columns in the state after the update
};

/// The global fusion stage: tracking only. Its output is the tracked map and
/// its evidence; the output stages (postprocess/) make the map a user sees.
/// Not thread-safe: one mapper per thread.
class GlobalMapper {
 public:
  GlobalMapper() { reset(); }
  /// Validates and keeps the config.
  explicit GlobalMapper(const GlobalMapConfig& cfg) : cfg_(cfg) {
    cfg_.validate();
    reset();
  }
  const GlobalMapConfig& config() const { return cfg_; }

  /// Forgets the map (ids restart at 1).
  void reset() {
    walls_.clear();
    free_walls_.clear();
    columns_.clear();
    free_columns_.clear();
    next_wall_id_ = 1;
    next_column_id_ = 1;
    frame_counter_ = 0;
    last_frame_ = -1;
    grid_.reset(cfg_.index_cell_m);
    depth_.configure(cfg_.visibility);
    observers_.clear();
    observer_cells_.clear();
    merges_.clear();
    removed_.clear();
  }

  /// Integrates one frame. `local` is in the sensor frame, `T_map_sensor` maps
  /// it into the map, `frame_index` is recorded as first/last frame (must not
  /// decrease). Throws bevstruct::Error on non-finite input.
  GlobalUpdateStats run(const LocalFusionResult& local, const SE2d& T_map_sensor, int frame_index) {
    // Map coordinates must stay where the cell indices of the spatial grids
    // fit in int (2 m cells: ±4e9 m); a pose at ~1e23 m was UB there (found
    // by tests/fuzz/fuzz_pipeline). 1e9 m is far beyond any real map.
    BEVSTRUCT_CHECK(std::abs(T_map_sensor.x_m) <= 1e9 && std::abs(T_map_sensor.y_m) <= 1e9,
                    "GlobalMapper.run: T_map_sensor translation (" << T_map_sensor.x_m << ", " << T_map_sensor.y_m
                                                                  << ") is beyond 1e9 m");
    BEVSTRUCT_CHECK(frame_index >= last_frame_, "GlobalMapper.run: frame_index " << frame_index
                                                   << " is before the previous frame " << last_frame_);
    last_frame_ = frame_index;
    frame_counter_ = frame_index + 1;
    GlobalUpdateStats st;
    st.frame_index = frame_index;
    merges_.clear();
    removed_.clear();
    sensor_xy_ = Vec2d(T_map_sensor.x_m, T_map_sensor.y_m);
    if (observers_.size() < cfg_.max_observers) {  // the places the sensor has been
      const double inv = 1.0 / cfg_.observer_cell_m;
      if (observer_cells_.insert(grid_cell_key(sensor_xy_.x(), sensor_xy_.y(), inv)).second)
        observers_.push_back(sensor_xy_);
    }
    prepare_walls(local, T_map_sensor, st);
    associate_walls(st);
    prepare_columns(local, T_map_sensor, st);
    associate_columns(st);
    count_misses(T_map_sensor, st);
    life_cycle(st);
    if (cfg_.merge_duplicates) merge_duplicates(st);
    for (const auto& w : walls_) st.map_walls += w.alive;
    for (const auto& c : columns_) st.map_columns += c.alive;
    return st;
  }
  /// Calls f(id, line) for every live wall (candidates too) within the
  /// visibility range of the sensor at T_map_sensor, in slot order. After
  /// run() for the same pose it visits the walls that run() listed for its
  /// miss count, less those merged away since; otherwise it tests every wall.
  template <class F>
  void for_each_wall_in_range(const SE2d& T_map_sensor, F&& f) const {
    const Vec2d s(T_map_sensor.x_m, T_map_sensor.y_m);
    if (last_frame_ >= 0 && s == sensor_xy_) {
      for (int k : near_walls_)
        if (walls_[k].alive) f(walls_[k].id, walls_[k].line);
      return;
    }
    for (const WallTrack& w : walls_)
      if (w.alive && point_segment_distance(s, w.line.to_segment()) <= cfg_.visibility.max_range_m) f(w.id, w.line);
  }
  /// The last run()'s duplicate merges, in order: (kept id, removed id).
  std::span<const std::pair<int, int>> last_merges() const { return merges_; }
  /// The walls the last run() removed for any reason other than a merge (ids).
  std::span<const int> last_removed() const { return removed_; }

  /// Integrates one frame with the next frame index (0, 1, 2, …).
  GlobalUpdateStats run(const LocalFusionResult& local, const SE2d& T_map_sensor) {
    return run(local, T_map_sensor, frame_counter_);
  }
  /// Static sensor: the map is the sensor frame.
  GlobalUpdateStats run(const LocalFusionResult& local) { return run(local, SE2d(), frame_counter_); }
  /// Alias of run().
  GlobalUpdateStats update(const LocalFusionResult& local, const SE2d& T_map_sensor, int frame_index) {
    return run(local, T_map_sensor, frame_index);
  }

  /// The tracked map: confirmed elements (and candidates when
  /// `include_candidates`), sorted by id, before the output stages
  /// (postprocess/postprocess.hpp): no filter, no Manhattan step, no rooms.
  StructuralMap tracked_map() const { return tracked_map(cfg_.include_candidates); }
  StructuralMap tracked_map(bool include_candidates) const {
    StructuralMap m;
    m.frame_index = last_frame_;
    m.walls.reserve(walls_.size());
    for (const auto& w : walls_) {
      if (!w.alive || (!include_candidates && w.status != ElementStatus::kConfirmed)) continue;
      MapWall o;
      o.id = w.id;
      o.status = w.status;
      two_faced(w, o.line, o.thickness_m);  // the line, moved to the middle of a two-faced wall
      o.segment = o.line.to_segment();
      o.cov4 = w.P;
      o.cov = w.P.topLeftCorner<2, 2>();
      o.hits = w.hits;
      o.misses = w.misses;
      o.first_frame = w.first_frame;
      o.last_frame = w.last_frame;
      if (w.observer_n > 0) {
        o.observer_m = w.observer_sum / double(w.observer_n);
        o.nearest_observer_m = w.nearest_observer;
      }
      // A short wall (confirmed, not yet shown) goes to the room stage, or with
      // the candidates when they are listed.
      const bool short_wall = w.status == ElementStatus::kConfirmed && !w.shown;
      if (short_wall && !include_candidates) {
        m.short_walls.push_back(std::move(o));
        continue;
      }
      if (short_wall) o.status = ElementStatus::kCandidate;
      m.walls.push_back(std::move(o));
    }
    std::sort(m.walls.begin(), m.walls.end(), [](const MapWall& a, const MapWall& b) { return a.id < b.id; });
    std::sort(m.short_walls.begin(), m.short_walls.end(), [](const MapWall& a, const MapWall& b) { return a.id < b.id; });
    for (const auto& c : columns_) {
      if (!c.alive || (!include_candidates && c.status != ElementStatus::kConfirmed)) continue;
      MapColumn o;
      o.id = c.id;
      o.status = c.status;
      o.center_m = c.center;
      o.radius_m = c.radius;
      o.center_cov = c.center_cov();
      o.radius_var = c.radius_var();
      o.hits = c.hits;
      o.misses = c.misses;
      o.first_frame = c.first_frame;
      o.last_frame = c.last_frame;
      m.columns.push_back(o);
    }
    std::sort(m.columns.begin(), m.columns.end(), [](const MapColumn& a, const MapColumn& b) { return a.id < b.id; });
    return m;
  }

  /// What the output stages read besides the tracked map: the places the
  /// sensor has been and the visibility range (no height memory: that is
  /// the height stage's). Points into this mapper: valid until its next run().
  MapEvidence evidence() const {
    MapEvidence ev;
    ev.observers = std::span<const Vec2d>(observers_);
    ev.visibility_range_m = cfg_.visibility.max_range_m;
    return ev;
  }
  /// The places the sensor has been, one per observer_cell_m cell (map frame) [m].
  const std::vector<Vec2d>& observers() const { return observers_; }

  /// Number of live walls in the state (all statuses).
  int wall_count() const {
    int n = 0;
    for (const auto& w : walls_) n += w.alive;
    return n;
  }
  /// Number of live columns in the state (all statuses).
  int column_count() const {
    int n = 0;
    for (const auto& c : columns_) n += c.alive;
    return n;
  }
  /// The largest id handed out so far (ids are 1..this, never reused).
  int last_wall_id() const { return next_wall_id_ - 1; }
  int last_column_id() const { return next_column_id_ - 1; }

  /// Inserts a confirmed wall directly (map building, tests, benchmarks); returns its id.
  int insert_wall(const PolarSegmentd& line_map, int hits, int frame_index) {
    BEVSTRUCT_CHECK(std::isfinite(line_map.rho) && std::isfinite(line_map.alpha) && std::isfinite(line_map.d1) &&
                        std::isfinite(line_map.d2),
                    "GlobalMapper.insert_wall: line must be finite");
    Meas z = measurement_from_map_line(line_map);
    const int s = new_wall(z, frame_index);
    walls_[s].hits = std::max(1, hits);
    walls_[s].status = walls_[s].hits >= cfg_.confirm_hits ? ElementStatus::kConfirmed : ElementStatus::kCandidate;
    walls_[s].shown = walls_[s].status == ElementStatus::kConfirmed;
    if (walls_[s].status == ElementStatus::kConfirmed) walls_[s].confirmed_frame = frame_index;
    return walls_[s].id;
  }

 private:
  // ---------------------------------------------------------------- state
  struct WallTrack {
    // The fields every frame reads for every near wall come first, in 64 bytes.
    PolarSegmentd line;  // canonical
    int id = 0;
    ElementStatus status = ElementStatus::kCandidate;
    bool alive = false;
    int hits = 0, misses = 0, consecutive_misses = 0, last_frame = -1;
    int seen_frame = -1;  // frame in which it was matched (or absorbed)
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();  // covariance of (ρ, α, d1, d2) in the canonical parametrisation
    int first_frame = -1;
    PolarSegmentd first_line;  // first observation: a static wall's observations stay on it
    double drift_m = 0;        // max overlap_drift / settled_drift over the observations [m]
    int confirmed_frame = -1;  // the frame it entered the output (was shown)
    bool shown = false;        // confirmed and long enough for the output walls (min_confirm_length_m)
    Vec2d observer_sum = Vec2d::Zero();  // summed sensor positions of the frames that created or matched it [m]
    int observer_n = 0;
    Vec2d nearest_observer = Vec2d::Zero();  // the sensor position of those closest to the wall [m]
    double nearest_observer_dist = std::numeric_limits<double>::infinity();
    // The faces seen from each side of the line: side 0 is the side of the
    // first sensor position off the line, side 1 the other. face_sum[k] sums
    // the midpoints of the observations made from side k (map frame) [m].
    Vec2d first_observer = Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());
    Vec2d face_sum[2] = {Vec2d::Zero(), Vec2d::Zero()};
    int face_n[2] = {0, 0};
    // Measured ends beyond the estimate, waiting for extent_support_hits (map frame) [m].
    std::array<Vec2d, 2 * kMaxPendingEnds> pending{};
    int n_pending = 0;
    // Which side of the current line `p` lies on: +1, −1, or 0 within kOnLineM.
    int side_of(const Vec2d& p) const {
      const double s = line.normal().dot(p) - line.rho;
      return s > kOnLineM ? 1 : (s < -kOnLineM ? -1 : 0);
    }
    // Records an observation `z` (map frame) made from `sensor`. A sensor
    // beyond an end of the wall, off its line, still sees the face on its
    // side of the line (obliquely), so every sensor off the line counts.
    void observe(const Vec2d& sensor, const PolarSegmentd& z) {
      observer_sum += sensor;
      ++observer_n;
      const int s = side_of(sensor);
      if (s != 0) {
        if (!first_observer.allFinite()) first_observer = sensor;
        const int k = side_of(first_observer) == s ? 0 : 1;
        face_sum[k] += z.to_segment().midpoint();
        ++face_n[k];
      }
      const double d = point_segment_distance(sensor, line);
      if (d < nearest_observer_dist) {
        nearest_observer_dist = d;
        nearest_observer = sensor;
      }
    }
  };
  struct ColumnTrack {
    int id = 0;
    bool alive = false;
    ElementStatus status = ElementStatus::kCandidate;
    Vec2d center = Vec2d::Zero();
    double radius = 0;
    Vec2d first_center = Vec2d::Zero();
    double drift_m = 0;  // max |z − first_center| over the observations [m]
    // Welford accumulators of the observed centres and radii.
    Vec2d mean = Vec2d::Zero();
    Mat2<double> m2 = Mat2<double>::Zero();
    double r_mean = 0, r_m2 = 0;
    double sigma0 = 0.05;
    int hits = 0, misses = 0, consecutive_misses = 0, first_frame = -1, last_frame = -1, seen_frame = -1;
    Mat2<double> center_cov() const {
      if (hits < 2) return Mat2<double>::Identity() * sigma0 * sigma0;
      return (m2 / double(hits - 1)) / double(hits) + Mat2<double>::Identity() * 1e-12;
    }
    double radius_var() const { return hits < 2 ? sigma0 * sigma0 : r_m2 / double(hits - 1) / double(hits); }
  };
  // A measured wall in the map frame: canonical line + noise (canonical parametrisation).
  struct Meas {
    PolarSegmentd line;
    Eigen::Matrix4d R = Eigen::Matrix4d::Identity();
  };

  // A sensor position within this of a wall's line is on neither side [m].
  static constexpr double kOnLineM = 0.05;
  // Observations needed from each side before a wall counts as two faces.
  static constexpr int kMinFaceObservations = 2;

  // The output line and thickness of a track (shared CONTRACTS.md: a thick
  // wall is one centre line with its thickness, the faces at ±t/2). A wall
  // seen from both sides, each at least kMinFaceObservations times, is two
  // faces: the observations from either side lie on that side's face, so the
  // thickness is the distance between the two faces' mean offsets and the
  // line moves to the middle. Any other wall is one face: it keeps its line,
  // and its thickness is unknown (NaN), since a band seen from one side
  // measures the scan's spread, not the wall.
  static void two_faced(const WallTrack& w, PolarSegmentd& line, double& thickness_m) {
    line = w.line;
    thickness_m = std::numeric_limits<double>::quiet_NaN();
    if (w.face_n[0] < kMinFaceObservations || w.face_n[1] < kMinFaceObservations) return;
    const Vec2d n = w.line.normal();
    const double o0 = n.dot(w.face_sum[0] / double(w.face_n[0])) - w.line.rho;
    const double o1 = n.dot(w.face_sum[1] / double(w.face_n[1])) - w.line.rho;
    const int s0 = w.side_of(w.first_observer);
    // Each face lies toward the side that saw it; faces in the wrong order are
    // one thin face seen from both sides (noise): thickness 0, line kept.
    if (s0 == 0 || double(s0) * (o0 - o1) <= 0.0) {
      thickness_m = 0.0;
      return;
    }
    thickness_m = std::abs(o0 - o1);
    line = PolarSegmentd::canonical(w.line.alpha, w.line.rho + 0.5 * (o0 + o1), w.line.d1, w.line.d2);
  }

  // R₄ = J D Jᵀ for a line in signed parametrisation (rho_s, d_mid); see the file comment.
  Eigen::Matrix4d noise4(double rho_s, double d_mid, double sr, double sa, double se) const {
    Eigen::Matrix4d J = Eigen::Matrix4d::Identity();
    J(0, 1) = d_mid;
    J(2, 1) = -rho_s;
    J(3, 1) = -rho_s;
    const Eigen::Vector4d D(sr * sr, sa * sa, se * se, se * se);
    return J * D.asDiagonal() * J.transpose();
  }
  // (ρ, α, d1, d2) → (−ρ, α + π, −d2, −d1): the same line with the other normal.
  static const Eigen::Matrix4d& flip4() {
    static const Eigen::Matrix4d F = [] {
      Eigen::Matrix4d f = Eigen::Matrix4d::Zero();
      f(0, 0) = -1;
      f(1, 1) = 1;
      f(2, 3) = -1;
      f(3, 2) = -1;
      return f;
    }();
    return F;
  }

  Meas measurement_from_map_line(const PolarSegmentd& line) const {
    Meas z;
    z.line = line;
    z.R = noise4(line.rho, 0.5 * (line.d1 + line.d2), cfg_.sigma_rho_m, cfg_.sigma_alpha_rad, cfg_.sigma_extent_m);
    return z;
  }

  void prepare_walls(const LocalFusionResult& local, const SE2d& T, GlobalUpdateStats& st) {
    meas_.clear();
    for (std::size_t i = 0; i < local.walls.size(); ++i) {
      const LocalWall& w = local.walls[i];
      BEVSTRUCT_CHECK(std::isfinite(w.line.rho) && std::isfinite(w.line.alpha) && std::isfinite(w.line.d1) &&
                          std::isfinite(w.line.d2),
                      "GlobalMapper.run: local wall " << i << " has a non-finite line");
      if (w.line.length() < cfg_.min_wall_length_m) continue;
      // Signed map-frame parametrisation before canonicalisation (α' = α + yaw).
      const double a = w.line.alpha + T.yaw_rad;
      const Vec2d n(std::cos(a), std::sin(a)), t(-std::sin(a), std::cos(a)), tr = T.translation();
      const double rho_s = w.line.rho + n.dot(tr), off = t.dot(tr);
      const double d1 = w.line.d1 + off, d2 = w.line.d2 + off;
      Meas z;
      z.line = PolarSegmentd::canonical(a, rho_s, d1, d2);
      Eigen::Matrix4d R;
      if (cfg_.use_local_covariance) {
        BEVSTRUCT_CHECK(w.cov.allFinite(), "GlobalMapper.run: local wall " << i << " has a non-finite covariance");
        Eigen::Matrix4d Rs = Eigen::Matrix4d::Zero();
        Rs.topLeftCorner<2, 2>() = w.cov;
        Rs(2, 2) = Rs(3, 3) = cfg_.sigma_extent_m * cfg_.sigma_extent_m;
        Eigen::Matrix4d Jm = Eigen::Matrix4d::Identity();  // sensor → map, signed
        Jm(0, 1) = t.dot(tr);
        Jm(2, 1) = -n.dot(tr);
        Jm(3, 1) = -n.dot(tr);
        R = Jm * Rs * Jm.transpose();
      } else {
        R = noise4(rho_s, 0.5 * (d1 + d2), cfg_.sigma_rho_m, cfg_.sigma_alpha_rad, cfg_.sigma_extent_m);
      }
      // Did canonicalisation flip the normal?
      if (std::abs(angle_diff(z.line.alpha, a)) > kPi<double> / 2) R = flip4() * R * flip4().transpose();
      z.R = R;
      meas_.push_back(z);
    }
    st.walls_in = int(meas_.size());
  }

  void associate_walls(GlobalUpdateStats& st) {
    const int n = int(meas_.size());
    // Candidate map walls per measurement → compact column set.
    cand_cols_.clear();
    pair_rows_.clear();
    pair_slots_.clear();
    pair_costs_.clear();
    col_of_slot_.assign(walls_.size(), -1);
    for (int i = 0; i < n; ++i) {
      near_.clear();
      const Segment2d m_seg = meas_[i].line.to_segment();
      if (cfg_.use_spatial_index) {
        grid_.query_segment(m_seg, cfg_.association.max_perpendicular_m, near_);
      } else {
        for (int s = 0; s < int(walls_.size()); ++s)
          if (walls_[s].alive) near_.push_back(s);
      }
      for (int s : near_) {
        ++st.association_pairs;
        const WallMatchScore sc = wall_match_score(meas_[i].line, m_seg, walls_[s].line, cfg_.association);
        if (sc.gated()) continue;
        if (col_of_slot_[s] < 0) {
          col_of_slot_[s] = int(cand_cols_.size());
          cand_cols_.push_back(s);
        }
        pair_rows_.push_back(i);
        pair_slots_.push_back(s);
        pair_costs_.push_back(sc.cost);
      }
    }
    cost_.reset(n, int(cand_cols_.size()));
    for (std::size_t k = 0; k < pair_rows_.size(); ++k) cost_(pair_rows_[k], col_of_slot_[pair_slots_[k]]) = pair_costs_[k];
    const Assignment& as = assigner_.assign(cfg_.association.policy, cost_, cfg_.association.no_match_cost);
    row_match_ = as.row_to_col;
    for (int i = 0; i < n; ++i) {
      const int c = row_match_[i];
      if (c >= 0) {
        const int s = cand_cols_[c];
        update_wall(walls_[s], meas_[i]);
        walls_[s].seen_frame = last_frame_;
        walls_[s].observe(sensor_xy_, meas_[i].line);
        grid_.set(s, walls_[s].line.to_segment());
        touched_.push_back(s);
        ++st.walls_matched;
      }
    }
    for (int i = 0; i < n; ++i) {
      if (row_match_[i] >= 0) continue;
      int absorb = -1;
      if (cfg_.absorb_duplicates) {
        double best = std::numeric_limits<double>::infinity();
        for (int c = 0; c < cost_.cols; ++c)
          if (cost_(i, c) < best && walls_[cand_cols_[c]].seen_frame == last_frame_) {
            best = cost_(i, c);
            absorb = cand_cols_[c];
          }
      }
      if (absorb >= 0) {
        extend_only(walls_[absorb], meas_[i]);
        grid_.set(absorb, walls_[absorb].line.to_segment());
        ++st.walls_absorbed;
      } else {
        const int s = new_wall(meas_[i], last_frame_);
        walls_[s].observe(sensor_xy_, meas_[i].line);
        touched_.push_back(s);
        ++st.walls_created;
      }
    }
  }

  // A free slot of `v` (reused from `free` when possible). Slots are storage; ids are never reused.
  template <class Track>
  static int take_slot(std::vector<Track>& v, std::vector<int>& free) {
    if (!free.empty()) {
      const int s = free.back();
      free.pop_back();
      return s;
    }
    v.emplace_back();
    return int(v.size()) - 1;
  }

  int new_wall(const Meas& z, int frame) {
    const int s = take_slot(walls_, free_walls_);
    WallTrack& w = walls_[s];
    w = WallTrack{};
    w.id = next_wall_id_++;
    w.alive = true;
    w.line = z.line;
    w.P = z.R;
    if (cfg_.wall_filter == WallFilterModel::kLine2) {  // independent extent variances
      w.P.block<2, 2>(0, 2).setZero();
      w.P.block<2, 2>(2, 0).setZero();
      w.P(2, 3) = w.P(3, 2) = 0;
      w.P(2, 2) = w.P(3, 3) = cfg_.sigma_extent_m * cfg_.sigma_extent_m;
    }
    w.hits = 1;
    w.first_frame = w.last_frame = frame;
    w.seen_frame = frame;
    w.first_line = z.line;
    w.status = cfg_.confirm_hits <= 1 && z.line.length() >= confirm_length() ? ElementStatus::kConfirmed
                                                                            : ElementStatus::kCandidate;
    w.shown = w.status == ElementStatus::kConfirmed && z.line.length() >= cfg_.min_confirm_length_m;
    if (w.shown) w.confirmed_frame = frame;
    grid_.set(s, w.line.to_segment());
    return s;
  }

  void kill_wall(int s) {
    walls_[s].alive = false;
    grid_.erase(s);
    free_walls_.push_back(s);
  }

  // Canonicalises a state (ρ, α, d1, d2) and its covariance (flip when ρ < 0).
  static void canonicalise(Eigen::Vector4d& x, Eigen::Matrix4d& P) {
    x(1) = wrap_to_pi(x(1));
    if (x(0) < 0) {
      x = flip4() * x;
      x(1) = wrap_to_pi(x(1) + kPi<double>);
      P = flip4() * P * flip4().transpose();
    }
    if (x(2) > x(3)) {  // keep d1 ≤ d2 (permute the covariance with the state)
      std::swap(x(2), x(3));
      P.row(2).swap(P.row(3));
      P.col(2).swap(P.col(3));
    }
  }

  // The measurement re-expressed with its normal within π/2 of α_ref.
  static void aligned(const Meas& z, double alpha_ref, Eigen::Vector4d& zv, Eigen::Matrix4d& R) {
    const SignedLine<double> l = polar_align(z.line, alpha_ref);
    zv = Eigen::Vector4d(l.rho, l.alpha, l.d1, l.d2);
    R = z.R;
    if (l.alpha != z.line.alpha) R = flip4() * R * flip4().transpose();
  }

  Eigen::Matrix4d process_noise(const PolarSegmentd& line) const {
    return noise4(line.rho, 0.5 * (line.d1 + line.d2), cfg_.process_noise_rho_m, cfg_.process_noise_alpha_rad,
                  cfg_.process_noise_extent_m);
  }

  void update_wall(WallTrack& w, const Meas& z) {
    w.drift_m = std::max(w.drift_m, overlap_drift(w.first_line, z.line));
    Eigen::Vector4d zv;
    Eigen::Matrix4d R;
    aligned(z, w.line.alpha, zv, R);
    const double gate = cfg_.extent_gate_m;
    const double se2 = cfg_.sigma_extent_m * cfg_.sigma_extent_m;
    Eigen::Vector4d x(w.line.rho, w.line.alpha, w.line.d1, w.line.d2);
    Eigen::Matrix4d P = w.P;
    const Eigen::Matrix4d Q = process_noise(w.line);
    if (cfg_.wall_filter == WallFilterModel::kLine2) {
      const Segment2d old = w.line.to_segment();
      KalmanFilter2d kf(x.head<2>(), P.topLeftCorner<2, 2>());
      kf.predict(Q.topLeftCorner<2, 2>());
      const Eigen::Vector2d y(zv(0) - x(0), angle_diff(zv(1), x(1)));
      kf.update_innovation(y, Eigen::Matrix2d::Identity(), R.topLeftCorner<2, 2>());
      x.head<2>() = kf.state();
      P.topLeftCorner<2, 2>() = kf.covariance();
      // Re-project the old ends and the measured ends on the updated line.
      const Vec2d t(-std::sin(x(1)), std::cos(x(1)));
      double e1 = t.dot(old.p1), e2 = t.dot(old.p2);
      if (e1 > e2) std::swap(e1, e2);
      const Segment2d ms = z.line.to_segment();
      double a = t.dot(ms.p1), b = t.dot(ms.p2);
      if (a > b) std::swap(a, b);
      double v1 = P(2, 2) + Q(2, 2), v2 = P(3, 3) + Q(3, 3);
      const Vec2d pa = t.dot(ms.p1) <= t.dot(ms.p2) ? ms.p1 : ms.p2, pb = pa == ms.p1 ? ms.p2 : ms.p1;
      const double mid = 0.5 * (e1 + e2);
      auto end_update = [&](double& e, double& v, double m, bool low) {
        const double out = low ? e - m : m - e;  // > 0: the measurement extends this end
        if (out > gate) {
          if (const auto to = supported_end(w, t, e, mid, low, m, low ? pa : pb)) {
            e = *to;
            v = se2;
          }
        } else if (out >= -gate) {
          const double k = v / (v + se2);
          e += k * (m - e);
          v *= (1 - k);
        }  // else: the measurement ends inside — a partial view, leave the end
      };
      end_update(e1, v1, a, true);
      end_update(e2, v2, b, false);
      x(2) = e1;
      x(3) = e2;
      P(2, 2) = v1;
      P(3, 3) = v2;
      P.block<2, 2>(0, 2).setZero();
      P.block<2, 2>(2, 0).setZero();
      P(2, 3) = P(3, 2) = 0;
    } else {
      KalmanFilter4d kf(x, P);
      kf.predict(Q);
      Eigen::Vector4d& xs = kf.state();
      Eigen::Matrix4d& Ps = kf.covariance();
      const Vec2d t(-std::sin(xs(1)), std::cos(xs(1)));
      const Segment2d ms = z.line.to_segment();
      const Vec2d pa = t.dot(ms.p1) <= t.dot(ms.p2) ? ms.p1 : ms.p2, pb = pa == ms.p1 ? ms.p2 : ms.p1;
      const double mid = 0.5 * (xs(2) + xs(3));
      for (int e = 2; e < 4; ++e) {
        const double out = e == 2 ? xs(2) - zv(2) : zv(3) - xs(3);
        if (out > gate) {  // extends: restart this end where enough measurements reach
          if (const auto to = supported_end(w, t, xs(e), mid, e == 2, zv(e), e == 2 ? pa : pb)) {
            xs(e) = *to;
            Ps.row(e).setZero();
            Ps.col(e).setZero();
            Ps(e, e) = se2;
          }
          R(e, e) += 1e8;  // already used as the reset value, or not yet supported
        } else if (out < -gate) {
          R(e, e) += 1e8;  // partial view: this end is not observed
        }
      }
      Eigen::Vector4d y = zv - xs;
      y(1) = angle_diff(zv(1), xs(1));
      kf.update_innovation(y, Eigen::Matrix4d::Identity(), R);
      x = kf.state();
      P = kf.covariance();
    }
    canonicalise(x, P);
    w.line = PolarSegmentd::canonical(x(1), x(0), x(2), x(3));
    w.P = P;
    w.hits += 1;
    w.consecutive_misses = 0;
    w.last_frame = last_frame_;
  }

  // Extends the extent only (no line update, no hit): a second local piece of a matched wall.
  void extend_only(WallTrack& w, const Meas& z) {
    const Segment2d ms = z.line.to_segment();
    double a = w.line.project(ms.p1), b = w.line.project(ms.p2);
    if (a > b) std::swap(a, b);
    const double se2 = cfg_.sigma_extent_m * cfg_.sigma_extent_m;
    const Vec2d t = w.line.direction();
    const Vec2d pa = w.line.project(ms.p1) <= w.line.project(ms.p2) ? ms.p1 : ms.p2, pb = pa == ms.p1 ? ms.p2 : ms.p1;
    const double mid = 0.5 * (w.line.d1 + w.line.d2);
    if (a < w.line.d1 - cfg_.extent_gate_m) {
      if (const auto to = supported_end(w, t, w.line.d1, mid, true, a, pa)) {
        w.line.d1 = *to;
        w.P(2, 2) = se2;
      }
    }
    if (b > w.line.d2 + cfg_.extent_gate_m) {
      if (const auto to = supported_end(w, t, w.line.d2, mid, false, b, pb)) {
        w.line.d2 = *to;
        w.P(3, 3) = se2;
      }
    }
  }

  // A measured end m (the point pm, m = t·pm) more than the extent gate past
  // the end e of `w` (the low end, of smaller t·p, when `low`; mid: the middle
  // of the extent): where the end moves, or nothing while fewer than
  // extent_support_hits measured ends reach past the gate. The pending ends on
  // this side that still reach past it count with m; the farthest
  // extent_support_hits − 1 beyond the new end stay pending, the rest go.
  std::optional<double> supported_end(WallTrack& w, const Vec2d& t, double e, double mid, bool low, double m,
                                      const Vec2d& pm) const {
    const int k = cfg_.extent_support_hits;
    if (k <= 1) return m;
    const double gate = cfg_.extent_gate_m;
    std::array<std::pair<double, Vec2d>, kMaxPendingEnds + 1> here;  // (how far past e, point)
    int nh = 0, kept = 0;
    for (int i = 0; i < w.n_pending; ++i) {
      const double d = t.dot(w.pending[std::size_t(i)]);
      if ((d < mid) != low) {
        w.pending[std::size_t(kept++)] = w.pending[std::size_t(i)];  // the other end's
        continue;
      }
      const double out = low ? e - d : d - e;
      if (out > gate && nh < kMaxPendingEnds) here[std::size_t(nh++)] = {out, w.pending[std::size_t(i)]};
    }
    here[std::size_t(nh++)] = {low ? e - m : m - e, pm};
    for (int i = 1; i < nh; ++i)  // farthest first (at most four: an insertion sort)
      for (int j = i; j > 0 && here[std::size_t(j)].first > here[std::size_t(j - 1)].first; --j)
        std::swap(here[std::size_t(j)], here[std::size_t(j - 1)]);
    std::optional<double> to;
    int keep_here = std::min(nh, k - 1);
    if (nh >= k) {
      const double reach = here[std::size_t(k - 1)].first;
      to = low ? e - reach : e + reach;
      keep_here = 0;
      while (keep_here < k - 1 && here[std::size_t(keep_here)].first - reach > gate) ++keep_here;
    }
    for (int i = 0; i < keep_here; ++i) w.pending[std::size_t(kept++)] = here[std::size_t(i)].second;
    w.n_pending = kept;
    return to;
  }

  // ---------------------------------------------------------------- columns
  void prepare_columns(const LocalFusionResult& local, const SE2d& T, GlobalUpdateStats& st) {
    cmeas_.clear();
    for (std::size_t i = 0; i < local.columns.size(); ++i) {
      const LocalColumn& c = local.columns[i];
      BEVSTRUCT_CHECK(c.center_m.allFinite() && std::isfinite(c.radius_m),
                      "GlobalMapper.run: local column " << i << " is not finite");
      if (c.radius_m < cfg_.column_min_radius_m || c.radius_m > cfg_.column_max_radius_m) continue;
      cmeas_.push_back({T * c.center_m, c.radius_m});
    }
    st.columns_in = int(cmeas_.size());
  }

  void associate_columns(GlobalUpdateStats& st) {
    const int n = int(cmeas_.size());
    // Columns are few; their candidates come from a cheap radius test over the live columns.
    ccols_.clear();
    ccol_of_slot_.assign(columns_.size(), -1);
    cpairs_.clear();
    const double g = cfg_.association.column_max_distance_m;
    for (int i = 0; i < n; ++i)
      for (int s = 0; s < int(columns_.size()); ++s) {
        const ColumnTrack& c = columns_[s];
        if (!c.alive) continue;
        const double d = (c.center - cmeas_[i].center_m).norm();
        if (d > g || std::abs(c.radius - cmeas_[i].radius_m) > g) continue;
        if (ccol_of_slot_[s] < 0) {
          ccol_of_slot_[s] = int(ccols_.size());
          ccols_.push_back(s);
        }
        cpairs_.push_back({i, s, d / g});
      }
    cost_.reset(n, int(ccols_.size()));
    for (const auto& p : cpairs_) cost_(p.r, ccol_of_slot_[p.s]) = p.cost;
    const Assignment& as = assigner_.assign(cfg_.association.policy, cost_, cfg_.association.no_match_cost);
    for (int i = 0; i < n; ++i) {
      const int c = as.row_to_col[i];
      if (c >= 0) {
        update_column(columns_[ccols_[c]], cmeas_[i]);
        ++st.columns_matched;
      } else {
        new_column(cmeas_[i]);
        ++st.columns_created;
      }
    }
  }

  void new_column(const Circle2d& z) {
    const int s = take_slot(columns_, free_columns_);
    ColumnTrack& c = columns_[s];
    c = ColumnTrack{};
    c.id = next_column_id_++;
    c.alive = true;
    c.center = c.first_center = c.mean = z.center_m;
    c.radius = c.r_mean = z.radius_m;
    c.sigma0 = cfg_.sigma_column_m;
    c.hits = 1;
    c.first_frame = c.last_frame = c.seen_frame = last_frame_;
    c.status = cfg_.confirm_hits <= 1 ? ElementStatus::kConfirmed : ElementStatus::kCandidate;
  }

  // Iterative averaging: x ← x + (z − x) / min(hits, cap).
  void update_column(ColumnTrack& c, const Circle2d& z) {
    c.drift_m = std::max(c.drift_m, (z.center_m - c.first_center).norm());
    c.hits += 1;
    const double w = 1.0 / double(std::min(c.hits, cfg_.column_max_average_count));
    c.center += w * (z.center_m - c.center);
    c.radius += w * (z.radius_m - c.radius);
    const Vec2d d = z.center_m - c.mean;  // Welford, for the covariance of the mean
    c.mean += d / double(c.hits);
    c.m2 += d * (z.center_m - c.mean).transpose();
    const double dr = z.radius_m - c.r_mean;
    c.r_mean += dr / double(c.hits);
    c.r_m2 += dr * (z.radius_m - c.r_mean);
    c.consecutive_misses = 0;
    c.last_frame = c.seen_frame = last_frame_;
  }

  // ---------------------------------------------------------------- misses
  void count_misses(const SE2d& T, GlobalUpdateStats& st) {
    const Vec2d s = T.translation();
    const double range = cfg_.visibility.max_range_m;
    near_walls_.clear();
    near_cols_.clear();
    occ_segs_.clear();
    occ_circ_.clear();
    // Each near element's segment (circle) is computed once and prepared once
    // for the depth buffer (relative line, angular span): rasterised, then tested.
    depth_.reset(s, T.yaw_rad);
    seg_prep_.clear();
    circ_prep_.clear();
    for (int k = 0; k < int(walls_.size()); ++k) {
      if (!walls_[k].alive) continue;
      const Segment2d seg = walls_[k].line.to_segment();
      if (point_segment_distance(s, seg) > range) continue;
      near_walls_.push_back(k);
      occ_segs_.push_back(seg);
      seg_prep_.push_back(depth_.prepare(seg));
    }
    for (int k = 0; k < int(columns_.size()); ++k)
      if (columns_[k].alive && (columns_[k].center - s).norm() - columns_[k].radius <= range) {
        near_cols_.push_back(k);
        occ_circ_.push_back({columns_[k].center, columns_[k].radius});
        circ_prep_.push_back(depth_.prepare(occ_circ_.back()));
      }
    for (const auto& p : seg_prep_) depth_.add(p);
    for (const auto& p : circ_prep_) depth_.add(p);
    for (std::size_t i = 0; i < near_walls_.size(); ++i) {
      WallTrack& w = walls_[near_walls_[i]];
      if (w.seen_frame == last_frame_) continue;
      const Segment2d& seg = occ_segs_[i];
      const double vis = cfg_.use_angular_buffer
                             ? depth_.visible_length(seg_prep_[i])
                             : visible_length_bruteforce(seg, occ_segs_, occ_circ_, s, T.yaw_rad, cfg_.visibility);
      if (vis >= std::min(cfg_.min_visible_length_m, 0.8 * seg.length())) {
        ++w.misses;
        ++w.consecutive_misses;
        ++st.walls_missed;
      }
    }
    for (std::size_t i = 0; i < near_cols_.size(); ++i) {  // columns through the depth buffer in both modes
      ColumnTrack& c = columns_[near_cols_[i]];
      if (c.seen_frame == last_frame_) continue;
      if (depth_.visible_rays(circ_prep_[i]) >= cfg_.min_visible_column_rays) {
        ++c.misses;
        ++c.consecutive_misses;
        ++st.columns_missed;
      }
    }
  }

  // How far a wall's observation lies from its first observation (a static
  // wall's observations lie on one line; a pedestrian's move off it),
  // measured only where the two overlap along the longer one's direction: the
  // shorter one is clipped to the longer one's extent and the midpoint of what
  // is left is tested against the longer one's line. Where they do not overlap
  // the test says nothing (0): comparing a midpoint far along the other line
  // multiplies that line's angle error by the distance (a wall first seen as a
  // 0.5 m stub at grazing incidence and then along 6 m "drifted" by
  // 3° x 5 m = 0.26 m, over max_drift_m, and was removed as dynamic: a 12 m
  // corridor wall of csail). settled_drift() covers the rest.
  static double overlap_drift(const PolarSegmentd& a, const PolarSegmentd& b) {
    const bool a_long = a.length() >= b.length();
    const PolarSegmentd& lg = a_long ? a : b;
    const PolarSegmentd& sh = a_long ? b : a;
    const Segment2d s = sh.to_segment();
    const Vec2d t(-std::sin(lg.alpha), std::cos(lg.alpha));
    const double u1 = t.dot(s.p1), su = t.dot(s.p2) - u1;
    const double lo = std::min(lg.d1, lg.d2), hi = std::max(lg.d1, lg.d2);
    if (std::abs(su) < 1e-12) return (u1 >= lo && u1 <= hi) ? point_line_distance(s.midpoint(), lg) : 0.0;
    double f1 = (lo - u1) / su, f2 = (hi - u1) / su;  // the part of the shorter one inside [lo, hi]
    if (f1 > f2) std::swap(f1, f2);
    f1 = std::max(f1, 0.0);
    f2 = std::min(f2, 1.0);
    if (f1 > f2) return 0.0;
    return point_line_distance(Vec2d(s.p1 + 0.5 * (f1 + f2) * (s.p2 - s.p1)), lg);
  }

  // The shortest wall that is confirmed: short walls included when on.
  double confirm_length() const { return std::min(cfg_.min_confirm_length_m, cfg_.min_short_length_m); }

  // The first observation's midpoint against the wall's current (fused) line:
  // a track that followed something moving has left the place it was first
  // seen; a wall's fused line still passes through it.
  static double settled_drift(const WallTrack& w) {
    return point_line_distance(w.first_line.to_segment().midpoint(), w.line);
  }

  // ---------------------------------------------------------------- life cycle
  // Consecutive misses that remove a confirmed element: as many as its hits,
  // at least candidate_max_misses and at most confirmed_max_consecutive_misses
  // (an element seen 6 times is gone after 6 contradictions, a wall seen for
  // minutes survives a long occlusion by something that is not in the map).
  int contradiction_limit(int hits) const {
    return std::min(cfg_.confirmed_max_consecutive_misses, std::max(cfg_.candidate_max_misses, hits));
  }

  // Candidates: too many misses or unseen for too long. Confirmed: contradicted for long.
  template <class Track>
  bool expired(const Track& t) const {
    if (t.status == ElementStatus::kCandidate)
      return t.misses >= cfg_.candidate_max_misses || last_frame_ - t.last_frame > cfg_.candidate_max_idle_frames;
    return t.consecutive_misses >= contradiction_limit(t.hits);
  }

  void life_cycle(GlobalUpdateStats& st) {
    for (int s = 0; s < int(walls_.size()); ++s) {
      WallTrack& w = walls_[s];
      if (!w.alive) continue;
      bool remove = false;
      if (w.seen_frame == last_frame_) {
        // A static wall is observed where it was first seen; a pedestrian is not.
        w.drift_m = std::max(w.drift_m, settled_drift(w));
        if (w.drift_m > cfg_.max_drift_m) remove = true;
        if (!remove && w.status == ElementStatus::kCandidate && w.hits >= cfg_.confirm_hits &&
            w.line.length() >= confirm_length())
          w.status = ElementStatus::kConfirmed;
      }
      // A short wall (or one confirmed by a merge) enters the output once it is long enough.
      if (!remove && w.status == ElementStatus::kConfirmed && !w.shown && w.line.length() >= cfg_.min_confirm_length_m) {
        w.shown = true;
        w.confirmed_frame = last_frame_;
        ++st.walls_confirmed;
      }
      if (remove || expired(w)) {
        removed_.push_back(w.id);
        kill_wall(s);
        ++st.walls_removed;
      }
    }
    for (int s = 0; s < int(columns_.size()); ++s) {
      ColumnTrack& c = columns_[s];
      if (!c.alive) continue;
      bool remove = false;
      if (c.seen_frame == last_frame_) {
        if (c.drift_m > cfg_.max_drift_m) remove = true;
        if (!remove && c.status == ElementStatus::kCandidate && c.hits >= cfg_.confirm_hits) c.status = ElementStatus::kConfirmed;
      }
      if (remove || expired(c)) {
        c.alive = false;
        free_columns_.push_back(s);
        ++st.columns_removed;
      }
    }
  }

  // ---------------------------------------------------------------- duplicates
  // Which of two duplicates keeps its id: the one confirmed first (its id is the
  // one users have seen), then the one seen first, then the smaller id.
  static bool older(const WallTrack& a, const WallTrack& b) {
    const int ca = a.confirmed_frame < 0 ? std::numeric_limits<int>::max() : a.confirmed_frame;
    const int cb = b.confirmed_frame < 0 ? std::numeric_limits<int>::max() : b.confirmed_frame;
    if (ca != cb) return ca < cb;
    return a.first_frame != b.first_frame ? a.first_frame < b.first_frame : a.id < b.id;
  }

  void merge_duplicates(GlobalUpdateStats& st) {
    for (std::size_t k = 0; k < touched_.size(); ++k) {
      int s = touched_[k];
      if (!walls_[s].alive) continue;
      near_.clear();
      grid_.query_segment(walls_[s].line.to_segment(), cfg_.merge_distance_m + cfg_.merge_max_gap_m, near_);
      for (int j : near_) {
        if (j == s || !walls_[j].alive || !walls_[s].alive) continue;
        if (!collinear_mergeable(walls_[s].line, walls_[j].line, cfg_.merge_angle_rad, cfg_.merge_distance_m,
                                 cfg_.merge_max_gap_m))
          continue;
        int keep = s, gone = j;
        if (older(walls_[j], walls_[s])) std::swap(keep, gone);
        fuse_into(walls_[keep], walls_[gone]);
        merges_.emplace_back(walls_[keep].id, walls_[gone].id);
        kill_wall(gone);
        grid_.set(keep, walls_[keep].line.to_segment());
        ++st.walls_merged;
        ++st.walls_removed;
        s = keep;
      }
    }
    touched_.clear();
  }

  // Information fusion of the lines (aligned), union of the extents.
  void fuse_into(WallTrack& a, const WallTrack& b) {
    const SignedLine<double> lb = polar_align(b.line, a.line.alpha);
    Eigen::Matrix2d Pb = b.P.topLeftCorner<2, 2>();
    if (lb.alpha != b.line.alpha) {
      Pb(0, 1) = -Pb(0, 1);
      Pb(1, 0) = -Pb(1, 0);
    }
    const Eigen::Matrix2d Pa = a.P.topLeftCorner<2, 2>();
    const Eigen::Matrix2d Ia = Pa.inverse(), Ib = Pb.inverse();
    const Eigen::Matrix2d P = (Ia + Ib).inverse();
    const Eigen::Vector2d xa(a.line.rho, a.line.alpha);
    const Eigen::Vector2d xb(lb.rho, a.line.alpha + angle_diff(lb.alpha, a.line.alpha));
    Eigen::Vector2d x = P * (Ia * xa + Ib * xb);
    if (!x.allFinite() || !P.allFinite()) x = xa;
    const Segment2d ea = a.line.to_segment(), eb = b.line.to_segment();
    const Vec2d t(-std::sin(x(1)), std::cos(x(1)));
    const double p[4] = {t.dot(ea.p1), t.dot(ea.p2), t.dot(eb.p1), t.dot(eb.p2)};
    Eigen::Vector4d x4(x(0), x(1), *std::min_element(p, p + 4), *std::max_element(p, p + 4));
    // Extent variances are kept, cross terms dropped (conservative, keeps P4 positive definite).
    Eigen::Matrix4d P4 = Eigen::Matrix4d::Zero();
    P4.topLeftCorner<2, 2>() = P.allFinite() ? P : Pa;
    P4(2, 2) = std::max(a.P(2, 2), 1e-6);
    P4(3, 3) = std::max(a.P(3, 3), 1e-6);
    canonicalise(x4, P4);
    a.line = PolarSegmentd::canonical(x4(1), x4(0), x4(2), x4(3));
    a.P = P4;
    a.hits += b.hits;
    a.observer_sum += b.observer_sum;
    a.observer_n += b.observer_n;
    if (b.first_observer.allFinite()) {  // b's sides, named by a's (the merged line's sides)
      if (!a.first_observer.allFinite()) a.first_observer = b.first_observer;
      const int sa = a.side_of(a.first_observer), sb = a.side_of(b.first_observer);
      const bool same = sa == 0 || sb == 0 || sa == sb;
      for (int k = 0; k < 2; ++k) {
        a.face_sum[same ? k : 1 - k] += b.face_sum[k];
        a.face_n[same ? k : 1 - k] += b.face_n[k];
      }
    }
    if (b.nearest_observer_dist < a.nearest_observer_dist) {
      a.nearest_observer_dist = b.nearest_observer_dist;
      a.nearest_observer = b.nearest_observer;
    }
    a.misses = std::min(a.misses, b.misses);
    a.consecutive_misses = std::min(a.consecutive_misses, b.consecutive_misses);
    a.first_frame = std::min(a.first_frame, b.first_frame);
    a.last_frame = std::max(a.last_frame, b.last_frame);
    a.seen_frame = std::max(a.seen_frame, b.seen_frame);
    if (b.status == ElementStatus::kConfirmed) a.status = ElementStatus::kConfirmed;
    a.shown = a.shown || b.shown;
    if (a.confirmed_frame < 0) a.confirmed_frame = b.confirmed_frame;
    a.drift_m = std::max({a.drift_m, overlap_drift(a.first_line, b.first_line),
                          point_line_distance(b.first_line.to_segment().midpoint(), a.line)});
  }

  GlobalMapConfig cfg_{};
  std::vector<WallTrack> walls_;
  std::vector<int> free_walls_;
  std::vector<ColumnTrack> columns_;
  std::vector<int> free_columns_;
  int next_wall_id_ = 1, next_column_id_ = 1;
  int frame_counter_ = 0, last_frame_ = -1;

  detail::SegmentGrid grid_;
  AngularDepthBuffer depth_;
  Assigner assigner_;
  CostMatrix cost_;
  Vec2d sensor_xy_ = Vec2d::Zero();  // sensor position of the frame being integrated [m]

  // Per-frame buffers (kept to avoid reallocation).
  std::vector<Meas> meas_;
  std::vector<Circle2d> cmeas_;
  std::vector<int> near_, cand_cols_, col_of_slot_, pair_rows_, pair_slots_, row_match_, touched_;
  std::vector<double> pair_costs_;
  struct CPair {
    int r, s;
    double cost;
  };
  std::vector<CPair> cpairs_;
  std::vector<int> ccols_, ccol_of_slot_;
  std::vector<int> near_walls_, near_cols_;
  std::vector<Segment2d> occ_segs_;  // near_walls_' segments (count_misses)
  std::vector<AngularDepthBuffer::PreparedSegment> seg_prep_;  // and prepared for depth_
  std::vector<detail::RelativeCircle> circ_prep_;              // near_cols_ prepared for depth_
  std::vector<Vec2d> observers_;  // places the sensor has been (GlobalMapConfig::observer_cell_m)
  std::unordered_set<std::uint64_t> observer_cells_;
  std::vector<std::pair<int, int>> merges_;  // this frame's merges (kept id, removed id)
  std::vector<int> removed_;                 // this frame's other removals (ids)
  std::vector<Circle2d> occ_circ_;
};

}  // namespace bevstruct
