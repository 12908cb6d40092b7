// The classic detectors: Hough, LSD, DBSCAN-aided RANSAC and the
// envelope merge. Each detector is built from its config and called on numpy
// arrays; the result is a dict of new numpy arrays (copies of the C++ result,
// see _detections_to_dict) that python/bevstruct/detect.py wraps in a dataclass.
#include <pybind11/eigen.h>

#include "bevstruct/detect/detect.hpp"
#include "common.hpp"

namespace py = pybind11;
using namespace bevstruct;

namespace bevstruct::py_detail {
/// Writes segment s as row i (x1 y1 x2 y2) of an (N, 4) float64 array.
static void put_segment(py::array_t<double>& a, py::ssize_t i, const Segment2d& s) {
  double* r = a.mutable_data(i, 0);
  r[0] = s.p1.x();
  r[1] = s.p1.y();
  r[2] = s.p2.x();
  r[3] = s.p2.y();
}

/// Detections → dict of numpy arrays (all copies):
///   walls (N, 4) float64 x1 y1 x2 y2 [m], wall_scores (N,), wall_thickness_m (N,) (NaN = unknown),
///   wall_support (N,) int32, columns (M, 3) cx cy r [m], column_scores (M,),
///   pixel_segments (K, 4) u1 v1 u2 v2 [px], point_labels (P,) int32, crop (x, y, w, h).
py::dict detections_to_dict(const Detections& d) {
  const auto nw = py::ssize_t(d.walls.size()), nc = py::ssize_t(d.columns.size());
  py::array_t<double> walls({nw, py::ssize_t(4)}), scores(nw), thick(nw);
  py::array_t<std::int32_t> support(nw);
  for (py::ssize_t i = 0; i < nw; ++i) {
    const auto& w = d.walls[std::size_t(i)];
    put_segment(walls, i, w.segment);
    scores.mutable_at(i) = w.score;
    thick.mutable_at(i) = w.thickness_m;
    support.mutable_at(i) = w.support;
  }
  py::array_t<double> cols({nc, py::ssize_t(3)}), cscores(nc);
  for (py::ssize_t i = 0; i < nc; ++i) {
    const auto& c = d.columns[std::size_t(i)];
    double* r = cols.mutable_data(i, 0);
    r[0] = c.center_m.x();
    r[1] = c.center_m.y();
    r[2] = c.radius_m;
    cscores.mutable_at(i) = c.score;
  }
  const auto np = py::ssize_t(d.raw.pixel_segments.size());
  py::array_t<double> px({np, py::ssize_t(4)});
  for (py::ssize_t i = 0; i < np; ++i) put_segment(px, i, d.raw.pixel_segments[std::size_t(i)]);
  py::array_t<std::int32_t> labels(py::ssize_t(d.raw.point_labels.size()));
  std::copy(d.raw.point_labels.begin(), d.raw.point_labels.end(), labels.mutable_data());
  py::dict out;
  out["walls"] = walls;
  out["wall_scores"] = scores;
  out["wall_thickness_m"] = thick;
  out["wall_support"] = support;
  out["columns"] = cols;
  out["column_scores"] = cscores;
  out["pixel_segments"] = px;
  out["point_labels"] = labels;
  out["crop"] = py::make_tuple(d.raw.crop.x, d.raw.crop.y, d.raw.crop.width, d.raw.crop.height);
  return out;
}
}  // namespace bevstruct::py_detail

namespace {

template <class D, class Cls>
void def_detector_methods(Cls& cls) {
  cls.def_property_readonly("config", &D::config)
      .def_property_readonly_static("name", [](py::object) { return D::name(); })
      .def(
          "run", [](D& d, py::object points, py::object image, py::object grid) { return py_detail::run_detector(d, points, image, grid); },
          py::arg("points") = py::none(), py::arg("image") = py::none(), py::arg("grid") = py::none(),
          "Run on one frame. points: (N, 2) float metres, sensor frame (float32 C-contiguous is used in place; "
          "float64 is converted once). image: (H, W) uint8 BEV (255 = occupied; used in place when C-contiguous), "
          "with its BevGrid `grid` (required with image). Returns a dict of new numpy arrays: walls (N, 4) "
          "x1 y1 x2 y2 [m], wall_scores, wall_thickness_m (NaN = unknown), wall_support, columns (M, 3) cx cy r "
          "[m], column_scores, pixel_segments (K, 4) u1 v1 u2 v2 [px], point_labels (P,), crop (x, y, w, h).");
}

}  // namespace

void define_detect(py::module_& m) {
  // DbscanConfig may also be bound by the clustering bindings; bind it once.
  if (!py::detail::get_type_info(typeid(DbscanConfig))) {
    py::class_<DbscanConfig>(m, "DbscanConfig", "DBSCAN parameters (scikit-learn meaning).")
        .def(py::init<>())
        .def(py::init([](double eps, int min_samples) { return DbscanConfig{eps, min_samples}; }), py::arg("eps"),
             py::arg("min_samples"))
        .def_readwrite("eps", &DbscanConfig::eps, "neighbourhood radius [m], > 0")
        .def_readwrite("min_samples", &DbscanConfig::min_samples, "neighbours (self included) of a core point, >= 1")
        .def("validate", &DbscanConfig::validate);
  }

  py::class_<EnvelopeMergeConfig>(m, "EnvelopeMergeConfig",
                                  "Merge of the faces / parallel lines of one wall band into its centre line.")
      .def(py::init<>())
      .def_readwrite("max_thickness_m", &EnvelopeMergeConfig::max_thickness_m, "widest merged band [m]")
      .def_readwrite("max_angle_rad", &EnvelopeMergeConfig::max_angle_rad, "largest angle between members [rad]")
      .def_readwrite("min_overlap", &EnvelopeMergeConfig::min_overlap,
                     "overlap (fraction of the shorter member) for two members to pair")
      .def_readwrite("member_width_m", &EnvelopeMergeConfig::member_width_m, "width one primitive stands for [m]")
      .def_readwrite("angle_slack_m", &EnvelopeMergeConfig::angle_slack_m,
                     "end deviation that widens the angle bound of short members [m]")
      .def_readwrite("max_gap_m", &EnvelopeMergeConfig::max_gap_m, "largest gap between joined fragments [m]")
      .def_readwrite("oriented_edges", &EnvelopeMergeConfig::oriented_edges,
                     "members are oriented edges (LSD): opposite directions are opposite faces")
      .def("validate", &EnvelopeMergeConfig::validate);

  m.def(
      "merge_envelopes",
      [](py::handle segments, const EnvelopeMergeConfig& cfg) {
        auto a = py_detail::float_matrix<double>(segments, "segments", 4, 4);  // one float64 copy unless float64 C
        std::vector<Segment2d> segs;
        segs.reserve(std::size_t(a.shape(0)));
        for (py::ssize_t i = 0; i < a.shape(0); ++i) segs.emplace_back(a.at(i, 0), a.at(i, 1), a.at(i, 2), a.at(i, 3));
        EnvelopeMerger merger(cfg);
        const auto out = merger.run(segs);
        const auto n = py::ssize_t(out.size());
        py::array_t<double> walls({n, py::ssize_t(4)}), thick(n);
        py::array_t<std::int32_t> members(n);
        for (py::ssize_t i = 0; i < n; ++i) {
          const auto& w = out[std::size_t(i)];
          py_detail::put_segment(walls, i, w.segment);
          thick.mutable_at(i) = w.thickness_m;
          members.mutable_at(i) = w.members;
        }
        return py::make_tuple(walls, thick, members);
      },
      py::arg("segments"), py::arg("config") = EnvelopeMergeConfig{},
      "(N, 4) segments x1 y1 x2 y2 [m] -> (walls (M, 4), thickness_m (M,), members (M,)), new arrays.");

  py::enum_<HoughPreprocess>(m, "HoughPreprocess", "Optional pre-processing of the binary BEV before Hough.")
      .value("kNone", HoughPreprocess::kNone)
      .value("kEdges", HoughPreprocess::kEdges)
      .value("kThin", HoughPreprocess::kThin);

  py::class_<detail::ImageColumnConfig>(m, "ImageColumnConfig",
                                        "Compact-blob columns of the Hough/LSD detectors (detect/detail/image_common.hpp).")
      .def(py::init<>())
      .def_readwrite("enabled", &detail::ImageColumnConfig::enabled, "emit small compact occupied blobs as columns")
      .def_readwrite("max_radius_m", &detail::ImageColumnConfig::max_radius_m,
                     "a blob whose larger side is <= 2 max_radius_m is a column [m]")
      .def_readwrite("min_pixels", &detail::ImageColumnConfig::min_pixels, "fewer occupied pixels = noise");

  py::class_<HoughConfig>(m, "HoughConfig", "Parameters of HoughDetector (see detect/hough.hpp).")
      .def(py::init<>())
      .def_readwrite("rho_px", &HoughConfig::rho_px, "accumulator distance resolution [px]")
      .def_readwrite("theta_rad", &HoughConfig::theta_rad, "accumulator angle resolution [rad]")
      .def_readwrite("threshold", &HoughConfig::threshold, "votes a line needs")
      .def_readwrite("min_length_m", &HoughConfig::min_length_m, "shortest raw Hough segment [m]")
      .def_readwrite("max_gap_m", &HoughConfig::max_gap_m, "largest gap bridged along a raw segment [m]")
      .def_readwrite("preprocess", &HoughConfig::preprocess, "kNone, kEdges or kThin")
      .def_readwrite("crop_margin_px", &HoughConfig::crop_margin_px, "margin around the occupied bounds [px]")
      .def_readwrite("merge", &HoughConfig::merge, "envelope merge (member_width_m is set to 1 px)")
      .def_readwrite("refine", &HoughConfig::refine, "TLS refit of merged walls on their band pixels")
      .def_readwrite("min_wall_length_m", &HoughConfig::min_wall_length_m, "shortest reported wall [m]")
      .def_readwrite("columns", &HoughConfig::columns, "compact blobs -> columns; walls inside them dropped")
      .def("validate", &HoughConfig::validate);

  py::class_<LsdConfig>(m, "LsdConfig", "Parameters of LsdDetector (see detect/lsd.hpp).")
      .def(py::init<>())
      .def_readwrite("scale", &LsdConfig::scale, "image scale before detection, (0, 1]")
      .def_readwrite("sigma_scale", &LsdConfig::sigma_scale, "Gaussian sigma = sigma_scale / scale")
      .def_readwrite("quant", &LsdConfig::quant, "bound on the gradient quantisation error")
      .def_readwrite("angle_tolerance_rad", &LsdConfig::angle_tolerance_rad, "gradient angle tolerance [rad]")
      .def_readwrite("log_eps", &LsdConfig::log_eps, "detection threshold -log10(NFA) (LSD_REFINE_ADV only)")
      .def_readwrite("density_th", &LsdConfig::density_th, "minimal density of aligned points in the rectangle")
      .def_readwrite("n_bins", &LsdConfig::n_bins, "bins of the gradient-modulus pseudo-ordering")
      .def_readwrite("dilate_px", &LsdConfig::dilate_px, "square dilation radius before LSD [px] (joins sparse dots)")
      .def_readwrite("use_crop", &LsdConfig::use_crop, "run on the occupied crop (True) or the full image")
      .def_readwrite("crop_margin_px", &LsdConfig::crop_margin_px, "margin around the occupied bounds [px]")
      .def_readwrite("min_length_m", &LsdConfig::min_length_m, "shortest raw LSD segment kept [m]")
      .def_readwrite("merge", &LsdConfig::merge, "envelope merge of the two faces")
      .def_readwrite("refine", &LsdConfig::refine, "TLS refit of merged walls on their band pixels")
      .def_readwrite("min_wall_length_m", &LsdConfig::min_wall_length_m, "shortest reported wall [m]")
      .def_readwrite("columns", &LsdConfig::columns, "compact blobs -> columns; walls inside them dropped")
      .def("validate", &LsdConfig::validate);

  py::class_<RansacConfig>(m, "RansacConfig", "Parameters of RansacDetector (see detect/ransac.hpp).")
      .def(py::init<>())
      .def_readwrite("dbscan", &RansacConfig::dbscan, "clustering: eps [m], min_samples")
      .def_readwrite("use_clustering", &RansacConfig::use_clustering,
                     "False: one global sequential RANSAC on all points (baseline)")
      .def_readwrite("voxel_m", &RansacConfig::voxel_m, "voxel of the point reduction [m], 0 = off")
      .def_readwrite("inlier_threshold_m", &RansacConfig::inlier_threshold_m, "orthogonal inlier distance [m]")
      .def_readwrite("min_inliers", &RansacConfig::min_inliers, "fewest inliers of a line")
      .def_readwrite("max_iterations", &RansacConfig::max_iterations, "cap on hypotheses per line")
      .def_readwrite("confidence", &RansacConfig::confidence, "adaptive-stop confidence, (0, 1)")
      .def_readwrite("max_lines_per_cluster", &RansacConfig::max_lines_per_cluster, "cap on lines per cluster")
      .def_readwrite("max_gap_m", &RansacConfig::max_gap_m, "split inliers at gaps longer than this [m]")
      .def_readwrite("min_wall_length_m", &RansacConfig::min_wall_length_m, "shorter runs are dropped [m]")
      .def_readwrite("max_object_radius_m", &RansacConfig::max_object_radius_m,
                     "clusters whose bbox larger side is <= 2x this are small objects [m]")
      .def_readwrite("min_object_points", &RansacConfig::min_object_points, "fewest reduced points of a small object")
      .def_readwrite("fill_bin_m", &RansacConfig::fill_bin_m, "bin of the fill-ratio score [m]")
      .def_readwrite("seed", &RansacConfig::seed, "random seed")
      .def("validate", &RansacConfig::validate);

  py::class_<HoughDetector> hough(m, "HoughDetector", "Probabilistic-Hough wall detector on the binary BEV.");
  hough.def(py::init<const HoughConfig&>(), py::arg("config") = HoughConfig{});
  def_detector_methods<HoughDetector>(hough);

  py::class_<LsdDetector> lsd(m, "LsdDetector", "LSD (LSD_REFINE_STD) wall detector on the occupied crop.");
  lsd.def(py::init<const LsdConfig&>(), py::arg("config") = LsdConfig{});
  def_detector_methods<LsdDetector>(lsd);

  py::class_<RansacDetector> ransac(m, "RansacDetector", "DBSCAN-aided sequential RANSAC on the 2D points.");
  ransac.def(py::init<const RansacConfig&>(), py::arg("config") = RansacConfig{});
  def_detector_methods<RansacDetector>(ransac);
  ransac.def_property_readonly("stats", [](const RansacDetector& d) {
    const auto& s = d.stats();
    py::dict o;
    o["points_in"] = s.points_in;
    o["points_reduced"] = s.points_reduced;
    o["clusters"] = s.clusters;
    o["hypotheses"] = s.hypotheses;
    o["distance_evals"] = s.distance_evals;
    return o;
  }, "Counts of the last run.");
}
