#include "engine/surface/edge_snap.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "engine/core/voxel_sampling.h"

namespace fracrecon::surface {
namespace {

// The label of the voxel nearest a world point, or 0 outside the grid.
uint16_t LabelAt(const LabelVolume& labels, const Eigen::Vector3d& world_mm) {
  const Eigen::Vector3d c = labels.geometry.WorldToIndex(world_mm);
  const Eigen::Vector3i i(static_cast<int>(std::lround(c.x())), static_cast<int>(std::lround(c.y())),
                          static_cast<int>(std::lround(c.z())));
  if ((i.array() < 0).any() || (i.array() >= labels.geometry.size.array()).any()) return 0;
  return labels.at(i.x(), i.y(), i.z());
}

enum class Outcome { kMoved, kContact, kNoEdge };

// The signed distance along the outward normal to the profile's half-level
// crossing nearest the vertex, or kNoEdge / kContact.
Outcome FindCrossing(const Eigen::Vector3d& p, const Eigen::Vector3d& normal, const Volume& ct,
                     const LabelVolume& labels, uint16_t label, const EdgeModel& edges,
                     const EdgeSnapOptions& options, double step_mm, double& shift_mm) {
  // Just outside lies another label: a contact, not an edge.
  const double voxel_mm = ct.geometry.spacing_mm.minCoeff();
  for (double t = 0.5; t <= 1.51; t += 0.5) {  // half a voxel to a voxel and a half out
    const uint16_t l = LabelAt(labels, p + t * voxel_mm * normal);
    if (l != 0 && l != label) return Outcome::kContact;
  }
  const int inner = static_cast<int>(std::ceil((options.max_shift_mm + options.reach_mm) / step_mm));
  const int outer = static_cast<int>(std::ceil(options.max_shift_mm / step_mm));
  std::vector<double> profile(static_cast<size_t>(inner + outer + 1));
  for (int s = -inner; s <= outer; ++s) profile[static_cast<size_t>(s + inner)] = SampleTrilinear(ct, p + s * step_mm * normal);
  // The peak inward of the vertex, and the lowest value deeper than it (the
  // interior behind a thin cortex; edge_level.h).
  ProfilePeak peak(edges.soft_tissue_hu);
  for (int s = 0; s >= -inner; --s) peak.Add(profile[static_cast<size_t>(s + inner)]);
  const double level = EdgeLevel(edges, peak.peak, peak.interior);
  // Outward crossings (inside >= level, next sample outward < level) within
  // max_shift_mm; the nearest to the vertex wins.
  bool found = false;
  double best = 0;
  for (int s = -outer; s < outer; ++s) {
    const double a = profile[static_cast<size_t>(s + inner)], b = profile[static_cast<size_t>(s + 1 + inner)];
    if (!(a >= level && b < level)) continue;
    const double at = (s + (a - level) / (a - b)) * step_mm;
    if (!found || std::abs(at) < std::abs(best)) best = at;
    found = true;
  }
  if (!found) return Outcome::kNoEdge;
  shift_mm = best;
  return Outcome::kMoved;
}

}  // namespace

EdgeSnapReport SnapToEdges(Mesh& mesh, const Volume& ct, const LabelVolume& labels, uint16_t label,
                           const EdgeModel& edges, const EdgeSnapOptions& options) {
  EdgeSnapReport report;
  const int nv = mesh.VertexCount();
  if (nv == 0) return report;
  if (mesh.normals.rows() != nv) mesh.normals = VertexNormals(mesh);
  const double step_mm = 0.25 * ct.geometry.spacing_mm.minCoeff();
  std::vector<double> shift(static_cast<size_t>(nv), 0.0);
  std::vector<Outcome> outcome(static_cast<size_t>(nv), Outcome::kNoEdge);
  // Vertices are independent: parallel (TBB), each writes its own slot.
  tbb::parallel_for(tbb::blocked_range<int>(0, nv), [&](const tbb::blocked_range<int>& range) {
    for (int v = range.begin(); v < range.end(); ++v) {
      const Eigen::Vector3d p = mesh.vertices.row(v).transpose();
      const Eigen::Vector3d normal = mesh.normals.row(v).transpose();
      if (!(normal.squaredNorm() > 0.5)) continue;
      double s = 0;
      outcome[static_cast<size_t>(v)] =
          FindCrossing(p, normal, ct, labels, label, edges, options, step_mm, s);
      if (outcome[static_cast<size_t>(v)] == Outcome::kMoved) shift[static_cast<size_t>(v)] = s;
    }
  });
  // Smooth the moves over the one-ring (vertices left in place count as 0,
  // so a move fades out toward a contact instead of tearing at it).
  std::vector<std::vector<int>> ring(static_cast<size_t>(nv));
  for (int f = 0; f < mesh.TriangleCount(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = mesh.triangles(f, c), b = mesh.triangles(f, (c + 1) % 3);
      ring[static_cast<size_t>(a)].push_back(b);
      ring[static_cast<size_t>(b)].push_back(a);
    }
  for (auto& r : ring) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
  }
  std::vector<double> next(shift.size());
  for (int pass = 0; pass < options.smoothing_passes; ++pass) {
    for (int v = 0; v < nv; ++v) {
      const auto& r = ring[static_cast<size_t>(v)];
      if (outcome[static_cast<size_t>(v)] == Outcome::kContact) {
        next[static_cast<size_t>(v)] = 0;
        continue;
      }
      double sum = shift[static_cast<size_t>(v)];
      for (int u : r) sum += shift[static_cast<size_t>(u)];
      next[static_cast<size_t>(v)] = sum / static_cast<double>(r.size() + 1);
    }
    shift.swap(next);
  }
  double abs_sum = 0;
  for (int v = 0; v < nv; ++v) {
    switch (outcome[static_cast<size_t>(v)]) {
      case Outcome::kMoved: ++report.moved; abs_sum += std::abs(shift[static_cast<size_t>(v)]); break;
      case Outcome::kContact: ++report.contact; break;
      case Outcome::kNoEdge: ++report.no_edge; break;
    }
    mesh.vertices.row(v) += shift[static_cast<size_t>(v)] * mesh.normals.row(v);
  }
  report.mean_abs_shift_mm = report.moved > 0 ? abs_sum / static_cast<double>(report.moved) : 0.0;
  mesh.normals = VertexNormals(mesh);
  return report;
}

}  // namespace fracrecon::surface
