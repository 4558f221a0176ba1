#include "engine/analyze/analyze.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "engine/core/fragment_motion.h"

namespace fracrecon::analyze {
namespace {

Error Invalid(std::string message) {
  return MakeError(ErrorCode::kInvalidArgument, "analyze: " + std::move(message));
}

io::FragmentStatus ToResultStatus(solve::FragmentStatus s) {
  switch (s) {
    case solve::FragmentStatus::kBase:
      return io::FragmentStatus::kBase;
    case solve::FragmentStatus::kPlaced:
      return io::FragmentStatus::kPlaced;
    case solve::FragmentStatus::kUnplaced:
      return io::FragmentStatus::kUnplaced;
  }
  return io::FragmentStatus::kUnplaced;
}

}  // namespace

std::vector<double> HistogramEdges(const AnalyzeOptions& options, double max_abs_mm) {
  const double width = options.histogram_bin_width_mm;
  const int bins = std::max(1, static_cast<int>(std::lround(options.histogram_max_mm / width)));
  std::vector<double> edges;
  edges.reserve(static_cast<size_t>(bins) + 2);
  for (int b = 0; b <= bins; ++b) edges.push_back(b * width);
  const double last = edges.back();
  edges.push_back(std::max(last + width, std::isfinite(max_abs_mm) ? max_abs_mm : last + width));
  return edges;
}

std::vector<int64_t> HistogramCounts(const Eigen::VectorXd& values, const std::vector<double>& edges) {
  if (edges.size() < 2) return {};
  std::vector<int64_t> counts(edges.size() - 1, 0);
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    const double v = std::abs(values(i));
    if (!std::isfinite(v) || v < edges.front() || v > edges.back()) continue;
    // First edge greater than v; the bin is the one before it (last bin closed).
    auto it = std::upper_bound(edges.begin(), edges.end(), v);
    size_t bin = static_cast<size_t>(it - edges.begin());
    bin = bin == 0 ? 0 : bin - 1;
    bin = std::min(bin, counts.size() - 1);
    ++counts[bin];
  }
  return counts;
}

Result<io::FragmentAreas> ClassAreas(const Mesh& mesh, const std::vector<SurfaceClass>& face_class) {
  if (!face_class.empty() && static_cast<int>(face_class.size()) != mesh.TriangleCount()) {
    return MakeError(ErrorCode::kInvalidArgument, "face_class has " + std::to_string(face_class.size()) +
                                                      " entries for " + std::to_string(mesh.TriangleCount()) +
                                                      " triangles");
  }
  const Eigen::VectorXd areas = FaceAreas(mesh);
  io::FragmentAreas out;
  out.total = areas.sum();
  if (face_class.empty()) return out;
  for (int f = 0; f < mesh.TriangleCount(); ++f) {
    switch (face_class[static_cast<size_t>(f)]) {
      case SurfaceClass::kPeriosteal:
        out.periosteal += areas(f);
        break;
      case SurfaceClass::kFracture:
        out.fracture += areas(f);
        break;
      case SurfaceClass::kArticular:
        out.articular += areas(f);
        break;
    }
  }
  return out;
}

std::string UnplacedReason(const AnalyzeFragment& fragment) {
  if (fragment.solve == nullptr) {
    if (fragment.bone == io::FragmentBone::kTibia) return "not given to the solver";
    return std::string(io::ToString(fragment.bone)) +
           ": not part of the tibial puzzle (reported for reference, not moved)";
  }
  if (fragment.solve->status != solve::FragmentStatus::kUnplaced) return {};
  return fragment.solve->why_unplaced.empty() ? "no hypothesis passed the staged test"
                                              : fragment.solve->why_unplaced;
}

Result<io::ReconstructionResult> Analyze(const AnalyzeInput& input, const AnalyzeOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  if (input.solve == nullptr) return Invalid("no solve result");
  if (!(options.histogram_bin_width_mm > 0) || !(options.histogram_max_mm > 0)) {
    return Invalid("histogram bin width and maximum must be > 0");
  }
  if (input.fragments.empty()) return Invalid("no fragments");

  io::ReconstructionResult out;
  if (!input.engine_version.empty()) out.engine_version = input.engine_version;
  out.inputs = input.inputs;
  out.global_alignment_error_mm = std::max(0.0, input.solve->global_alignment_error_mm);

  int bases = 0;
  int64_t tibial = 0, articular_fragments = 0;
  bool any_classified = false;
  double fracture_area = 0.0, max_displacement = 0.0, max_angle = 0.0;
  for (const AnalyzeFragment& in : input.fragments) {
    if (in.mesh == nullptr) return Invalid(in.id + ": no mesh");
    io::ResultFragment f;
    f.id = in.id;
    f.label = in.label;
    f.bone = in.bone;
    f.status = in.solve == nullptr ? io::FragmentStatus::kUnplaced : ToResultStatus(in.solve->status);
    if (f.status == io::FragmentStatus::kBase) {
      ++bases;
      out.base_fragment = f.id;
    }
    // The contract: base and unplaced fragments do not move.
    f.transform = f.status == io::FragmentStatus::kPlaced ? in.solve->transform : RigidTransform::Identity();

    f.volume_mm3 = std::abs(SignedVolume(*in.mesh));
    auto areas = ClassAreas(*in.mesh, in.face_class);
    if (!areas.ok()) return Invalid(in.id + ": " + areas.error().message);
    f.area_mm2 = *areas;
    if (!in.face_class.empty() && f.area_mm2.total > 0) {
      f.outer_to_total_pct =
          std::clamp((f.area_mm2.periosteal + f.area_mm2.articular) / f.area_mm2.total * 100.0, 0.0, 100.0);
    }

    const FragmentMotionMeasures motion = MeasureFragmentMotion(*in.mesh, f.transform);
    f.centroid_mm = motion.centroid_mm;
    f.displacement_mm = motion.displacement_mm;
    f.displacement_vector_mm = motion.displacement_vector_mm;
    f.angular_dislocation_deg = motion.angular_dislocation_deg;
    f.rotation_angle_deg = motion.rotation_angle_deg;

    if (in.solve != nullptr) {
      const solve::FragmentSolveResult& s = *in.solve;
      if (f.status != io::FragmentStatus::kUnplaced) {
        f.alignment_error_mm =
            std::isfinite(s.alignment_error_mm) ? std::max(0.0, s.alignment_error_mm) : 0.0;
        if (s.vertex_distances_mm.size() > 0) {
          io::AlignmentErrorHistogram h;
          const double max_abs = s.vertex_distances_mm.cwiseAbs().maxCoeff();
          h.bin_edges_mm = HistogramEdges(options, max_abs);
          h.counts = HistogramCounts(s.vertex_distances_mm, *h.bin_edges_mm);
          f.alignment_error_histogram = std::move(h);
        }
      }
      io::PointCounts points;
      points.sampled = s.sampled_points;
      points.matched = s.matched_points;
      points.unmatched = s.unmatched_points;
      f.points = points;
    }
    f.surface = "fragments/" + f.id + ".stl";
    f.reduced_surface = "reduced/" + f.id + ".stl";

    if (f.BoneOrTibia() == io::FragmentBone::kTibia) {
      ++tibial;
      fracture_area += f.area_mm2.fracture;
      if (!in.face_class.empty()) any_classified = true;
      if (f.area_mm2.articular > 0) ++articular_fragments;
      if (f.status == io::FragmentStatus::kPlaced) {
        max_displacement = std::max(max_displacement, f.displacement_mm);
        max_angle = std::max(max_angle, f.angular_dislocation_deg);
      }
    }
    out.fragments.push_back(std::move(f));
  }
  if (bases != 1) return Invalid(std::to_string(bases) + " base fragments (expected exactly one)");
  if (tibial == 0) return Invalid("no tibial fragment");

  out.severity.fragment_count = tibial;
  out.severity.total_fracture_area_mm2 = fracture_area;
  if (any_classified) out.severity.articular_fragment_count = articular_fragments;
  out.severity.max_displacement_mm = max_displacement;
  out.severity.max_angular_dislocation_deg = max_angle;

  out.timings_s = input.timings_s;
  for (const auto& [stage, seconds] : out.timings_s) {
    if (!std::isfinite(seconds) || seconds < 0) return Invalid("timings_s." + stage + " is not >= 0");
  }
  if (!out.timings_s.contains("analyze")) {
    out.timings_s["analyze"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  if (!out.timings_s.contains("total")) {
    double total = 0.0;
    for (const auto& [stage, seconds] : out.timings_s) total += seconds;
    out.timings_s["total"] = total;
  }

  // The contract's own validation, so a bad model fails here and not when written.
  auto json = io::FormatResultJson(out);
  if (!json.ok()) return Invalid(json.error().message);
  return out;
}

}  // namespace fracrecon::analyze
