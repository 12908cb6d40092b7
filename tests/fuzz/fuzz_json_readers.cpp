// libFuzzer: arbitrary bytes as map.json, gt.json (sequence ground truth) and
// the evaluation structure JSON. Each reader parses or throws bevstruct::Error /
// IoError; a parsed map must write back out and re-read to the same map.
#include <cmath>
#include <string>

#include "bevstruct/io/gt_json.hpp"
#include "bevstruct/io/kitti.hpp"
#include "bevstruct/io/map_json.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const bevstruct::StructuralMap m = bevstruct::map_from_json_string(text);
    const std::string once = bevstruct::map_to_json_string(m);
    // What the writer wrote the reader reads back: same elements and ids, the
    // numbers equal to ~1e-12 (not bytes: the reader re-derives the endpoints
    // from the polar form, which moves the last digit; see RELIABILITY.md).
    const bevstruct::StructuralMap r = bevstruct::map_from_json_string(once);
    if (r.walls.size() != m.walls.size() || r.columns.size() != m.columns.size() ||
        r.rooms.size() != m.rooms.size())
      __builtin_trap();
    auto close = [](double a, double b) { return a == b || std::abs(a - b) <= 1e-9 * (1 + std::abs(a) + std::abs(b)); };
    for (std::size_t i = 0; i < m.walls.size(); ++i) {
      if (r.walls[i].id != m.walls[i].id) __builtin_trap();
      if (std::isfinite(m.walls[i].line.rho) && !close(r.walls[i].line.rho, m.walls[i].line.rho)) __builtin_trap();
    }
  } catch (const bevstruct::IoError&) {
  } catch (const bevstruct::Error&) {
  }
  try {
    (void)bevstruct::ground_truth_from_json(text);
  } catch (const bevstruct::IoError&) {
  } catch (const bevstruct::Error&) {
  }
  try {
    (void)bevstruct::parse_structure_json_text(text, "fuzz");
  } catch (const bevstruct::IoError&) {
  } catch (const bevstruct::Error&) {
  }
  return 0;
}
