#pragma once
// The tests' view of a GlobalMapper's output: its tracked map through the
// output stages (postprocess/), as Pipeline::map() composes them.
#include "bevstruct/height/height_stage.hpp"
#include "bevstruct/map/global_map.hpp"
#include "bevstruct/postprocess/postprocess.hpp"

namespace bevstruct::test {

/// The default output stages without room extraction.
inline PostProcessConfig without_rooms() {
  PostProcessConfig p;
  p.rooms.enabled = false;
  return p;
}

/// One-shot output map (a fresh PostProcessor: room ids start at 1).
inline StructuralMap output_map(const GlobalMapper& m, const PostProcessConfig& post = {},
                                bool include_candidates = false, const HeightMemory* memory = nullptr) {
  PostProcessor p(post);
  MapEvidence ev = m.evidence();
  ev.height_memory = memory;
  return p.run(m.tracked_map(include_candidates), ev);
}

/// The same with the height stage's sums written into the tracked map, and its memory.
inline StructuralMap output_map(const GlobalMapper& m, const HeightStage& heights, const PostProcessConfig& post = {}) {
  PostProcessor p(post);
  MapEvidence ev = m.evidence();
  if (heights.keeps_memory()) ev.height_memory = &heights.memory();
  StructuralMap tracked = m.tracked_map(false);
  heights.annotate(tracked);
  return p.run(std::move(tracked), ev);
}

}  // namespace bevstruct::test
