#pragma once
/// @file KITTI-style sequences on disk and the gt.json ground truth
/// (shared/CONTRACTS.md):
///
///   SEQ/velodyne/000000.bin  float32 x y z intensity per point, sensor frame,
///                            little-endian, no header (N = file size / 16)
///   SEQ/poses.txt            one line per frame: 12 numbers, T_map_sensor
///                            3×4 row-major (absent = a static sensor)
///   SEQ/gt.json              optional ground truth:
///     {"units": "m", "frame": "map",
///      "walls":   [{"p1": [x, y], "p2": [x, y]}],
///      "columns": [{"center": [x, y], "radius": r}]}
///
/// gt.json written by the simulator adds, per wall, "normal": [nx, ny] (the
/// unit normal of the visible side, pointing into the free space the sensor
/// saw it from; p1→p2 runs along rot90(normal)) and "glass": bool; readers
/// must ignore fields they do not know. Frames are read in the order of
/// their file names (numeric stems).

#include <Eigen/Core>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// One ground-truth wall face.
struct GtWall {
  Segment2d segment;              ///< the visible face, map frame [m]
  Vec2d normal = Vec2d::Zero();   ///< unit normal of the visible side (zero if unknown)
  bool glass = false;             ///< the face belongs to a glass wall
};

/// One ground-truth column (a round column, or a square one of half side `radius_m`).
struct GtColumn {
  Vec2d center_m = Vec2d::Zero();  ///< centre, map frame [m]
  double radius_m = 0;             ///< radius (round) or half side (square) [m]
};

/// The content of gt.json.
struct GroundTruth {
  std::vector<GtWall> walls;      ///< visible wall faces
  std::vector<GtColumn> columns;  ///< columns
};

/// gt.json text of `gt` (indent = -1 for one line).
inline std::string ground_truth_to_json(const GroundTruth& gt, int indent = 1) {
  nlohmann::json j;
  j["units"] = "m";
  j["frame"] = "map";
  j["walls"] = nlohmann::json::array();
  for (const GtWall& w : gt.walls) {
    nlohmann::json o;
    o["p1"] = {w.segment.p1.x(), w.segment.p1.y()};
    o["p2"] = {w.segment.p2.x(), w.segment.p2.y()};
    if (w.normal != Vec2d::Zero()) o["normal"] = {w.normal.x(), w.normal.y()};
    o["glass"] = w.glass;
    j["walls"].push_back(o);
  }
  j["columns"] = nlohmann::json::array();
  for (const GtColumn& c : gt.columns) j["columns"].push_back({{"center", {c.center_m.x(), c.center_m.y()}}, {"radius", c.radius_m}});
  return j.dump(indent);
}

/// Parses gt.json text. Throws bevstruct::IoError on malformed content.
inline GroundTruth ground_truth_from_json(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw IoError(std::string("gt.json: invalid JSON: ") + e.what());
  }
  BEVSTRUCT_CHECK_IO(j.is_object(), "gt.json: the top level is not an object");
  if (j.contains("units")) BEVSTRUCT_CHECK_IO(j["units"] == "m", "gt.json: units must be \"m\"");
  auto vec2 = [](const nlohmann::json& v, const char* what) {
    BEVSTRUCT_CHECK_IO(v.is_array() && v.size() == 2 && v[0].is_number() && v[1].is_number(),
                       "gt.json: '" << what << "' must be [x, y]");
    return Vec2d(v[0].get<double>(), v[1].get<double>());
  };
  GroundTruth gt;
  if (j.contains("walls")) {
    BEVSTRUCT_CHECK_IO(j["walls"].is_array(), "gt.json: 'walls' must be a list");
    for (const auto& w : j["walls"]) {
      BEVSTRUCT_CHECK_IO(w.is_object() && w.contains("p1") && w.contains("p2"), "gt.json: a wall needs p1 and p2");
      GtWall g;
      g.segment = Segment2d(vec2(w["p1"], "p1"), vec2(w["p2"], "p2"));
      if (w.contains("normal")) g.normal = vec2(w["normal"], "normal");
      if (w.contains("glass") && w["glass"].is_boolean()) g.glass = w["glass"].get<bool>();
      gt.walls.push_back(g);
    }
  }
  if (j.contains("columns")) {
    BEVSTRUCT_CHECK_IO(j["columns"].is_array(), "gt.json: 'columns' must be a list");
    for (const auto& c : j["columns"]) {
      BEVSTRUCT_CHECK_IO(c.is_object() && c.contains("center") && c.contains("radius") && c["radius"].is_number(),
                         "gt.json: a column needs center and radius");
      gt.columns.push_back({vec2(c["center"], "center"), c["radius"].get<double>()});
    }
  }
  return gt;
}

/// Writes gt.json; throws bevstruct::IoError naming the path.
inline void write_ground_truth(const std::filesystem::path& path, const GroundTruth& gt) {
  std::ofstream f(path);
  BEVSTRUCT_CHECK_IO(f.good(), "cannot write '" << path.string() << "'");
  f << ground_truth_to_json(gt) << '\n';
  BEVSTRUCT_CHECK_IO(f.good(), "error writing '" << path.string() << "'");
}

/// Reads gt.json; throws bevstruct::IoError naming the path.
inline GroundTruth read_ground_truth(const std::filesystem::path& path) {
  std::ifstream f(path);
  BEVSTRUCT_CHECK_IO(f.good(), "cannot open '" << path.string() << "'");
  std::stringstream ss;
  ss << f.rdbuf();
  try {
    return ground_truth_from_json(ss.str());
  } catch (const IoError& e) {
    throw IoError(path.string() + ": " + e.what());
  }
}

/// Writes one velodyne .bin (x y z intensity float32 per point).
inline void write_velodyne_bin(const std::filesystem::path& path, std::span<const Eigen::Vector4f> points) {
  static_assert(sizeof(Eigen::Vector4f) == 16);
  std::FILE* f = std::fopen(path.string().c_str(), "wb");
  BEVSTRUCT_CHECK_IO(f != nullptr, "cannot write '" << path.string() << "'");
  const std::size_t n = points.empty() ? 0 : std::fwrite(points.data(), 16, points.size(), f);
  const bool ok = n == points.size() && std::fclose(f) == 0;
  BEVSTRUCT_CHECK_IO(ok, "error writing '" << path.string() << "'");
}

/// Reads one velodyne .bin; throws bevstruct::IoError if its size is not a
/// multiple of 16 bytes.
inline std::vector<Eigen::Vector4f> read_velodyne_bin(const std::filesystem::path& path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  BEVSTRUCT_CHECK_IO(!ec, "cannot open '" << path.string() << "'");
  BEVSTRUCT_CHECK_IO(size % 16 == 0, "'" << path.string() << "' has " << size
                                         << " bytes, not a multiple of 16 (x y z intensity float32)");
  std::vector<Eigen::Vector4f> pts(size / 16);
  std::FILE* f = std::fopen(path.string().c_str(), "rb");
  BEVSTRUCT_CHECK_IO(f != nullptr, "cannot open '" << path.string() << "'");
  const std::size_t n = pts.empty() ? 0 : std::fread(pts.data(), 16, pts.size(), f);
  std::fclose(f);
  BEVSTRUCT_CHECK_IO(n == pts.size(), "short read of '" << path.string() << "'");
  return pts;
}

/// Writes poses.txt: one line of 12 numbers (3×4 row-major) per pose.
inline void write_kitti_poses(const std::filesystem::path& path, std::span<const Eigen::Matrix4d> T_map_sensor) {
  std::ofstream f(path);
  BEVSTRUCT_CHECK_IO(f.good(), "cannot write '" << path.string() << "'");
  char buf[64];
  for (const Eigen::Matrix4d& T : T_map_sensor) {
    BEVSTRUCT_CHECK(T.allFinite(), "write_kitti_poses: a pose is not finite");
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        std::snprintf(buf, sizeof(buf), "%.9g", T(r, c));
        f << buf << (r == 2 && c == 3 ? '\n' : ' ');
      }
  }
  BEVSTRUCT_CHECK_IO(f.good(), "error writing '" << path.string() << "'");
}

/// Reads poses.txt (12 numbers per non-empty line). Throws bevstruct::IoError
/// naming the line on a malformed one.
inline std::vector<Eigen::Matrix4d> read_kitti_poses(const std::filesystem::path& path) {
  std::ifstream f(path);
  BEVSTRUCT_CHECK_IO(f.good(), "cannot open '" << path.string() << "'");
  std::vector<Eigen::Matrix4d> out;
  std::string line;
  int lineno = 0;
  while (std::getline(f, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    int k = 0;
    double v;
    while (ls >> v) {
      BEVSTRUCT_CHECK_IO(k < 12, path.string() << ":" << lineno << ": more than 12 numbers");
      T(k / 4, k % 4) = v;
      ++k;
    }
    BEVSTRUCT_CHECK_IO(k == 12 && ls.eof(), path.string() << ":" << lineno << ": expected 12 numbers");
    BEVSTRUCT_CHECK_IO(T.allFinite(), path.string() << ":" << lineno << ": non-finite pose");
    out.push_back(T);
  }
  return out;
}

/// A sequence folder opened for reading (frames are loaded on demand).
struct KittiSequence {
  std::filesystem::path dir;                        ///< the sequence folder
  std::vector<std::filesystem::path> frame_files;   ///< velodyne/*.bin sorted by numeric stem
  std::vector<Eigen::Matrix4d> T_map_sensor;        ///< one per frame, or empty (static sensor)
  std::optional<GroundTruth> ground_truth;          ///< gt.json if present

  std::size_t size() const { return frame_files.size(); }  ///< number of frames
  /// Points of frame i (x y z intensity, sensor frame).
  std::vector<Eigen::Vector4f> points(std::size_t i) const {
    BEVSTRUCT_CHECK(i < frame_files.size(), "KittiSequence: frame " << i << " out of range (" << size() << " frames)");
    return read_velodyne_bin(frame_files[i]);
  }
  /// Pose of frame i (identity for a static sensor).
  Eigen::Matrix4d pose(std::size_t i) const {
    BEVSTRUCT_CHECK(i < frame_files.size(), "KittiSequence: frame " << i << " out of range (" << size() << " frames)");
    return T_map_sensor.empty() ? Eigen::Matrix4d::Identity() : T_map_sensor[i];
  }
};

/// Opens DIR (with DIR/velodyne/*.bin). Throws bevstruct::IoError when the
/// folder or its velodyne/ is missing, or poses.txt has a different count.
inline KittiSequence open_kitti_sequence(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  KittiSequence s;
  s.dir = dir;
  BEVSTRUCT_CHECK_IO(fs::is_directory(dir / "velodyne"), "'" << dir.string() << "' has no velodyne/ folder");
  std::vector<std::pair<long long, fs::path>> files;
  for (const auto& e : fs::directory_iterator(dir / "velodyne")) {
    if (!e.is_regular_file() || e.path().extension() != ".bin") continue;
    const std::string stem = e.path().stem().string();
    BEVSTRUCT_CHECK_IO(!stem.empty() && std::all_of(stem.begin(), stem.end(), [](char c) { return c >= '0' && c <= '9'; }),
                       "velodyne file '" << e.path().string() << "' does not have a numeric name");
    files.emplace_back(std::stoll(stem), e.path());
  }
  std::sort(files.begin(), files.end());
  for (auto& f : files) s.frame_files.push_back(f.second);
  if (fs::exists(dir / "poses.txt")) {
    s.T_map_sensor = read_kitti_poses(dir / "poses.txt");
    BEVSTRUCT_CHECK_IO(s.T_map_sensor.size() == s.frame_files.size(),
                       "'" << dir.string() << "': poses.txt has " << s.T_map_sensor.size() << " poses for "
                           << s.frame_files.size() << " frames");
  }
  if (fs::exists(dir / "gt.json")) s.ground_truth = read_ground_truth(dir / "gt.json");
  return s;
}

/// Writes a sequence frame by frame; poses.txt is written by finish() (and by
/// the destructor if finish() was not called; errors there are swallowed, so
/// call finish() to see them).
class KittiSequenceWriter {
 public:
  /// Creates DIR and DIR/velodyne (parents too).
  explicit KittiSequenceWriter(const std::filesystem::path& dir) : dir_(dir) {
    std::error_code ec;
    std::filesystem::create_directories(dir / "velodyne", ec);
    BEVSTRUCT_CHECK_IO(!ec, "cannot create '" << (dir / "velodyne").string() << "': " << ec.message());
  }
  KittiSequenceWriter(const KittiSequenceWriter&) = delete;
  KittiSequenceWriter& operator=(const KittiSequenceWriter&) = delete;
  ~KittiSequenceWriter() {
    if (!finished_) try {
        finish();
      } catch (...) {
      }
  }
  /// Writes velodyne/NNNNNN.bin for the next frame and records its pose.
  void write_frame(std::span<const Eigen::Vector4f> points, const Eigen::Matrix4d& T_map_sensor) {
    BEVSTRUCT_CHECK(T_map_sensor.allFinite(), "KittiSequenceWriter: pose is not finite");
    char name[32];
    std::snprintf(name, sizeof(name), "%06zu.bin", poses_.size());
    write_velodyne_bin(dir_ / "velodyne" / name, points);
    poses_.push_back(T_map_sensor);
  }
  /// Writes gt.json.
  void write_ground_truth(const GroundTruth& gt) { bevstruct::write_ground_truth(dir_ / "gt.json", gt); }
  /// Writes poses.txt.
  void finish() {
    finished_ = true;
    write_kitti_poses(dir_ / "poses.txt", poses_);
  }
  std::size_t frames() const { return poses_.size(); }  ///< frames written
  const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  std::vector<Eigen::Matrix4d> poses_;
  bool finished_ = false;
};

}  // namespace bevstruct
