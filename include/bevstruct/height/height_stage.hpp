#pragma once
/// @file The height stage: the per-wall height evidence and the height memory.
///
/// Each frame it reads what the flatten stage recorded (FlattenOutput::cells,
/// sensor frame) and the walls that global fusion tracks within range
/// (GlobalMapper::for_each_wall_in_range), and sums, per wall id, the tall and
/// low lengths of measure_height_evidence (height/height_evidence.hpp). It
/// follows the tracker's bookkeeping (GlobalMapper::last_merges: the kept
/// wall gets the removed one's sums; last_removed: the sums are dropped) and
/// records the map-frame HeightMemory. annotate() writes the sums into a
/// tracked map's walls (MapWall::tall_m, low_m) for the clutter filter
/// (postprocess/clutter_filter.hpp). Global fusion never sees heights.
///
/// Buffers are members and reused; the sums live in a hash map keyed by id
/// that holds the live walls only.

#include <algorithm>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "bevstruct/cloud/height_cells.hpp"
#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/se2.hpp"
#include "bevstruct/height/height_evidence.hpp"
#include "bevstruct/height/height_memory.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/map/structural_map.hpp"

namespace bevstruct {

/// A wall's summed height evidence [m].
struct HeightTally {
  double tall_m = 0.0;
  double low_m = 0.0;
};

/// The height stage (see the file comment). Not thread-safe.
class HeightStage {
 public:
  using Config = HeightEvidenceConfig;

  HeightStage() = default;
  /// `cell_m` is the flatten grid's cell (FlattenConfig::vertical_cell_m) in
  /// which the height cells come; `keep_memory` records the height memory
  /// (with cfg.memory.enabled; the pipeline keeps it only for the clutter filter).
  HeightStage(const Config& cfg, double cell_m, bool keep_memory)
      : cfg_((cfg.validate(), cfg)), cell_m_(cell_m), keep_memory_(keep_memory && cfg.memory.enabled),
        memory_(cfg.memory) {
    BEVSTRUCT_CHECK(std::isfinite(cell_m) && cell_m > 0, "HeightStage: cell_m must be > 0, got " << cell_m);
  }
  const Config& config() const { return cfg_; }
  bool keeps_memory() const { return keep_memory_; }

  /// Forgets every sum and the memory.
  void reset() {
    tally_.clear();
    memory_.clear();
  }

  /// One frame: `cells` from the flatten stage for the sensor at
  /// T_map_sensor, after `mapper` integrated frame `frame` at that pose. A
  /// wall is measured when (id + frame) % every_n_frames == 0 (each wall every
  /// n-th frame, 1/n of the walls per frame). Empty cells only update the
  /// bookkeeping.
  void run(const HeightCells& cells, const SE2d& T_map_sensor, int frame, const GlobalMapper& mapper) {
    for (const auto& [kept, gone] : mapper.last_merges()) {
      const auto it = tally_.find(gone);
      if (it == tally_.end()) continue;
      const HeightTally g = it->second;
      tally_.erase(it);
      HeightTally& k = tally_[kept];
      k.tall_m += g.tall_m;
      k.low_m += g.low_m;
    }
    for (const int id : mapper.last_removed()) tally_.erase(id);
    if (cells.empty()) return;
    // The memory records every n-th frame (static places are seen in many).
    if (keep_memory_ && frame % cfg_.memory.every_n_frames == 0) memory_.add(cells, cell_m_, T_map_sensor, frame);
    const SE2d T_sm = T_map_sensor.inverse();
    const int every = cfg_.every_n_frames;
    mapper.for_each_wall_in_range(T_map_sensor, [&](int id, const PolarSegmentd& line) {
      if (every > 1 && (id + std::max(frame, 0)) % every != 0) return;  // staggered
      const Segment2d seg = line.to_segment();
      const HeightEvidence e =
          measure_height_evidence(cells, cell_m_, transform(T_sm, seg), cfg_, work_, counts_);
      if (e.tall_m == 0.0 && e.low_m == 0.0 && !tally_.contains(id)) return;  // nothing to add: no entry
      HeightTally& t = tally_[id];
      t.tall_m += e.tall_m;
      t.low_m += e.low_m;
    });
  }

  /// The sums of wall `id` (zeros when it has none).
  HeightTally tally(int id) const {
    const auto it = tally_.find(id);
    return it == tally_.end() ? HeightTally{} : it->second;
  }
  /// Writes the sums into m's walls (tall_m, low_m, by id).
  void annotate(StructuralMap& m) const {
    for (MapWall& w : m.walls) {
      const HeightTally t = tally(w.id);
      w.tall_m = t.tall_m;
      w.low_m = t.low_m;
    }
  }
  /// The map-frame height memory (empty unless keeps_memory()).
  const HeightMemory& memory() const { return memory_; }

 private:
  Config cfg_{};
  double cell_m_ = 0.05;
  bool keep_memory_ = false;
  HeightMemory memory_{};
  std::unordered_map<int, HeightTally> tally_;
  std::vector<Vec2f> work_;
  std::vector<std::uint32_t> counts_;
};

}  // namespace bevstruct
