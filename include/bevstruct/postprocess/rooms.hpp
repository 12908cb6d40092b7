#pragma once
/// @file Rooms and the relation graph, from the map's walls.
///
/// Planar wall graph: nodes are wall endpoints (clustered within
/// `node_merge_m`), T junctions (an endpoint within `junction_tolerance_m` of
/// another wall's interior splits that wall) and proper crossings; edges are
/// the wall pieces between consecutive nodes along each wall, labelled with
/// the wall id. Dangling edges (degree-1 nodes) are pruned repeatedly.
///
/// Faces: with every node's neighbours sorted counter-clockwise, the face to
/// the left of half-edge u→v continues with v→w, w = the neighbour that comes
/// right before u in v's CCW order (the first one clockwise from u). Every
/// half-edge is on exactly one face; bounded faces come out counter-clockwise
/// (shoelace area > 0), the outer face of each component clockwise (< 0).
/// Rooms are the bounded faces with area ≥ min_room_area_m2.

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <set>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/LU>  // determinant()

#include "bevstruct/core/error.hpp"
#include "bevstruct/geometry/angles.hpp"
#include "bevstruct/geometry/segment.hpp"
#include "bevstruct/map/detail/segment_grid.hpp"
#include "bevstruct/map/structural_map.hpp"
#include "bevstruct/postprocess/room_segmentation.hpp"

namespace bevstruct {

/// How rooms are made.
///  - kAuto: from the free space when the run kept any (a pipeline over
///    scans), else from the wall graph (a map without scans);
///  - kFreeSpace: always from the free space (none without it);
///  - kWallGraph: the bounded faces of the wall graph.
enum class RoomMethod { kAuto = 0, kFreeSpace = 1, kWallGraph = 2 };

/// Parameters of room and relation extraction.
struct RoomConfig {
  bool enabled = true;                      ///< false = no rooms and no relations
  RoomMethod method = RoomMethod::kAuto;    ///< free-space segmentation or wall-graph faces
  RoomSegmentationConfig segmentation{};    ///< the free-space segmentation (room_segmentation.hpp)
  double node_merge_m = 0.30;               ///< endpoints closer than this are one graph node [m]
  double junction_tolerance_m = 0.30;       ///< endpoint → wall interior distance that makes a T junction [m]
  double min_room_area_m2 = 1.0;            ///< smaller faces are not rooms [m²]
  double parallel_tolerance_rad = deg2rad(5.0);       ///< |Δθ| for a parallel pair [rad]
  double perpendicular_tolerance_rad = deg2rad(5.0);  ///< |Δθ − π/2| for a perpendicular pair [rad]
  double relation_max_distance_m = 5.0;     ///< pairs farther apart are not related [m]
  double room_match_jaccard = 0.5;          ///< wall-set overlap that keeps a room's id between outputs, (0, 1]

  /// Throws bevstruct::Error naming the first bad field.
  void validate() const {
    BEVSTRUCT_CHECK(method == RoomMethod::kAuto || method == RoomMethod::kFreeSpace || method == RoomMethod::kWallGraph,
                    "RoomConfig.method must be kAuto, kFreeSpace or kWallGraph, got " << int(method));
    segmentation.validate();
    check_positive(node_merge_m, "RoomConfig.node_merge_m");
    check_non_negative(junction_tolerance_m, "RoomConfig.junction_tolerance_m");
    check_non_negative(min_room_area_m2, "RoomConfig.min_room_area_m2");
    BEVSTRUCT_CHECK(std::isfinite(parallel_tolerance_rad) && parallel_tolerance_rad >= 0 &&
                        parallel_tolerance_rad < kPi<double> / 4,
                    "RoomConfig.parallel_tolerance_rad must be in [0, pi/4), got " << parallel_tolerance_rad);
    BEVSTRUCT_CHECK(std::isfinite(perpendicular_tolerance_rad) && perpendicular_tolerance_rad >= 0 &&
                        perpendicular_tolerance_rad < kPi<double> / 4,
                    "RoomConfig.perpendicular_tolerance_rad must be in [0, pi/4), got " << perpendicular_tolerance_rad);
    check_non_negative(relation_max_distance_m, "RoomConfig.relation_max_distance_m");
    BEVSTRUCT_CHECK(std::isfinite(room_match_jaccard) && room_match_jaccard > 0 && room_match_jaccard <= 1,
                    "RoomConfig.room_match_jaccard must be in (0, 1], got " << room_match_jaccard);
  }
};

/// Closest distance between two closed segments [m] (0 when they cross).
inline double segment_segment_distance(const Segment2d& a, const Segment2d& b) {
  auto cross = [](const Vec2d& u, const Vec2d& v) { return u.x() * v.y() - u.y() * v.x(); };
  const Vec2d da = a.p2 - a.p1, db = b.p2 - b.p1;
  const double den = cross(da, db);
  if (std::abs(den) > 1e-15) {
    const double s = cross(b.p1 - a.p1, db) / den, t = cross(b.p1 - a.p1, da) / den;
    if (s >= 0 && s <= 1 && t >= 0 && t <= 1) return 0.0;
  }
  return std::min({point_segment_distance(a.p1, b), point_segment_distance(a.p2, b), point_segment_distance(b.p1, a),
                   point_segment_distance(b.p2, a)});
}

/// Rooms, relations and the wall → rooms back-references of one map.
struct RoomsResult {
  std::vector<Room> rooms;                       ///< ids are 1..k in face order (see RoomTracker for stable ids)
  std::vector<WallRelation> relations;
  std::vector<ColumnRelation> column_relations;
};

/// Room and relation extraction stage.
class RoomExtractor {
 public:
  RoomExtractor() = default;
  explicit RoomExtractor(const RoomConfig& cfg) : cfg_(cfg) { cfg_.validate(); }
  const RoomConfig& config() const { return cfg_; }

  /// Extracts rooms (the closed faces of the wall graph; skipped with
  /// `with_rooms == false`, when another method makes them) and relations from
  /// walls and columns (map frame).
  RoomsResult run(const std::vector<MapWall>& walls, const std::vector<MapColumn>& columns = {},
                  bool with_rooms = true) {
    RoomsResult res;
    if (!cfg_.enabled) return res;
    build_graph(walls);
    if (with_rooms) faces(walls, res);
    relations(walls, columns, res);
    return res;
  }

 private:
  // Uses its own buffer: build_graph() calls it while iterating over near_.
  int node_at(const Vec2d& p) {
    node_near_.clear();
    node_grid_.query(p - Vec2d::Constant(cfg_.node_merge_m), p + Vec2d::Constant(cfg_.node_merge_m), node_near_);
    int best = -1;
    double bd = cfg_.node_merge_m;
    for (int k : node_near_) {
      const double d = (nodes_[k] - p).norm();
      if (d <= bd) {
        bd = d;
        best = k;
      }
    }
    if (best >= 0) return best;
    nodes_.push_back(p);
    node_grid_.set(int(nodes_.size()) - 1, Segment2d(p, p));
    return int(nodes_.size()) - 1;
  }

  void build_graph(const std::vector<MapWall>& walls) {
    const int n = int(walls.size());
    nodes_.clear();
    node_grid_.reset(std::max(0.5, 2 * cfg_.node_merge_m));
    wall_grid_.reset(2.0);
    ends_.assign(n, {-1, -1});
    for (int i = 0; i < n; ++i) wall_grid_.set(i, walls[i].segment);
    for (int i = 0; i < n; ++i) {
      ends_[i].first = node_at(walls[i].segment.p1);
      ends_[i].second = node_at(walls[i].segment.p2);
    }
    // A node where non-parallel walls end sits at their lines' least-squares
    // intersection, argmin Σ (nᵢ·p − ρᵢ)², so an unclosed corner is closed
    // where the walls would meet; otherwise at the mean of the endpoints.
    {
      std::vector<Eigen::Matrix2d> A(nodes_.size(), Eigen::Matrix2d::Zero());
      std::vector<Vec2d> bsum(nodes_.size(), Vec2d::Zero()), mean(nodes_.size(), Vec2d::Zero());
      std::vector<int> cnt(nodes_.size(), 0);
      for (int i = 0; i < n; ++i) {
        const Vec2d nn = walls[i].line.normal();
        const Vec2d pts[2] = {walls[i].segment.p1, walls[i].segment.p2};
        const int ids[2] = {ends_[i].first, ends_[i].second};
        for (int e = 0; e < 2; ++e) {
          if (e == 1 && ids[1] == ids[0]) break;
          A[ids[e]] += nn * nn.transpose();
          bsum[ids[e]] += walls[i].line.rho * nn;
          mean[ids[e]] += pts[e];
          ++cnt[ids[e]];
        }
      }
      for (std::size_t k = 0; k < nodes_.size(); ++k) {
        if (cnt[k] == 0) continue;
        const Vec2d m = mean[k] / double(cnt[k]);
        Vec2d p = m;
        if (cnt[k] >= 2 && A[k].determinant() > 1e-3 * A[k].trace() * A[k].trace()) {
          const Vec2d x = A[k].ldlt().solve(bsum[k]);
          if (x.allFinite() && (x - m).norm() <= 2 * cfg_.node_merge_m) p = x;
        }
        nodes_[k] = p;
      }
      node_grid_.reset(node_grid_.cell_m());
      for (std::size_t k = 0; k < nodes_.size(); ++k) node_grid_.set(int(k), Segment2d(nodes_[k], nodes_[k]));
    }
    // Split points along each wall: (position along the wall, node).
    splits_.assign(n, {});
    for (int i = 0; i < n; ++i) {
      const PolarSegmentd& L = walls[i].line;
      splits_[i].push_back({L.project(walls[i].segment.p1), ends_[i].first});
      splits_[i].push_back({L.project(walls[i].segment.p2), ends_[i].second});
    }
    const double tol = cfg_.junction_tolerance_m;
    for (int i = 0; i < n; ++i) {
      near_.clear();
      wall_grid_.query_segment(walls[i].segment, tol + cfg_.node_merge_m, near_);
      const PolarSegmentd& L = walls[i].line;
      for (int j : near_) {
        if (j == i) continue;
        // T junction: an endpoint node of j on i's interior.
        for (int node : {ends_[j].first, ends_[j].second}) {
          if (node == ends_[i].first || node == ends_[i].second) continue;
          const Vec2d& p = nodes_[node];
          const double u = L.project(p);
          if (u > L.d1 + cfg_.node_merge_m && u < L.d2 - cfg_.node_merge_m && point_line_distance(p, L) <= tol)
            splits_[i].push_back({u, node});
        }
        // Proper crossing of the two interiors.
        if (j > i) {
          const PolarSegmentd& M = walls[j].line;
          Vec2d x;
          if (line_angle_diff(L.alpha, M.alpha) < deg2rad(1.0) || !intersect_lines(L, M, x)) continue;
          const double u = L.project(x), v = M.project(x);
          if (u > L.d1 + cfg_.node_merge_m && u < L.d2 - cfg_.node_merge_m && v > M.d1 + cfg_.node_merge_m &&
              v < M.d2 - cfg_.node_merge_m) {
            const int node = node_at(x);
            splits_[i].push_back({u, node});
            splits_[j].push_back({v, node});
          }
        }
      }
    }
    adj_.assign(nodes_.size(), {});
    edge_walls_.clear();
    for (int i = 0; i < n; ++i) {
      auto& s = splits_[i];
      std::sort(s.begin(), s.end());
      for (std::size_t k = 0; k + 1 < s.size(); ++k) {
        const int a = s[k].second, b = s[k + 1].second;
        if (a == b) continue;
        const auto key = std::minmax(a, b);
        auto it = edge_walls_.find(key);
        if (it == edge_walls_.end()) {
          edge_walls_[key] = {walls[i].id};
          adj_[a].push_back(b);
          adj_[b].push_back(a);
        } else {
          it->second.insert(walls[i].id);
        }
      }
    }
  }

  void faces(const std::vector<MapWall>&, RoomsResult& res) {
    const int nn = int(nodes_.size());
    // Prune dangling edges.
    std::vector<int> deg(nn);
    std::vector<char> dead(nn, 0);
    std::vector<int> stack;
    for (int v = 0; v < nn; ++v) {
      deg[v] = int(adj_[v].size());
      if (deg[v] <= 1) stack.push_back(v);
    }
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      if (dead[v]) continue;
      dead[v] = 1;
      for (int w : adj_[v])
        if (!dead[w] && --deg[w] <= 1) stack.push_back(w);
    }
    // CCW-sorted live neighbours.
    std::vector<std::vector<int>> nb(nn);
    for (int v = 0; v < nn; ++v) {
      if (dead[v]) continue;
      for (int w : adj_[v])
        if (!dead[w]) nb[v].push_back(w);
      const Vec2d pv = nodes_[v];
      std::sort(nb[v].begin(), nb[v].end(), [&](int a, int b) {
        const Vec2d da = nodes_[a] - pv, db = nodes_[b] - pv;
        return std::atan2(da.y(), da.x()) < std::atan2(db.y(), db.x());
      });
    }
    std::set<std::pair<int, int>> used;
    int next_id = 1;
    for (int u = 0; u < nn; ++u) {
      for (int v : nb[u]) {
        if (used.count({u, v})) continue;
        std::vector<int> cycle;
        int a = u, b = v;
        bool ok = true;
        while (!used.count({a, b})) {
          used.insert({a, b});
          cycle.push_back(a);
          const auto& l = nb[b];
          const auto it = std::find(l.begin(), l.end(), a);
          if (it == l.end()) {
            ok = false;
            break;
          }
          const std::size_t k = std::size_t(it - l.begin());
          const int w = l[(k + l.size() - 1) % l.size()];
          a = b;
          b = w;
          if (cycle.size() > std::size_t(4 * nn + 4)) {
            ok = false;
            break;
          }
        }
        if (!ok || cycle.size() < 3) continue;
        Room r;
        for (int k : cycle) r.polygon.push_back(nodes_[k]);
        r.area_m2 = polygon_signed_area(r.polygon);
        if (r.area_m2 < cfg_.min_room_area_m2 || r.area_m2 <= 0) continue;
        std::set<int> ws;
        for (std::size_t k = 0; k < cycle.size(); ++k) {
          const auto& lab = edge_walls_.at(std::minmax(cycle[k], cycle[(k + 1) % cycle.size()]));
          ws.insert(lab.begin(), lab.end());
        }
        r.wall_ids.assign(ws.begin(), ws.end());
        r.id = next_id++;
        res.rooms.push_back(std::move(r));
      }
    }
  }

  void relations(const std::vector<MapWall>& walls, const std::vector<MapColumn>& columns, RoomsResult& res) {
    const int n = int(walls.size());
    // Corners: two walls that end at one shared node.
    std::map<int, std::vector<int>> at_node;  // node → wall indices ending there
    for (int i = 0; i < n; ++i) {
      at_node[ends_[i].first].push_back(i);
      if (ends_[i].second != ends_[i].first) at_node[ends_[i].second].push_back(i);
    }
    std::set<std::pair<int, int>> corner_pairs;
    for (const auto& [node, ws] : at_node)
      for (std::size_t a = 0; a < ws.size(); ++a)
        for (std::size_t b = a + 1; b < ws.size(); ++b) {
          const MapWall& A = walls[ws[a]];
          const MapWall& B = walls[ws[b]];
          const double ang = line_angle_diff(A.line.alpha, B.line.alpha);
          if (ang <= cfg_.parallel_tolerance_rad) continue;  // collinear continuation, not a corner
          WallRelation r;
          r.wall_a = std::min(A.id, B.id);
          r.wall_b = std::max(A.id, B.id);
          if (!corner_pairs.insert({r.wall_a, r.wall_b}).second) continue;
          r.kind = RelationKind::kCorner;
          r.angle_rad = ang;
          r.distance_m = segment_segment_distance(A.segment, B.segment);
          r.point_m = nodes_[node];
          res.relations.push_back(r);
        }
    // Parallel / perpendicular pairs within the distance limit.
    for (int i = 0; i < n; ++i) {
      near_.clear();
      wall_grid_.query_segment(walls[i].segment, cfg_.relation_max_distance_m, near_);
      std::sort(near_.begin(), near_.end());
      for (int j : near_) {
        if (j <= i) continue;
        const MapWall& A = walls[i];
        const MapWall& B = walls[j];
        const double dist = segment_segment_distance(A.segment, B.segment);
        if (dist > cfg_.relation_max_distance_m) continue;
        const double ang = line_angle_diff(A.line.alpha, B.line.alpha);
        WallRelation r;
        r.wall_a = std::min(A.id, B.id);
        r.wall_b = std::max(A.id, B.id);
        r.angle_rad = ang;
        if (ang <= cfg_.parallel_tolerance_rad) {
          r.kind = RelationKind::kParallel;
          r.distance_m = point_line_distance(B.segment.midpoint(), A.line);
        } else if (std::abs(ang - kPi<double> / 2) <= cfg_.perpendicular_tolerance_rad) {
          r.kind = RelationKind::kPerpendicular;
          r.distance_m = dist;
        } else {
          continue;
        }
        res.relations.push_back(r);
      }
    }
    for (const MapColumn& c : columns) {
      ColumnRelation cr;
      cr.column = c.id;
      cr.distance_m = std::numeric_limits<double>::infinity();
      near_.clear();
      const Vec2d m = Vec2d::Constant(cfg_.relation_max_distance_m + c.radius_m);
      wall_grid_.query(c.center_m - m, c.center_m + m, near_);
      for (int j : near_) {
        const double d = point_segment_distance(c.center_m, walls[j].segment) - c.radius_m;
        if (d < cr.distance_m) {
          cr.distance_m = d;
          cr.wall = walls[j].id;
        }
      }
      if (cr.wall != 0) res.column_relations.push_back(cr);
    }
  }

  RoomConfig cfg_{};
  std::vector<Vec2d> nodes_;
  detail::SegmentGrid node_grid_, wall_grid_;
  std::vector<int> near_;
  std::vector<int> node_near_;  // node_at()'s query buffer
  std::vector<std::pair<int, int>> ends_;
  std::vector<std::vector<std::pair<double, int>>> splits_;
  std::vector<std::vector<int>> adj_;
  std::map<std::pair<int, int>, std::set<int>> edge_walls_;
};

/// Keeps room ids stable between outputs: a room keeps the id of the previous
/// room whose wall set overlaps it most (Jaccard ≥ threshold); a room with no
/// listed wall (bounded by unmapped walls only) keeps the id of the previous
/// wall-less room whose centroid lies within half the side of its area's
/// square, at an area ratio within [½, 2]. Other rooms get fresh ids; ids are
/// never reused.
class RoomTracker {
 public:
  /// Re-labels `rooms` in place (and sorts them by id); returns old id → new id.
  std::map<int, int> assign(std::vector<Room>& rooms, double min_jaccard) {
    std::map<int, int> renamed;
    std::vector<Prev> next;
    std::vector<char> taken(prev_.size(), 0);
    for (Room& r : rooms) {
      const Vec2d c = centroid(r.polygon);
      int best = -1;
      double bj = min_jaccard, bd = 0.5 * std::sqrt(std::max(0.0, r.area_m2));
      for (std::size_t k = 0; k < prev_.size(); ++k) {
        if (taken[k]) continue;
        if (r.wall_ids.empty() && prev_[k].walls.empty()) {
          const double d = (prev_[k].centroid - c).norm(), ratio = r.area_m2 / std::max(1e-9, prev_[k].area_m2);
          if (d <= bd && ratio >= 0.5 && ratio <= 2.0) {
            bd = d;
            best = int(k);
          }
          continue;
        }
        const double j = jaccard(r.wall_ids, prev_[k].walls);
        if (j >= bj) {
          bj = j;
          best = int(k);
        }
      }
      const int old = r.id;
      if (best >= 0) {
        taken[std::size_t(best)] = 1;
        r.id = prev_[std::size_t(best)].id;
      } else {
        r.id = next_id_++;
      }
      renamed[old] = r.id;
      next.push_back({r.id, r.wall_ids, c, r.area_m2});
    }
    prev_ = std::move(next);
    std::sort(rooms.begin(), rooms.end(), [](const Room& a, const Room& b) { return a.id < b.id; });
    return renamed;
  }
  void reset() {
    prev_.clear();
    next_id_ = 1;
  }

 private:
  static double jaccard(const std::vector<int>& a, const std::vector<int>& b) {
    std::size_t i = 0, j = 0, inter = 0;
    while (i < a.size() && j < b.size()) {
      if (a[i] == b[j]) {
        ++inter;
        ++i;
        ++j;
      } else if (a[i] < b[j]) {
        ++i;
      } else {
        ++j;
      }
    }
    const std::size_t uni = a.size() + b.size() - inter;
    return uni ? double(inter) / double(uni) : 0.0;
  }
  struct Prev {
    int id;
    std::vector<int> walls;
    Vec2d centroid;
    double area_m2;
  };
  static Vec2d centroid(const std::vector<Vec2d>& poly) {
    Vec2d c = Vec2d::Zero();
    for (const Vec2d& p : poly) c += p;
    return poly.empty() ? c : Vec2d(c / double(poly.size()));
  }
  std::vector<Prev> prev_;
  int next_id_ = 1;
};

/// Keeps door ids stable between outputs: a door keeps the id of the nearest
/// previous door whose midpoint lies within its width; other doors get fresh
/// ids. Ids are never reused.
class DoorTracker {
 public:
  /// Re-labels `doors` in place (and sorts them by id).
  void assign(std::vector<Door>& doors) {
    std::vector<std::pair<int, Door>> next;
    std::vector<char> taken(prev_.size(), 0);
    for (Door& d : doors) {
      int best = -1;
      double bd = d.width_m;
      for (std::size_t k = 0; k < prev_.size(); ++k) {
        if (taken[k]) continue;
        const double dist = (prev_[k].segment.midpoint() - d.segment.midpoint()).norm();
        if (dist <= bd) {
          bd = dist;
          best = int(k);
        }
      }
      if (best >= 0) {
        taken[std::size_t(best)] = 1;
        d.id = prev_[std::size_t(best)].id;
      } else {
        d.id = next_id_++;
      }
    }
    prev_ = doors;
    std::sort(doors.begin(), doors.end(), [](const Door& a, const Door& b) { return a.id < b.id; });
  }
  void reset() {
    prev_.clear();
    next_id_ = 1;
  }

 private:
  std::vector<Door> prev_;
  int next_id_ = 1;
};

/// Fills every wall's room_ids from the rooms' wall lists.
inline void link_walls_to_rooms(std::vector<MapWall>& walls, const std::vector<Room>& rooms) {
  std::map<int, std::size_t> index;
  for (std::size_t i = 0; i < walls.size(); ++i) {
    walls[i].room_ids.clear();
    index[walls[i].id] = i;
  }
  for (const Room& r : rooms)
    for (int id : r.wall_ids)
      if (auto it = index.find(id); it != index.end()) walls[it->second].room_ids.push_back(r.id);
}

}  // namespace bevstruct
