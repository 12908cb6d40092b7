// The whole method over a KITTI-style recording, from C++ alone:
//
//   example_kitti_pipeline SEQ [MAP_JSON] [hough|lsd|ransac]
//
// SEQ holds velodyne/NNNNNN.bin (float32 x y z intensity per point, sensor
// frame) and poses.txt (T_map_sensor, 12 numbers a line; absent = a static
// sensor), as ../shared/CONTRACTS.md describes; `bevstruct simulate garage
// --out SEQ` writes one. Prints one line per frame and the latency of each
// stage, and writes the confirmed map to MAP_JSON (default map.json).
// Exit codes follow the bevstruct command: 2 when the input is rejected (the
// message names it), 1 when the map cannot be written.
#include <bevstruct/io/kitti.hpp>
#include <bevstruct/io/map_json.hpp>
#include <bevstruct/pipeline/pipeline.hpp>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 2 || argc > 4) {
    std::fprintf(stderr, "usage: %s SEQ [MAP_JSON] [hough|lsd|ransac]\n", argv[0]);
    return 2;
  }
  const std::filesystem::path seq_dir = argv[1];
  const std::string map_path = argc > 2 ? argv[2] : "map.json";

  // The stages' names and, per stage, its time in every frame [ms].
  constexpr std::array<const char*, 6> kStages = {"flatten", "rasterise", "detect", "local fusion", "global fusion",
                                                  "total"};
  std::array<std::vector<double>, 6> ms;
  bevstruct::StructuralMap map;
  try {
    // open_kitti_sequence names what is wrong with a folder it rejects
    // (no velodyne/, a non-numeric file name, a pose count that differs).
    if (!std::filesystem::is_directory(seq_dir)) throw bevstruct::IoError("'" + seq_dir.string() + "' is not a folder");
    const bevstruct::KittiSequence seq = bevstruct::open_kitti_sequence(seq_dir);
    if (seq.size() == 0) throw bevstruct::IoError("'" + (seq_dir / "velodyne").string() + "' holds no *.bin frame");

    bevstruct::PipelineConfig cfg;  // the library defaults (what `bevstruct run --no-auto` starts from)
    if (argc > 3) cfg.detector = bevstruct::detector_kind_from_string(argv[3]);  // throws on an unknown name
    bevstruct::Pipeline pipeline(cfg);  // validates every stage's config
    std::printf("%zu frames from %s, %s detector, %s\n", seq.size(), seq_dir.c_str(), pipeline.detector_name().c_str(),
                seq.T_map_sensor.empty() ? "a static sensor (no poses.txt)" : "poses from poses.txt");

    std::vector<bevstruct::Vec3f> cloud;  // reused every frame
    for (std::size_t i = 0; i < seq.size(); ++i) {
      // The .bin rows are x y z intensity; the pipeline reads x y z.
      const std::vector<Eigen::Vector4f> xyzi = seq.points(i);  // throws on a truncated file
      cloud.resize(xyzi.size());
      for (std::size_t k = 0; k < xyzi.size(); ++k) cloud[k] = xyzi[k].head<3>();
      // With a 3D pose the pipeline levels the cloud (roll, pitch) before the
      // z band; nullptr is a static sensor, whose map frame is the sensor frame.
      const Eigen::Matrix4d T_map_sensor = seq.pose(i);
      const bevstruct::FrameResult& r = pipeline.process(cloud, seq.T_map_sensor.empty() ? nullptr : &T_map_sensor);

      const bevstruct::StageTimings& t = r.timings;
      const std::array<double, 6> frame_ms = {t.flatten_ms,       t.bev_ms,           t.detect_ms,
                                              t.local_fusion_ms, t.global_fusion_ms, t.total_ms()};
      for (std::size_t s = 0; s < ms.size(); ++s) ms[s].push_back(frame_ms[s]);
      std::printf("frame %3d/%zu: %7zu points, %6zu in the z band, %3zu segments, %3zu local walls, "
                  "%3d map walls (candidates too), %7.2f ms\n",
                  r.frame_index + 1, seq.size(), r.points_in, r.points_2d, r.detections.walls.size(),
                  r.local.walls.size(), r.global.map_walls, t.total_ms());
    }
    map = pipeline.map();  // confirmed walls and columns, Manhattan-optimised, with rooms
  } catch (const std::exception& e) {  // bevstruct::Error (bad values) and bevstruct::IoError (bad files)
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }

  // Per stage over all frames (the first, which allocates the buffers, included).
  std::printf("latency per frame [ms]     median      mean\n");
  for (std::size_t s = 0; s < ms.size(); ++s) {
    std::vector<double> v = ms[s];
    double sum = 0;
    for (double x : v) sum += x;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    std::printf("  %-20s %9.3f %9.3f\n", kStages[s], v[v.size() / 2], sum / double(v.size()));
  }

  try {
    bevstruct::write_map_json(map, map_path);
  } catch (const bevstruct::IoError& e) {  // the input was fine; the output path is not
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  std::printf("map: %zu walls, %zu columns, %zu rooms -> %s\n", map.walls.size(), map.columns.size(), map.rooms.size(),
              map_path.c_str());
  return 0;
}
