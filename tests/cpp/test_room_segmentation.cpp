// The free-space grid, the free-space room segmentation with doors, and the
// room / door scores.
#include "catch.hpp"
#include <random>

#include "bevstruct/eval/rooms.hpp"
#include "bevstruct/io/map_json.hpp"
#include "bevstruct/map/free_space.hpp"
#include "bevstruct/pipeline/pipeline.hpp"
#include "bevstruct/postprocess/postprocess.hpp"
#include "bevstruct/postprocess/room_segmentation.hpp"

using namespace bevstruct;

namespace {
MapWall seg_wall(int id, double x1, double y1, double x2, double y2, double thickness = std::nan("")) {
  MapWall w;
  w.id = id;
  w.line = PolarSegmentd::from_segment(Segment2d(x1, y1, x2, y2));
  w.segment = w.line.to_segment();
  w.hits = 10;
  w.status = ElementStatus::kConfirmed;
  w.thickness_m = thickness;
  return w;
}
// A 2D scan at `s` (sensor frame = map frame rotated by 0): the nearest wall
// hit per bearing, `beams` beams, nothing beyond 30 m.
std::vector<Vec2f> cast_scan(const std::vector<MapWall>& walls, const Vec2d& s, int beams = 720) {
  std::vector<Vec2f> pts;
  for (int k = 0; k < beams; ++k) {
    const double a = -kPi<double> + (k + 0.5) * 2 * kPi<double> / beams;
    const Vec2d d(std::cos(a), std::sin(a));
    double best = 30;
    for (const MapWall& w : walls) {
      const Vec2d r = w.segment.p2 - w.segment.p1;
      const double den = d.x() * r.y() - d.y() * r.x();
      if (std::abs(den) < 1e-12) continue;
      const Vec2d q = w.segment.p1 - s;
      const double t = (q.x() * r.y() - q.y() * r.x()) / den, u = (q.x() * d.y() - q.y() * d.x()) / den;
      if (t > 0 && u >= 0 && u <= 1) best = std::min(best, t);
    }
    if (best < 30) pts.emplace_back(float(best * d.x()), float(best * d.y()));
  }
  return pts;
}
// Two 4 × 4 m rooms side by side, a 0.9 m door in the shared wall at x = 4
// (y in [1.5, 2.4]), and a third 4 × 4 m room beyond x = 8 with no door.
std::vector<MapWall> two_rooms_and_a_closed_one() {
  return {seg_wall(1, 0, 0, 12, 0), seg_wall(2, 12, 0, 12, 4), seg_wall(3, 12, 4, 0, 4), seg_wall(4, 0, 4, 0, 0),
          seg_wall(5, 4, 0, 4, 1.5), seg_wall(6, 4, 2.4, 4, 4), seg_wall(7, 8, 0, 8, 4)};
}
std::vector<Vec2d> rect(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}
FreeRaster all_free(double x0, double y0, double x1, double y1, double cell) {
  FreeRaster fr;
  fr.cell_m = cell;
  fr.origin_m = Vec2d(x0, y0);
  fr.free = cv::Mat(int(std::round((y1 - y0) / cell)), int(std::round((x1 - x0) / cell)), CV_8UC1, cv::Scalar(255));
  return fr;
}
}  // namespace

TEST_CASE("free space: a scan in a closed room marks its inside free and nothing outside", "[free_space]") {
  const std::vector<MapWall> walls = two_rooms_and_a_closed_one();
  FreeSpaceGrid g;
  const auto scan = cast_scan(walls, Vec2d(2, 2));
  g.integrate(scan, SE2d(2, 2, 0));
  const FreeRaster fr = g.raster(1);
  REQUIRE(!fr.empty());
  auto free_at = [&](double x, double y) {
    const int u = int(std::floor((x - fr.origin_m.x()) / fr.cell_m)), v = int(std::floor((y - fr.origin_m.y()) / fr.cell_m));
    if (u < 0 || v < 0 || u >= fr.free.cols || v >= fr.free.rows) return false;
    return fr.free.at<std::uint8_t>(v, u) != 0;
  };
  CHECK(free_at(0.3, 0.3));
  CHECK(free_at(3.7, 3.7));
  CHECK(free_at(2.0, 2.0));
  CHECK(free_at(5.0, 2.0));   // through the door
  CHECK(!free_at(5.0, 0.5));  // behind the door jamb
  CHECK(!free_at(-0.2, 2.0)); // beyond the outer wall
  CHECK(!free_at(10.0, 2.0)); // the closed room
  // Area: the first room (16 m²) plus the cone through the door, never more than the two rooms.
  CHECK(g.free_area_m2() > 15.0);
  CHECK(g.free_area_m2() < 32.0);
  // The same frame again changes nothing.
  const double a = g.free_area_m2();
  g.integrate(scan, SE2d(2, 2, 0));
  CHECK(g.free_area_m2() == Approx(a));
}

TEST_CASE("free space: a person who walked on leaves no occupied cells; the walls keep theirs", "[free_space]") {
  const std::vector<MapWall> walls = two_rooms_and_a_closed_one();
  std::vector<MapWall> with_person = walls;
  with_person.push_back(seg_wall(99, 2.9, 1.0, 3.2, 1.0));  // a person's front, seen in the first scan only
  for (bool clear : {true, false}) {
    CAPTURE(clear);
    FreeSpaceConfig cfg;
    cfg.clear_occupied = clear;
    FreeSpaceGrid g(cfg);
    g.integrate(cast_scan(with_person, Vec2d(2, 2)), SE2d(2, 2, 0));
    for (const Vec2d& s : {Vec2d(1, 3), Vec2d(2.5, 2.8), Vec2d(3.5, 0.5)})
      g.integrate(cast_scan(walls, s), SE2d(s.x(), s.y(), 0));
    const FreeRaster fr = g.raster(1);
    auto occupied_near = [&](double x, double y) {  // any occupied cell within one cell of (x, y)
      const int u0 = int(std::floor((x - fr.origin_m.x()) / fr.cell_m)), v0 = int(std::floor((y - fr.origin_m.y()) / fr.cell_m));
      for (int v = v0 - 1; v <= v0 + 1; ++v)
        for (int u = u0 - 1; u <= u0 + 1; ++u)
          if (u >= 0 && v >= 0 && u < fr.occupied.cols && v < fr.occupied.rows && fr.occupied.at<std::uint8_t>(v, u))
            return true;
      return false;
    };
    int person = 0, wall = 0, n = 0;
    for (double x = 2.95; x <= 3.15; x += 0.05) person += occupied_near(x, 1.0);
    for (double x = 0.5; x <= 3.5; x += 0.05, ++n) wall += occupied_near(x, 0.0);
    if (clear)
      CHECK(person == 0);
    else
      CHECK(person >= 4);
    CHECK(wall >= 0.95 * n);  // the outer wall at y = 0, hit by every scan
  }
}

TEST_CASE("free space: the sensor's rotation is applied", "[free_space]") {
  const std::vector<MapWall> walls = two_rooms_and_a_closed_one();
  FreeSpaceGrid a, b;
  a.integrate(cast_scan(walls, Vec2d(2, 2)), SE2d(2, 2, 0));
  // The same scan with the sensor turned by 90°: points rotated by −90° in the sensor frame.
  std::vector<Vec2f> turned;
  for (const Vec2f& p : cast_scan(walls, Vec2d(2, 2))) turned.emplace_back(p.y(), -p.x());
  b.integrate(turned, SE2d(2, 2, kPi<double> / 2));
  CHECK(b.free_area_m2() == Approx(a.free_area_m2()).epsilon(0.02));
}

TEST_CASE("free space: gaps in bearing claim nothing, empty and bad input", "[free_space]") {
  FreeSpaceGrid g;
  g.integrate({}, SE2d(1, 1, 0));
  CHECK(g.tiles() == 0);
  CHECK(g.raster().empty());
  // Half a scan (a 180° laser): nothing behind it.
  const std::vector<MapWall> walls = two_rooms_and_a_closed_one();
  std::vector<Vec2f> front;
  for (const Vec2f& p : cast_scan(walls, Vec2d(2, 2)))
    if (p.x() > 0) front.push_back(p);
  g.integrate(front, SE2d(2, 2, 0));
  // Half of the 16 m² room plus the cone through the door (7.2 m² to the far wall): 15.2 m².
  CHECK(g.free_area_m2() > 14.5);
  CHECK(g.free_area_m2() < 16.5);
  std::vector<Vec2f> bad = {Vec2f(1, 0), Vec2f(std::nanf(""), 0)};
  CHECK_THROWS_WITH(g.integrate(bad, SE2d()), bvt::Contains("not finite"));
  FreeSpaceConfig c;
  c.cell_m = 0;
  CHECK_THROWS_WITH(FreeSpaceGrid(c), bvt::Contains("cell_m"));
  c = FreeSpaceConfig{};
  c.max_tiles = 0;
  CHECK_THROWS_WITH(FreeSpaceGrid(c), bvt::Contains("max_tiles"));
  CHECK_THROWS_WITH(g.raster(0), bvt::Contains("factor"));
}

TEST_CASE("free space: memory is bounded by max_tiles and refusals are counted", "[free_space]") {
  FreeSpaceConfig c;
  c.max_tiles = 4;
  FreeSpaceGrid g(c);
  std::vector<Vec2f> ring;
  for (int k = 0; k < 720; ++k) {
    const double a = k * 2 * kPi<double> / 720;
    ring.emplace_back(float(20 * std::cos(a)), float(20 * std::sin(a)));
  }
  g.integrate(ring, SE2d(0, 0, 0));
  CHECK(g.tiles() == 4);
  CHECK(g.memory_bytes() == 2u * 4u * 128u * 128u);  // free and occupied
  CHECK(g.refused_tiles() > 0);
  // Farther than max_extent_m from the first tile: refused too; a sensor beyond the cell arithmetic's
  // range: the frame is refused and counted.
  FreeSpaceConfig e;
  e.max_extent_m = 50;
  FreeSpaceGrid h(e);
  h.integrate(ring, SE2d(0, 0, 0));
  const std::size_t near = h.tiles();
  h.integrate(ring, SE2d(500, 0, 0));
  CHECK(h.tiles() == near);
  CHECK(h.refused_tiles() > 0);
  h.integrate(ring, SE2d(1e9, 0, 0));
  CHECK(h.refused_frames() == 1);
  CHECK(h.tiles() == near);
  CHECK_THROWS_WITH(h.raster(3), bvt::Contains("divide"));
}

TEST_CASE("room segmentation: two rooms joined by a door; the closed room was never seen", "[rooms][free_space]") {
  const std::vector<MapWall> walls = two_rooms_and_a_closed_one();
  FreeSpaceGrid g;
  for (const Vec2d& s : {Vec2d(2, 2), Vec2d(6, 2), Vec2d(3.2, 1.9), Vec2d(4.8, 2.0)})
    g.integrate(cast_scan(walls, s), SE2d(s.x(), s.y(), 0));
  FreeSpaceRoomSegmenter seg;
  const RoomSegmentation r = seg.run(walls, g.raster(2));
  REQUIRE(r.rooms.size() == 2);
  REQUIRE(r.doors.size() == 1);
  const Door& d = r.doors[0];
  CHECK(d.width_m == Approx(0.9).margin(0.05));
  CHECK(d.segment.midpoint().x() == Approx(4.0).margin(0.05));
  CHECK(d.segment.midpoint().y() == Approx(1.95).margin(0.05));
  CHECK(d.rooms[0] == 1);
  CHECK(d.rooms[1] == 2);
  for (const Room& room : r.rooms) {
    CHECK(room.area_m2 == Approx(16.0).margin(1.2));
    CHECK(room.door_ids == std::vector<int>{1});
    CHECK(polygon_signed_area(room.polygon) > 0);  // counter-clockwise
  }
  // Against the truth: both rooms match at IoU > 0.9; the closed room is missed.
  const RoomEvaluation ev = RoomEvaluator().run({r.rooms[0].polygon, r.rooms[1].polygon},
                                                {rect(0, 0, 4, 4), rect(4, 0, 8, 4), rect(8, 0, 12, 4)},
                                                std::vector<Vec2d>{d.segment.midpoint()}, std::vector<Vec2d>{Vec2d(4, 1.95)});
  CHECK(ev.rooms.matched == 2);
  CHECK(ev.mean_iou > 0.9);
  CHECK(ev.rooms.precision == 1.0);
  CHECK(ev.rooms.recall == Approx(2.0 / 3.0));
  CHECK(ev.doors.matched == 1);
  // The walls listed by each room: the room on the left is bounded by 1, 3, 4, 5, 6.
  auto mean_x = [](const Room& room) {
    double x = 0;
    for (const Vec2d& p : room.polygon) x += p.x();
    return x / double(room.polygon.size());
  };
  const Room& left = mean_x(r.rooms[0]) < 4 ? r.rooms[0] : r.rooms[1];
  CHECK(left.wall_ids == std::vector<int>{1, 3, 4, 5, 6});
}

TEST_CASE("room segmentation: a gap narrower than a door is closed as wall", "[rooms][free_space]") {
  std::vector<MapWall> walls = {seg_wall(1, 0, 0, 8, 0), seg_wall(2, 8, 0, 8, 4), seg_wall(3, 8, 4, 0, 4),
                                seg_wall(4, 0, 4, 0, 0), seg_wall(5, 4, 0, 4, 1.8), seg_wall(6, 4, 2.2, 4, 4)};
  const RoomSegmentation r = FreeSpaceRoomSegmenter().run(walls, all_free(0, 0, 8, 4, 0.1));
  CHECK(r.rooms.size() == 2);
  CHECK(r.doors.empty());
  REQUIRE(r.gaps.size() == 1);
  CHECK_FALSE(r.gaps[0].door);
  // Wider than door_max_m (2.5 m): open space, one room.
  walls[4] = seg_wall(5, 4, 0, 4, 0.5);
  walls[5] = seg_wall(6, 4, 3.5, 4, 4);
  const RoomSegmentation open = FreeSpaceRoomSegmenter().run(walls, all_free(0, 0, 8, 4, 0.1));
  CHECK(open.rooms.size() == 1);
  CHECK(open.doors.empty());
}

TEST_CASE("room segmentation: the strip between a thick wall's faces is not a room", "[rooms][free_space]") {
  // Two rooms, the wall between them given as its two faces 0.25 m apart; all free (worst case).
  const std::vector<MapWall> walls = {seg_wall(1, 0, 0, 8.25, 0), seg_wall(2, 8.25, 0, 8.25, 4),
                                      seg_wall(3, 8.25, 4, 0, 4), seg_wall(4, 0, 4, 0, 0),
                                      seg_wall(5, 4, 0, 4, 4), seg_wall(6, 4.25, 0, 4.25, 4)};
  const RoomSegmentation r = FreeSpaceRoomSegmenter().run(walls, all_free(0, 0, 8.3, 4, 0.1));
  CHECK(r.rooms.size() == 2);
  for (const Room& room : r.rooms) CHECK(room.area_m2 > 14.0);
  // One thick centre line gives the same two rooms.
  const std::vector<MapWall> thick = {seg_wall(1, 0, 0, 8.25, 0), seg_wall(2, 8.25, 0, 8.25, 4),
                                      seg_wall(3, 8.25, 4, 0, 4), seg_wall(4, 0, 4, 0, 0),
                                      seg_wall(5, 4.125, 0, 4.125, 4, 0.25)};
  CHECK(FreeSpaceRoomSegmenter().run(thick, all_free(0, 0, 8.3, 4, 0.1)).rooms.size() == 2);
}

TEST_CASE("room segmentation: degenerate input", "[rooms][free_space]") {
  FreeSpaceRoomSegmenter seg;
  CHECK(seg.run({}, FreeRaster{}).rooms.empty());
  // No walls, all free: one room, no doors.
  const RoomSegmentation one = seg.run({}, all_free(0, 0, 3, 3, 0.1));
  REQUIRE(one.rooms.size() == 1);
  CHECK(one.rooms[0].area_m2 == Approx(9.0).margin(0.7));
  // A wall through the origin, at an angle, with equal endpoints skipped.
  const std::vector<MapWall> diag = {seg_wall(1, -2, -2, 2, 2)};
  CHECK(seg.run(diag, all_free(-2, -2, 2, 2, 0.1)).rooms.size() == 2);
  RoomSegmentationConfig c;
  c.door_max_m = 0.1;
  CHECK_THROWS_WITH(FreeSpaceRoomSegmenter(c), bvt::Contains("door_max_m"));
  FreeRaster bad = all_free(0, 0, 1, 1, 0.1);
  bad.free.convertTo(bad.free, CV_32F);
  CHECK_THROWS_WITH(seg.run({}, bad), bvt::Contains("CV_8UC1"));
}

TEST_CASE("post-processing: free-space rooms with stable room and door ids; the wall graph without", "[rooms][free_space]") {
  const std::vector<MapWall> walls = two_rooms_and_a_closed_one();
  FreeSpaceGrid g;
  for (const Vec2d& s : {Vec2d(2, 2), Vec2d(6, 2), Vec2d(3.2, 1.9), Vec2d(4.8, 2.0)})
    g.integrate(cast_scan(walls, s), SE2d(s.x(), s.y(), 0));
  StructuralMap m;
  m.walls = walls;
  PostProcessConfig pc;
  pc.manhattan.enabled = false;
  PostProcessor post(pc);
  MapEvidence ev;
  ev.free_space = &g;
  const StructuralMap a = post.run(m, ev);
  CHECK(a.rooms_method == "free_space");
  REQUIRE(a.rooms.size() == 2);
  REQUIRE(a.doors.size() == 1);
  const StructuralMap b = post.run(m, ev);
  REQUIRE(b.rooms.size() == 2);
  CHECK(b.rooms[0].id == a.rooms[0].id);
  CHECK(b.rooms[1].id == a.rooms[1].id);
  CHECK(b.doors[0].id == a.doors[0].id);
  CHECK(b.doors[0].rooms == a.doors[0].rooms);
  // Without free space the rooms are the wall graph's faces (three closed rectangles here? the door
  // leaves the first two one face) and the map says so.
  PostProcessor graph(pc);
  const StructuralMap c = graph.run(m);
  CHECK(c.rooms_method == "wall_graph");
  CHECK(c.doors.empty());
  pc.rooms.method = RoomMethod::kFreeSpace;
  PostProcessor forced(pc);
  const StructuralMap d = forced.run(m);
  CHECK(d.rooms_method == "free_space");
  CHECK(d.rooms.empty());
}

TEST_CASE("room scores: hand cases", "[eval][rooms]") {
  RoomEvaluator ev;
  // Identical: F1 1, IoU 1.
  RoomEvaluation r = ev.run({rect(0, 0, 2, 2)}, {rect(0, 0, 2, 2)});
  CHECK(r.rooms.f1 == 1.0);
  CHECK(r.mean_iou == Approx(1.0).margin(0.02));
  // Shifted by half: IoU = 3 / 5 (a match); by one: 1 / 3 (none).
  r = ev.run({rect(0.5, 0, 2.5, 2)}, {rect(0, 0, 2, 2)});
  CHECK(r.rooms.matched == 1);
  CHECK(r.mean_iou == Approx(0.6).margin(0.02));
  r = ev.run({rect(1, 0, 3, 2)}, {rect(0, 0, 2, 2)});
  CHECK(r.rooms.matched == 0);
  CHECK(std::isnan(r.mean_iou));
  CHECK(r.rooms.f1 == 0.0);
  // Empty sets.
  r = ev.run({}, {});
  CHECK(r.rooms.f1 == 1.0);
  r = ev.run({}, {rect(0, 0, 1, 1)});
  CHECK(r.rooms.recall == 0.0);
  // A prediction inside an ignored room counts for nothing.
  r = ev.run({rect(0, 0, 2, 2), rect(5, 0, 6, 1)}, {rect(0, 0, 2, 2)}, {}, {}, {rect(4, -1, 7, 2)});
  CHECK(r.ignored == std::vector<int>{1});
  CHECK(r.rooms.predicted == 1);
  CHECK(r.rooms.precision == 1.0);
  // Doors: within 0.3 m, one to one.
  const std::vector<Vec2d> pd = {Vec2d(0, 0), Vec2d(0.1, 0), Vec2d(5, 5)}, td = {Vec2d(0.05, 0.2)};
  r = ev.run({}, {}, pd, td);
  CHECK(r.doors.matched == 1);
  CHECK(r.doors.precision == Approx(1.0 / 3.0));
  CHECK(r.doors.recall == 1.0);
  // Bad input.
  CHECK_THROWS_WITH(ev.run({{Vec2d(0, 0), Vec2d(1, 0)}}, {}), bvt::Contains("3 vertices"));
  CHECK_THROWS_WITH(ev.run({rect(0, 0, std::nan(""), 1)}, {}), bvt::Contains("not finite"));
  RoomEvalConfig c;
  c.iou_threshold = 0;
  CHECK_THROWS_WITH(RoomEvaluator(c), bvt::Contains("iou_threshold"));
}

TEST_CASE("room scores: the IoU of random rectangles against the exact IoU (oracle)", "[eval][rooms]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(0, 6), size(0.8, 4);
  RoomEvaluator ev;
  for (int trial = 0; trial < 200; ++trial) {
    const double ax = pos(rng), ay = pos(rng), aw = size(rng), ah = size(rng);
    const double bx = ax + std::uniform_real_distribution<double>(-1.5, 1.5)(rng),
                 by = ay + std::uniform_real_distribution<double>(-1.5, 1.5)(rng), bw = size(rng), bh = size(rng);
    const double ix = std::max(0.0, std::min(ax + aw, bx + bw) - std::max(ax, bx));
    const double iy = std::max(0.0, std::min(ay + ah, by + bh) - std::max(ay, by));
    const double inter = ix * iy, iou = inter / (aw * ah + bw * bh - inter);
    if (std::abs(iou - 0.5) < 0.03) continue;  // the raster's error decides too close to the threshold
    const RoomEvaluation r = ev.run({rect(ax, ay, ax + aw, ay + ah)}, {rect(bx, by, bx + bw, by + bh)});
    CHECK(r.rooms.matched == (iou >= 0.5 ? 1 : 0));
    if (r.rooms.matched) CHECK(r.mean_iou == Approx(iou).margin(0.03));
  }
}

TEST_CASE("label_polygons: the outline of each label's cells", "[rooms]") {
  cv::Mat L = cv::Mat::zeros(20, 30, CV_32S);
  L(cv::Rect(2, 3, 10, 5)).setTo(1);   // a 10 × 5 cell rectangle
  L(cv::Rect(15, 2, 10, 10)).setTo(2); // an L: 10 × 10 less a 5 × 5 corner
  L(cv::Rect(20, 7, 5, 5)).setTo(0);
  const auto polys = label_polygons(L, 3, Vec2d(1.0, -2.0), 0.1);
  REQUIRE(polys.size() == 3);
  CHECK(polygon_area(polys[0]) == Approx(50 * 0.01).epsilon(1e-9));
  // A concave corner: the 8-connected contour cuts it by one cell's diagonal (within 3 cells).
  CHECK(polygon_area(polys[1]) == Approx(75 * 0.01).margin(0.03));
  CHECK(polys[2].empty());  // label 3 has no cells
  CHECK(polygon_signed_area(polys[0]) > 0);
  // The rectangle's corners, in metres: cells u 2..11, v 3..7 from the origin (1, -2).
  double xmin = 1e9, xmax = -1e9, ymin = 1e9, ymax = -1e9;
  for (const Vec2d& p : polys[0]) {
    xmin = std::min(xmin, p.x());
    xmax = std::max(xmax, p.x());
    ymin = std::min(ymin, p.y());
    ymax = std::max(ymax, p.y());
  }
  CHECK(xmin == Approx(1.2));
  CHECK(xmax == Approx(2.2));
  CHECK(ymin == Approx(-1.7));
  CHECK(ymax == Approx(-1.2));
  CHECK_THROWS_WITH(label_polygons(cv::Mat::zeros(2, 2, CV_8U), 1, Vec2d(0, 0), 0.1), bvt::Contains("CV_32S"));
  CHECK(label_polygons(cv::Mat(), 0, Vec2d(0, 0), 0.1).empty());
}

TEST_CASE("map.json: doors, the rooms' door lists and the rooms method round-trip", "[rooms][io]") {
  StructuralMap m;
  m.walls = {seg_wall(1, 0, 0, 4, 0)};
  Room a, b;
  a.id = 3;
  a.polygon = rect(0, 0, 2, 2);
  a.area_m2 = 4;
  a.door_ids = {5};
  b.id = 4;
  b.polygon = rect(2, 0, 4, 2);
  b.area_m2 = 4;
  b.door_ids = {5};
  m.rooms = {a, b};
  Door d;
  d.id = 5;
  d.segment = Segment2d(2, 0.5, 2, 1.4);
  d.width_m = 0.9;
  d.rooms = {3, 4};
  m.doors = {d};
  m.rooms_method = "free_space";
  const StructuralMap r = map_from_json(map_to_json(m));
  CHECK(r.rooms_method == "free_space");
  REQUIRE(r.doors.size() == 1);
  CHECK(r.doors[0].id == 5);
  CHECK(r.doors[0].rooms == std::array<int, 2>{3, 4});
  CHECK(r.doors[0].width_m == Approx(0.9));
  CHECK(r.doors[0].segment.p2.y() == Approx(1.4));
  CHECK(r.rooms[1].door_ids == std::vector<int>{5});
  CHECK_THAT(map_to_svg(m), bvt::Contains("id=\"doors\""));
  nlohmann::json j = map_to_json(m);
  j["doors"][0].erase("rooms");
  CHECK_THROWS_WITH(map_from_json(j), bvt::Contains("doors[0]"));
}

TEST_CASE("room segmentation: two doorways between the same two rooms are two doors, not an open boundary",
          "[rooms][free_space]") {
  // Two 4 × 5 m rooms; the wall between them (x = 4) is only occupied cells (a wall the map lacks),
  // with two 0.7 m openings 3 m apart: narrower than split_width_m, so the flood meets in each.
  const std::vector<MapWall> outer = {seg_wall(1, 0, 0, 8, 0), seg_wall(2, 8, 0, 8, 5), seg_wall(3, 8, 5, 0, 5),
                                      seg_wall(4, 0, 5, 0, 0)};
  FreeRaster fr = all_free(0, 0, 8, 5, 0.1);
  fr.occupied = cv::Mat::zeros(fr.free.size(), CV_8UC1);
  for (int v = 0; v < fr.free.rows; ++v) {
    const double y = (v + 0.5) * 0.1;
    const bool opening = (y > 0.6 && y < 1.3) || (y > 3.6 && y < 4.3);
    if (!opening) fr.occupied.at<std::uint8_t>(v, 40) = 255;
  }
  const RoomSegmentation r = FreeSpaceRoomSegmenter().run(outer, fr);
  CHECK(r.rooms.size() == 2);
  REQUIRE(r.doors.size() == 2);
  for (const Door& d : r.doors) {
    CHECK(d.segment.midpoint().x() == Approx(4.05).margin(0.15));
    CHECK(d.width_m < 1.0);
  }
}

TEST_CASE("room segmentation: partitions meeting a corridor are junctions, not jambs of a door across it",
          "[rooms][free_space]") {
  // A 2 m corridor (y in [4, 6]) along a 12 x 10 m outline, three 4 x 4 m rooms on each side; the partitions
  // (x = 4, 8) end on the corridor walls; each room has a 0.9 m door onto the corridor.
  std::vector<MapWall> walls = {seg_wall(1, 0, 0, 12, 0), seg_wall(2, 12, 0, 12, 10), seg_wall(3, 12, 10, 0, 10),
                                seg_wall(4, 0, 10, 0, 0)};
  int id = 5;
  for (double y : {4.0, 6.0}) {
    walls.push_back(seg_wall(id++, 0, y, 1.5, y));
    walls.push_back(seg_wall(id++, 2.4, y, 5.5, y));
    walls.push_back(seg_wall(id++, 6.4, y, 9.5, y));
    walls.push_back(seg_wall(id++, 10.4, y, 12, y));
  }
  for (double x : {4.0, 8.0}) {
    walls.push_back(seg_wall(id++, x, 0, x, 4));
    walls.push_back(seg_wall(id++, x, 6, x, 10));
  }
  const FreeRaster fr = all_free(0, 0, 12, 10, 0.1);
  const RoomSegmentation r = FreeSpaceRoomSegmenter().run(walls, fr);
  CHECK(r.rooms.size() == 7);  // six rooms and the corridor, whole
  CHECK(r.doors.size() == 6);
  for (const WallGap& g : r.gaps) {  // every gap is a doorway in a corridor wall, none across the corridor
    const Vec2d m = g.segment.midpoint();
    CHECK((std::abs(m.y() - 4.0) < 0.05 || std::abs(m.y() - 6.0) < 0.05));
  }
  for (const Door& d : r.doors) CHECK(d.width_m == Approx(0.9).margin(0.05));
  // Without the junction test the partitions' ends on either side look at each other across the corridor
  // (2 m, a door's width under door_max_m): the corridor falls into pieces.
  RoomSegmentationConfig off;
  off.junction_m = 0;
  const RoomSegmentation split = FreeSpaceRoomSegmenter(off).run(walls, fr);
  int across = 0;
  for (const WallGap& g : split.gaps) across += std::abs(g.segment.midpoint().y() - 5.0) < 0.5;
  CHECK(across >= 2);
  CHECK(split.rooms.size() > 7);
  off.junction_m = -1;
  CHECK_THROWS_WITH(off.validate(), bvt::Contains("junction_m"));
}

TEST_CASE("free space: a single return still marks its cell; config bounds", "[free_space]") {
  FreeSpaceGrid g;
  const std::vector<Vec2f> one = {Vec2f(1.0f, 0.0f)};
  g.integrate(one, SE2d(0, 0, 0));
  const FreeRaster r = g.raster(1);
  REQUIRE(!r.occupied.empty());
  CHECK(cv::countNonZero(r.occupied) == 1);
  CHECK(cv::countNonZero(r.free) == 0);  // one vertex: no polygon, nothing claimed free
  FreeSpaceConfig c;
  c.cell_m = 0.01;
  c.max_range_m = 200;
  CHECK_THROWS_WITH(c.validate(), bvt::Contains("max_range_m / cell_m"));
  PipelineConfig pc;
  pc.free_space.cell_m = 0.03;  // 0.10 / 0.03 is no whole factor
  CHECK_THROWS_WITH(pc.validate(), bvt::Contains("whole multiple"));
  pc.free_space.cell_m = 0.05;
  CHECK_NOTHROW(pc.validate());
}

TEST_CASE("room scores: with no true room, a prediction inside an ignore region is left out", "[eval][rooms]") {
  const RoomEvaluation r = RoomEvaluator().run({rect(1, 1, 3, 3)}, {}, {}, {}, {rect(0, 0, 10, 10)});
  CHECK(r.ignored == std::vector<int>{0});
  CHECK(r.rooms.predicted == 0);
  CHECK(r.rooms.precision == 1.0);
}

TEST_CASE("room ids: a room that lists no wall keeps its id by position", "[rooms]") {
  RoomTracker t;
  Room a;
  a.id = 1;
  a.polygon = rect(0, 0, 4, 4);
  a.area_m2 = 16;
  Room b = a;
  b.id = 2;
  b.polygon = rect(10, 0, 13, 3);
  b.area_m2 = 9;
  std::vector<Room> first = {a, b};
  t.assign(first, 0.5);
  const int ida = first[0].id, idb = first[1].id;
  // Next output: the same rooms in the other order, slightly moved.
  Room a2 = a, b2 = b;
  a2.polygon = rect(0.1, 0, 4.1, 4);
  a2.id = 1;
  b2.id = 2;
  std::vector<Room> second = {b2, a2};
  t.assign(second, 0.5);
  REQUIRE(second.size() == 2);
  for (const Room& r : second) CHECK(r.id == (r.polygon[0].x() < 5 ? ida : idb));
  // A room elsewhere gets a fresh id.
  Room c = a;
  c.polygon = rect(30, 30, 34, 34);
  std::vector<Room> third = {c};
  t.assign(third, 0.5);
  CHECK(third[0].id > std::max(ida, idb));
}

TEST_CASE("room segmentation: a room must hold a place the sensor has been, unless require_visit is off",
          "[rooms][free_space]") {
  const std::vector<MapWall> walls = {seg_wall(1, 0, 0, 8, 0), seg_wall(2, 8, 0, 8, 4), seg_wall(3, 8, 4, 0, 4),
                                      seg_wall(4, 0, 4, 0, 0), seg_wall(5, 4, 0, 4, 4)};
  const std::vector<Vec2d> been = {Vec2d(2, 2)};
  CHECK(FreeSpaceRoomSegmenter().run(walls, all_free(0, 0, 8, 4, 0.1), been).rooms.size() == 1);
  RoomSegmentationConfig c;
  c.require_visit = false;
  CHECK(FreeSpaceRoomSegmenter(c).run(walls, all_free(0, 0, 8, 4, 0.1), been).rooms.size() == 2);
}

TEST_CASE("rooms list the doors into them, sorted; a door into no room is an error", "[rooms][doors]") {
  std::vector<Room> rooms(3);
  for (int i = 0; i < 3; ++i) rooms[std::size_t(i)].id = 10 + i;
  rooms[0].door_ids = {99};  // stale: replaced
  std::vector<Door> doors(3);
  doors[0].id = 7, doors[0].rooms = {10, 12};
  doors[1].id = 3, doors[1].rooms = {11, 12};
  doors[2].id = 5, doors[2].rooms = {10, 11};
  link_doors_to_rooms(rooms, doors);
  CHECK(rooms[0].door_ids == std::vector<int>{5, 7});
  CHECK(rooms[1].door_ids == std::vector<int>{3, 5});
  CHECK(rooms[2].door_ids == std::vector<int>{3, 7});
  doors[1].rooms = {11, 42};
  CHECK_THROWS_WITH(link_doors_to_rooms(rooms, doors), bvt::Contains("room 42"));
}

TEST_CASE("room segmentation: a person standing in a corridor does not split it; a blob on a wall still does",
          "[rooms][free_space]") {
  // A 10 × 0.8 m corridor, closed at both ends. A 0.4 m blob of occupied cells (never seen through)
  // in its middle leaves two 0.2 m passages, narrower than split_width_m: as a barrier it splits the
  // corridor in two. The same blob on a wall leaves one 0.4 m passage.
  const std::vector<MapWall> walls = {seg_wall(1, 0, 0, 10, 0), seg_wall(2, 10, 0, 10, 0.8),
                                      seg_wall(3, 10, 0.8, 0, 0.8), seg_wall(4, 0, 0.8, 0, 0)};
  auto with_blob = [](int v0, int rows) {  // v0: the blob's first row above the corridor's floor wall
    FreeRaster fr = all_free(-0.5, -0.5, 10.5, 1.3, 0.1);  // a 0.5 m rim around the corridor, unseen
    fr.free.setTo(0);
    fr.free(cv::Rect(5, 5, 100, 8)).setTo(255);  // x 0-10, y 0-0.8
    fr.occupied = cv::Mat::zeros(fr.free.size(), CV_8UC1);
    fr.occupied(cv::Rect(53, 5 + v0, 4, rows)).setTo(255);  // x 4.8-5.2
    fr.free(cv::Rect(53, 5 + v0, 4, rows)).setTo(0);
    return fr;
  };
  RoomSegmentationConfig off, on;  // on: the default
  off.obstacle_max_m = 0;
  CHECK(on.obstacle_max_m == Approx(0.6));
  const FreeRaster middle = with_blob(2, 4), on_wall = with_blob(0, 4);
  CHECK(FreeSpaceRoomSegmenter(off).run(walls, middle).rooms.size() == 2);
  const RoomSegmentation one = FreeSpaceRoomSegmenter(on).run(walls, middle);
  REQUIRE(one.rooms.size() == 1);
  CHECK(one.doors.empty());
  // Touching the wall, the blob is taken for part of it (a wall the map lacks a piece of): still a barrier.
  CHECK(FreeSpaceRoomSegmenter(off).run(walls, on_wall).rooms.size() == 2);
  CHECK(FreeSpaceRoomSegmenter(on).run(walls, on_wall).rooms.size() == 2);
  RoomSegmentationConfig small = on;
  small.obstacle_max_m = 0.3;  // the blob is larger than this: a barrier
  CHECK(FreeSpaceRoomSegmenter(small).run(walls, middle).rooms.size() == 2);
  RoomSegmentationConfig bad;
  bad.obstacle_max_m = -1;
  CHECK_THROWS_WITH(bad.validate(), bvt::Contains("obstacle_max_m"));
}

TEST_CASE("post-processing: a short wall closes a doorway at its end; the rooms list only the shown walls",
          "[rooms][free_space][short]") {
  // Two 4 × 4 m rooms; the shared wall at x = 4 is a long piece (y 0 → 2), a
  // 0.9 m doorway, then a 0.6 m jamb (y 2.9 → 3.5) too short to be shown, and
  // a 0.5 m gap to the outer wall, narrower than a door.
  std::vector<MapWall> walls = {seg_wall(1, 0, 0, 8, 0), seg_wall(2, 8, 0, 8, 4), seg_wall(3, 8, 4, 0, 4),
                                seg_wall(4, 0, 4, 0, 0), seg_wall(5, 4, 0, 4, 2.0)};
  const MapWall jamb = seg_wall(6, 4, 2.9, 4, 3.5);
  std::vector<MapWall> world = walls;
  world.push_back(jamb);
  FreeSpaceGrid g;
  for (const Vec2d& s : {Vec2d(2, 2), Vec2d(6, 2), Vec2d(3.2, 2.4), Vec2d(4.8, 2.4)})
    g.integrate(cast_scan(world, s), SE2d(s.x(), s.y(), 0));
  PostProcessConfig pc;
  pc.manhattan.enabled = false;
  MapEvidence ev;
  ev.free_space = &g;
  StructuralMap m;
  m.walls = walls;
  // Without the jamb, the doorway reaches from the long piece to the outer wall (2 m).
  const StructuralMap without = PostProcessor(pc).run(m, ev);
  REQUIRE(without.doors.size() == 1);
  CHECK(without.doors[0].width_m == Approx(2.0).margin(0.15));
  m.short_walls = {jamb};
  const StructuralMap with = PostProcessor(pc).run(m, ev);
  CHECK(with.walls.size() == walls.size());
  REQUIRE(with.rooms.size() == 2);
  REQUIRE(with.doors.size() == 1);
  CHECK(with.doors[0].width_m == Approx(0.9).margin(0.1));
  CHECK(with.doors[0].segment.midpoint().y() == Approx(2.45).margin(0.1));
  for (const Room& r : with.rooms) {
    CHECK(r.area_m2 == Approx(16.0).margin(1.5));
    CHECK(std::find(r.wall_ids.begin(), r.wall_ids.end(), 6) == r.wall_ids.end());
    CHECK(std::find(r.wall_ids.begin(), r.wall_ids.end(), 5) != r.wall_ids.end());
  }
}

namespace {
// A free raster over [-0.5, 8.5] × [-0.5, 4.5] at 0.1 m: `free_box` cells free, the rest closed.
FreeRaster boxes_free(const std::vector<std::array<double, 4>>& free_boxes, const std::vector<std::array<double, 4>>& closed = {}) {
  FreeRaster fr;
  fr.cell_m = 0.1;
  fr.origin_m = Vec2d(-0.5, -0.5);
  fr.free = cv::Mat::zeros(50, 90, CV_8UC1);
  auto paint = [&](const std::array<double, 4>& b, int value) {
    for (int v = 0; v < fr.free.rows; ++v)
      for (int u = 0; u < fr.free.cols; ++u) {
        const double x = -0.5 + (u + 0.5) * 0.1, y = -0.5 + (v + 0.5) * 0.1;
        if (x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3]) fr.free.at<std::uint8_t>(v, u) = std::uint8_t(value);
      }
  };
  for (const auto& b : free_boxes) paint(b, 255);
  for (const auto& b : closed) paint(b, 0);
  return fr;
}
RoomSegmentationConfig voronoi() {
  RoomSegmentationConfig c;
  c.regions = RoomRegions::kVoronoi;
  return c;
}
}  // namespace

TEST_CASE("room segmentation, Voronoi: a 1.2 m passage between two rooms with no wall in the map is a door",
          "[rooms][voronoi]") {
  // Two 4 × 4 m rooms, the closed cells between them (x 3.9–4.1) open over y 1.4–2.6: the map has no wall
  // there, only the free space narrows. The flood (passages under 0.9 m) sees one room; the Voronoi
  // graph is narrowest in the passage and widens into both rooms.
  const FreeRaster fr = boxes_free({{0, 0, 8, 4}}, {{3.9, 0, 4.1, 1.4}, {3.9, 2.6, 4.1, 4}});
  const RoomSegmentation flood = FreeSpaceRoomSegmenter().run(std::vector<MapWall>{}, fr);
  CHECK(flood.rooms.size() == 1);
  const RoomSegmentation r = FreeSpaceRoomSegmenter(voronoi()).run(std::vector<MapWall>{}, fr);
  REQUIRE(r.rooms.size() == 2);
  REQUIRE(r.doors.size() == 1);
  const Door& d = r.doors[0];
  CHECK(d.segment.midpoint().x() == Approx(4.0).margin(0.15));
  CHECK(d.segment.midpoint().y() == Approx(2.0).margin(0.15));
  CHECK(d.width_m == Approx(1.2).margin(0.2));
  for (const Room& room : r.rooms) CHECK(room.area_m2 == Approx(16.0).margin(1.5));
}

TEST_CASE("room segmentation, Voronoi: a corridor of one width, an L-shaped room and a corner are not cut",
          "[rooms][voronoi]") {
  // A 1.2 m corridor 8 m long: the graph never widens, so no critical point.
  CHECK(FreeSpaceRoomSegmenter(voronoi()).run(std::vector<MapWall>{}, boxes_free({{0, 1.4, 8, 2.6}})).rooms.size() == 1);
  // An L of two 2 m wide arms: the graph turns at the corner without narrowing (no cut across it).
  const RoomSegmentation l = FreeSpaceRoomSegmenter(voronoi()).run(std::vector<MapWall>{}, boxes_free({{0, 0, 8, 2}, {0, 0, 2, 4}}));
  CHECK(l.rooms.size() == 1);
  CHECK(l.doors.empty());
  // A plain room: its graph branches into the four corners (not opposite closed cells): one room.
  CHECK(FreeSpaceRoomSegmenter(voronoi()).run(std::vector<MapWall>{}, boxes_free({{0, 0, 4, 4}})).rooms.size() == 1);
}

TEST_CASE("room segmentation, Voronoi: a region under min_room_area_m2 joins the room across its cut",
          "[rooms][voronoi]") {
  // A 4 × 4 m room and a 1 × 1 m alcove off it through a 0.6 m opening (jambs at x 4–4.1): the graph
  // narrows in the opening and widens on both sides, so it is cut there. With min_room_area_m2 0.5 the
  // alcove is a room behind a door; with 1.5 it is too small and joins the room.
  const FreeRaster fr = boxes_free({{0, 0, 4, 4}, {4, 1.5, 5.1, 2.5}}, {{4, 1.5, 4.1, 1.7}, {4, 2.3, 4.1, 2.5}});
  RoomSegmentationConfig c = voronoi();
  c.min_room_area_m2 = 0.5;
  const RoomSegmentation apart = FreeSpaceRoomSegmenter(c).run(std::vector<MapWall>{}, fr);
  REQUIRE(apart.rooms.size() == 2);
  REQUIRE(apart.doors.size() == 1);
  CHECK(apart.doors[0].segment.midpoint().x() == Approx(4.05).margin(0.15));
  c.min_room_area_m2 = 1.5;
  const RoomSegmentation joined = FreeSpaceRoomSegmenter(c).run(std::vector<MapWall>{}, fr);
  REQUIRE(joined.rooms.size() == 1);
  CHECK(joined.doors.empty());
  CHECK(joined.rooms[0].area_m2 > 16.5);
}

TEST_CASE("room segmentation, Voronoi: degenerate input and bad parameters", "[rooms][voronoi]") {
  FreeSpaceRoomSegmenter seg(voronoi());
  CHECK(seg.run(std::vector<MapWall>{}, FreeRaster{}).rooms.empty());
  CHECK(seg.run(std::vector<MapWall>{}, boxes_free({})).rooms.empty());  // nothing free
  FreeRaster all = boxes_free({{-1, -1, 9, 5}});                          // nothing closed
  CHECK(seg.run(std::vector<MapWall>{}, all).rooms.size() == 1);
  RoomSegmentationConfig c = voronoi();
  c.voronoi_min_angle_rad = 1.0;
  CHECK_THROWS_WITH(FreeSpaceRoomSegmenter(c), Catch::Contains("voronoi_min_angle_rad"));
  c = voronoi();
  c.voronoi_reach_m = 0;
  CHECK_THROWS_WITH(FreeSpaceRoomSegmenter(c), Catch::Contains("voronoi_reach_m"));
  c = voronoi();
  c.voronoi_widening_m = -1;
  CHECK_THROWS_WITH(FreeSpaceRoomSegmenter(c), Catch::Contains("voronoi_widening_m"));
  c = voronoi();
  c.regions = static_cast<RoomRegions>(7);
  CHECK_THROWS_WITH(FreeSpaceRoomSegmenter(c), Catch::Contains("regions"));
}

TEST_CASE("room segmentation, flood and Voronoi: the cuts close the passage, then the flood splits the rooms",
          "[rooms][voronoi]") {
  RoomSegmentationConfig c;
  c.regions = RoomRegions::kFloodAndVoronoi;
  // The 1.2 m passage of the first Voronoi case: the flood alone sees one room, the cut makes it two,
  // and the cut is the door between them.
  const FreeRaster fr = boxes_free({{0, 0, 8, 4}}, {{3.9, 0, 4.1, 1.4}, {3.9, 2.6, 4.1, 4}});
  const RoomSegmentation r = FreeSpaceRoomSegmenter(c).run(std::vector<MapWall>{}, fr);
  REQUIRE(r.rooms.size() == 2);
  REQUIRE(r.doors.size() == 1);
  CHECK(r.doors[0].segment.midpoint().x() == Approx(4.0).margin(0.15));
  CHECK(r.doors[0].width_m == Approx(1.2).margin(0.2));
  CHECK(r.rooms[0].id != r.rooms[1].id);
  // No critical point in a plain room or a corridor: the flood's answer stands.
  CHECK(FreeSpaceRoomSegmenter(c).run(std::vector<MapWall>{}, boxes_free({{0, 0, 4, 4}})).rooms.size() == 1);
  CHECK(FreeSpaceRoomSegmenter(c).run(std::vector<MapWall>{}, boxes_free({{0, 1.4, 8, 2.6}})).rooms.size() == 1);
}
