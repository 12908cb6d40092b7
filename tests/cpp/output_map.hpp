#pragma once
// The tests' view of a GlobalMapper's output: its tracked map through the
// output stages (postprocess/), as Pipeline::map() composes them.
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

}  // namespace bevstruct::test
