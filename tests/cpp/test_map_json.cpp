// map.json round trip (the CONTRACTS.md schema), bad files, SVG and PNG.
#include "catch.hpp"
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "bevstruct/io/map_json.hpp"
#include "bevstruct/map/global_map.hpp"
#include "output_map.hpp"

using namespace bevstruct;

namespace {
StructuralMap sample_map() {
  GlobalMapConfig cfg;
  cfg.confirm_hits = 1;
  GlobalMapper m(cfg);
  LocalFusionResult f;
  for (auto s : {Segment2d(0, 0, 6, 0), Segment2d(6, 0, 6, 4), Segment2d(6, 4, 0, 4), Segment2d(0, 4, 0, 0)}) {
    LocalWall w;
    w.line = PolarSegmentd::from_segment(s);
    w.thickness_m = 0.12;
    f.walls.push_back(w);
  }
  f.columns = {LocalColumn{Vec2d(2, 2), 0.25}};
  m.run(f, SE2d(0.3, 0.2, 0.0), 0);
  StructuralMap out = test::output_map(m);
  // Seen from one side, the mapper reports no thickness; a two-faced wall's
  // thickness (map/global_map.hpp) is set by hand here, on every other wall.
  for (std::size_t i = 0; i < out.walls.size(); i += 2) out.walls[i].thickness_m = 0.12;
  return out;
}
std::filesystem::path tmp_dir() {
  auto d = std::filesystem::temp_directory_path() / "bevstruct_test_map_json";
  std::filesystem::create_directories(d);
  return d;
}
}  // namespace

TEST_CASE("map.json has exactly the contract schema and reads back", "[io][json]") {
  const StructuralMap m = sample_map();
  REQUIRE(m.walls.size() == 4);
  REQUIRE(m.rooms.size() == 1);
  const nlohmann::json j = map_to_json(m);
  CHECK(j["frame"] == "map");
  CHECK(j["units"] == "m");
  for (const char* k : {"id", "p1", "p2", "rho", "alpha", "hits", "cov"}) CHECK(j["walls"][0].contains(k));
  CHECK(j["walls"][0]["cov"].size() == 2);
  CHECK(j["walls"][0]["cov"][0].size() == 2);
  for (const char* k : {"id", "center", "radius"}) CHECK(j["columns"][0].contains(k));
  for (const char* k : {"id", "polygon", "walls"}) CHECK(j["rooms"][0].contains(k));
  CHECK(j["walls"][0]["id"].is_number_integer());

  const auto path = (tmp_dir() / "map.json").string();
  write_map_json(m, path);
  const StructuralMap r = read_map_json(path);
  REQUIRE(r.walls.size() == m.walls.size());
  for (std::size_t i = 0; i < m.walls.size(); ++i) {
    CHECK(r.walls[i].id == m.walls[i].id);
    CHECK((r.walls[i].segment.p1 - m.walls[i].segment.p1).norm() < 1e-9);
    CHECK((r.walls[i].segment.p2 - m.walls[i].segment.p2).norm() < 1e-9);
    CHECK(r.walls[i].line.rho == Approx(m.walls[i].line.rho));
    CHECK(r.walls[i].line.alpha == Approx(m.walls[i].line.alpha));
    CHECK(r.walls[i].hits == m.walls[i].hits);
    CHECK((r.walls[i].cov - m.walls[i].cov).norm() < 1e-12);
    if (i % 2 == 0)
      CHECK(r.walls[i].thickness_m == Approx(0.12));
    else
      CHECK(std::isnan(r.walls[i].thickness_m));
    CHECK(r.walls[i].room_ids == m.walls[i].room_ids);
  }
  REQUIRE(r.columns.size() == 1);
  CHECK((r.columns[0].center_m - m.columns[0].center_m).norm() < 1e-12);
  CHECK(r.columns[0].radius_m == m.columns[0].radius_m);
  REQUIRE(r.rooms.size() == 1);
  CHECK(r.rooms[0].wall_ids == m.rooms[0].wall_ids);
  CHECK(r.rooms[0].area_m2 == Approx(m.rooms[0].area_m2));
  CHECK(r.relations.size() == m.relations.size());
  // A minimal file with only the contract fields is read too.
  const StructuralMap mini = map_from_json_string(
      R"({"frame": "map", "units": "m", "walls": [{"id": 7, "p1": [0, 0], "p2": [2, 0], "rho": 0, "alpha": 0,
          "hits": 12, "cov": [[0, 0], [0, 0]]}], "columns": [{"id": 2, "center": [1, 1], "radius": 0.2}], "rooms": []})");
  REQUIRE(mini.walls.size() == 1);
  CHECK(mini.walls[0].id == 7);
  CHECK(mini.walls[0].hits == 12);
  CHECK(mini.columns[0].id == 2);
}

TEST_CASE("bad map files throw IoError naming the problem", "[io][json][errors]") {
  CHECK_THROWS_AS(map_from_json_string("{not json"), IoError);
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "cm", "walls": [], "columns": [], "rooms": []})"),
                    bvt::Contains("units"));
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "m", "columns": [], "rooms": []})"),
                    bvt::Contains("walls"));
  CHECK_THROWS_WITH(map_from_json_string(
                        R"({"frame": "map", "units": "m", "walls": [{"id": 1, "p1": [0, 0]}], "columns": [], "rooms": []})"),
                    bvt::Contains("walls[0]"));
  CHECK_THROWS_WITH(read_map_json("/nonexistent/map.json"), bvt::Contains("/nonexistent/map.json"));
  CHECK_THROWS_AS(map_from_json_string(R"({"frame": "map", "units": "m", "walls": [], "columns": [],
                                          "rooms": [{"id": 1, "polygon": [], "walls": ["seven"]}]})"),
                  IoError);
  // Coordinates beyond 1e9 m (the bound GlobalMapper puts on poses) or a negative radius are refused,
  // naming the element: a map at ~1e23 m used to be accepted and made the room step walk a huge range.
  CHECK_THROWS_WITH(map_from_json_string(
                        R"({"frame": "map", "units": "m", "walls": [{"id": 1, "p1": [1e23, 0], "p2": [1e23, 1]}],
                            "columns": [], "rooms": []})"),
                    bvt::Contains("walls[0]") && bvt::Contains("1e9"));
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "m", "walls": [],
                                            "columns": [{"id": 3, "center": [0, 0], "radius": -1}], "rooms": []})"),
                    bvt::Contains("columns[0]") && bvt::Contains("radius"));
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "m", "walls": [], "columns": [],
                                            "rooms": [{"id": 1, "polygon": [[0, 0], [2e9, 0], [0, 1]]}]})"),
                    bvt::Contains("rooms[0]") && bvt::Contains("polygon"));
  // An id that is not an int: a float (1e300 as an int was undefined behaviour, found by
  // fuzz_json_readers) or a 64-bit value that would wrap; named, not truncated.
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "m", "walls": [], "columns": [],
                                            "rooms": [{"id": 1, "polygon": [], "walls": [1e300]}]})"),
                    bvt::Contains("rooms[0]") && bvt::Contains("'walls' must be an integer"));
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "m", "walls": [], "columns": [],
                                            "rooms": [{"id": 4294967297, "polygon": []}]})"),
                    bvt::Contains("rooms[0]") && bvt::Contains("outside the int range"));
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "m", "walls": [], "columns": [], "rooms": [],
                                            "frame_index": -9000000000})"),
                    bvt::Contains("frame_index") && bvt::Contains("outside the int range"));
  CHECK_THROWS_WITH(map_from_json_string(R"({"frame": "map", "units": "m", "walls": [], "columns": [], "rooms": [],
                                            "reflections": [2.5]})"),
                    bvt::Contains("reflections"));
  // The bound itself is accepted.
  CHECK_NOTHROW(map_from_json_string(
      R"({"frame": "map", "units": "m", "walls": [{"id": 1, "p1": [-1e9, 0], "p2": [1e9, 0]}], "columns": [], "rooms": []})"));
}

TEST_CASE("the floor plan is written as SVG and as PNG", "[io][pictures]") {
  const StructuralMap m = sample_map();
  const auto svg = (tmp_dir() / "map.svg").string(), png = (tmp_dir() / "map.png").string();
  save_map_svg(m, svg);
  std::ifstream f(svg);
  const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  CHECK(text.find("<svg") != std::string::npos);
  CHECK(text.find("<polygon") != std::string::npos);
  int lines = 0;
  for (std::size_t p = text.find("<line"); p != std::string::npos; p = text.find("<line", p + 1)) ++lines;
  CHECK(lines == 4);
  save_map_png(m, png, 0.05);
  const cv::Mat img = cv::imread(png);
  REQUIRE(!img.empty());
  CHECK(img.cols == int(std::ceil((6.0 + 2.0) / 0.05)));  // 6 m of walls + 1 m margins, offset by the pose
  const cv::Mat rendered = render_map_image(m, 0.05);
  CHECK(cv::countNonZero(rendered.reshape(1) != 255) > 0);
  CHECK_THROWS_AS(render_map_image(m, 1e-5), Error);
  CHECK_THROWS_AS(save_map_png(m, "/nonexistent/dir/map.png"), IoError);
}
