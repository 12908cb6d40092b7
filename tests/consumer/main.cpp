// A downstream program built against the installed headers: the paper's
// pipeline stage by stage (flatten -> rasterise -> detect -> local fusion ->
// global fusion), each from its own header, on a synthetic room.
#include <bevstruct/bev/rasterize.hpp>
#include <bevstruct/cloud/flatten.hpp>
#include <bevstruct/detect/hough.hpp>
#include <bevstruct/fusion/local_fusion.hpp>
#include <bevstruct/map/global_map.hpp>
#include <bevstruct/postprocess/postprocess.hpp>
#include <bevstruct/version.hpp>

#include <cstdio>
#include <span>
#include <vector>

int main() {
  // An 8 m x 6 m room around a static sensor: its four walls from 0.25 m
  // below the sensor to 1 m above it (sensor frame, metres).
  std::vector<bevstruct::Vec3f> cloud;
  for (float z = -0.25f; z <= 1.0f; z += 0.05f) {
    for (float s = -1.0f; s <= 1.0f; s += 0.002f) {
      cloud.emplace_back(4.0f, 3.0f * s, z);
      cloud.emplace_back(-4.0f, 3.0f * s, z);
      cloud.emplace_back(4.0f * s, 3.0f, z);
      cloud.emplace_back(4.0f * s, -3.0f, z);
    }
  }

  bevstruct::Flattener<float> flatten;  // z band [-0.3, 1.2] m
  bevstruct::Rasterizer rasterize;      // 2 cm/px, 1024 x 1024, sensor at the centre
  bevstruct::HoughDetector detect;      // probabilistic Hough on the BEV image
  bevstruct::LocalFusion fuse;          // DBSCAN on D = max(dd/td, dθ/tθ, do/to)
  bevstruct::GlobalMapper mapper;       // association, life cycle, Kalman (tracking)
  bevstruct::PostProcessor post;        // reflections, clutter, hidden stretches, Manhattan, rooms

  std::vector<bevstruct::Vec2f> points;  // reused every frame
  cv::Mat bev;
  bevstruct::LocalFusionResult local;
  for (int frame = 0; frame < 8; ++frame) {  // a wall is confirmed after 5 hits
    flatten.run(std::span<const bevstruct::Vec3f>(cloud), points);
    rasterize.run(std::span<const bevstruct::Vec2f>(points), bev);
    const bevstruct::Detections det =
        detect.run(bevstruct::Frame{std::span<const bevstruct::Vec2f>(points), bev, rasterize.config().grid});
    fuse.run(det, local);
    mapper.run(local, bevstruct::SE2d(), frame);  // static sensor: map frame = sensor frame
  }

  const bevstruct::StructuralMap map = post.run(mapper.tracked_map(), mapper.evidence());
  std::printf("bevstruct %s: %zu flattened points, %zu walls, %zu rooms\n", bevstruct::version(), points.size(),
              map.walls.size(), map.rooms.size());
  for (const auto& w : map.walls)
    std::printf("  wall %d: (%.2f, %.2f) -> (%.2f, %.2f)\n", w.id, w.segment.p1.x(), w.segment.p1.y(), w.segment.p2.x(),
                w.segment.p2.y());
  return map.walls.size() == 4 ? 0 : 1;
}
