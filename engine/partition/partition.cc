#include "engine/partition/partition.h"

#include <algorithm>
#include <chrono>

namespace fracrecon::partition {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

double MeanEdgeLength(const Mesh& mesh) {
  const int nf = mesh.TriangleCount();
  if (nf == 0) return 0.0;
  double sum = 0.0;
  for (int f = 0; f < nf; ++f) {
    for (int e = 0; e < 3; ++e) {
      sum += (mesh.vertices.row(mesh.triangles(f, e)) - mesh.vertices.row(mesh.triangles(f, (e + 1) % 3))).norm();
    }
  }
  return sum / (3.0 * nf);
}

Result<SurfacePartition> PartitionSurface(const Mesh& mesh, const PartitionOptions& options,
                                          const Progress& progress) {
  const int nv = mesh.VertexCount(), nf = mesh.TriangleCount();
  if (nf == 0 || nv == 0) return MakeError(ErrorCode::kInvalidArgument, "partition: empty mesh");
  if (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= nv) {
    return MakeError(ErrorCode::kInvalidArgument, "partition: triangle index out of range");
  }
  if (options.ridge_corners_per_face < 1 || options.ridge_corners_per_face > 3) {
    return MakeError(ErrorCode::kInvalidArgument, "partition: ridge_corners_per_face must be 1..3");
  }
  if (!(options.curvature_radius_edges >= 0.0 && options.curvature_radius_edges <= 10.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "partition: curvature_radius_edges must be in [0, 10]");
  }
  SurfacePartition out;
  auto t0 = std::chrono::steady_clock::now();
  out.mean_edge_mm = MeanEdgeLength(mesh);
  surface::CurvatureOptions curvature = options.curvature;
  curvature.radius_mm = std::max(curvature.radius_mm, options.curvature_radius_edges * out.mean_edge_mm);
  out.curvature_radius_mm = curvature.radius_mm;
  FRACRECON_ASSIGN_OR_RETURN(out.curvature, surface::ComputeCurvature(mesh, curvature, progress.Sub(0.0, 0.7)));
  out.timings_s.emplace_back("curvature", Seconds(t0));
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("partition"));

  t0 = std::chrono::steady_clock::now();
  const RidgeMap ridges = DetectRidges(mesh, out.curvature, options.ridges);
  out.vertex_ridge = ridges.vertex_ridge;
  out.face_ridge.assign(static_cast<size_t>(nf), 0);
  for (int f = 0; f < nf; ++f) {
    int corners = 0;
    for (int c = 0; c < 3; ++c) corners += out.vertex_ridge[static_cast<size_t>(mesh.triangles(f, c))];
    out.face_ridge[static_cast<size_t>(f)] = corners >= options.ridge_corners_per_face ? 1 : 0;
  }
  out.timings_s.emplace_back("ridges", Seconds(t0));
  progress.Report(0.8, "partition: ridges");

  t0 = std::chrono::steady_clock::now();
  const FaceNeighbours neighbours = ComputeFaceNeighbours(mesh);
  const Vertices normals = FaceNormals(mesh);
  out.face_patch = GrowPatches(mesh, neighbours, normals, out.face_ridge, options.growing);
  out.patches_before_merge = CompactPatchIds(out.face_patch);
  const Eigen::VectorXd areas = FaceAreas(mesh);
  out.patch_count = MergeSmallPatches(mesh, neighbours, areas, out.face_patch, options.merging);
  out.timings_s.emplace_back("growing", Seconds(t0));

  out.patch_area_mm2.assign(static_cast<size_t>(out.patch_count), 0.0);
  out.patch_normal = Vertices::Zero(out.patch_count, 3);
  for (int f = 0; f < nf; ++f) {
    const int p = out.face_patch[static_cast<size_t>(f)];
    out.patch_area_mm2[static_cast<size_t>(p)] += areas(f);
    out.patch_normal.row(p) += areas(f) * normals.row(f);
  }
  for (int p = 0; p < out.patch_count; ++p) {
    const double n = out.patch_normal.row(p).norm();
    if (n > 0) out.patch_normal.row(p) /= n;
  }
  progress.Report(1.0, "partition");
  return out;
}

}  // namespace fracrecon::partition
