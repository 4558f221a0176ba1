#include "engine/classify/intensity_profile.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace fracrecon::classify {

int ProfileOptions::SampleCount() const {
  return static_cast<int>(std::floor((end_mm - begin_mm) / step_mm + 1e-6)) + 1;
}

int ProfileOptions::ZeroIndex() const { return static_cast<int>(std::lround(-begin_mm / step_mm)); }

double LocateEdge(const Volume& ct, const Eigen::Vector3d& origin, const Eigen::Vector3d& inward, double search_mm) {
  if (!(search_mm > 0.0)) return 0.0;
  search_mm = std::min(search_mm, 3.0);
  constexpr double kStep = 0.25;
  const int half = static_cast<int>(std::ceil(search_mm / kStep - 1e-9));  // <= 12
  const int n = 2 * half + 3;  // samples at (i - half - 1) * kStep
  std::array<double, 27> hu{};
  for (int i = 0; i < n; ++i) hu[i] = SampleTrilinear(ct, origin + ((i - half - 1) * kStep) * inward);
  // Central differences at samples 1..n-2; the proximity weight makes a flat
  // or constant-gradient profile keep its origin.
  int best = -1;
  double best_score = 0.0;
  for (int i = 1; i + 1 < n; ++i) {
    const double g = hu[i + 1] - hu[i - 1];
    const double t = (i - half - 1) * kStep;
    const double score = g * (1.0 - 0.25 * std::abs(t) / (half * kStep));
    if (g > 0.0 && score > best_score) {
      best_score = score;
      best = i;
    }
  }
  if (best < 0) return 0.0;
  double t = (best - half - 1) * kStep;
  if (best > 1 && best + 2 < n) {
    const double gm = hu[best] - hu[best - 2], g0 = hu[best + 1] - hu[best - 1], gp = hu[best + 2] - hu[best];
    const double den = gm - 2.0 * g0 + gp;
    if (den < 0.0) t += std::clamp(0.5 * (gm - gp) / den, -0.5, 0.5) * kStep;
  }
  return std::clamp(t, -search_mm, search_mm);
}

FaceProfiles SampleFaceProfiles(const Mesh& mesh, const Volume& ct, const ProfileOptions& options) {
  const int nv = mesh.VertexCount(), nf = mesh.TriangleCount();
  FaceProfiles out;
  Vertices vn = mesh.normals.rows() == nv ? mesh.normals : VertexNormals(mesh);
  // One-ring smoothing of vertex normals (Jacobi passes over the face list).
  for (int pass = 0; pass < options.normal_smoothing_passes; ++pass) {
    Vertices sum = vn;
    for (int f = 0; f < nf; ++f) {
      for (int c = 0; c < 3; ++c) {
        const int v = mesh.triangles(f, c);
        sum.row(v) += vn.row(mesh.triangles(f, (c + 1) % 3)) + vn.row(mesh.triangles(f, (c + 2) % 3));
      }
    }
    for (int v = 0; v < nv; ++v) {
      const double n = sum.row(v).norm();
      if (n > 1e-12) vn.row(v) = sum.row(v) / n;
    }
  }
  const Vertices fn = FaceNormals(mesh);
  out.centroids.resize(nf, 3);
  out.normals.resize(nf, 3);
  const int samples = options.SampleCount();
  out.hu.resize(nf, samples);
  out.edge_offset_mm = Eigen::VectorXf::Zero(nf);
  const double search = options.align_to_edge ? std::clamp(options.edge_search_mm, 0.0, 3.0) : 0.0;
  tbb::parallel_for(tbb::blocked_range<int>(0, nf, 1024), [&](const tbb::blocked_range<int>& r) {
    for (int f = r.begin(); f != r.end(); ++f) {
      const Eigen::Vector3d c = (mesh.vertices.row(mesh.triangles(f, 0)) + mesh.vertices.row(mesh.triangles(f, 1)) +
                                 mesh.vertices.row(mesh.triangles(f, 2)))
                                    .transpose() /
                                3.0;
      Eigen::Vector3d n = (vn.row(mesh.triangles(f, 0)) + vn.row(mesh.triangles(f, 1)) +
                           vn.row(mesh.triangles(f, 2)))
                              .transpose();
      if (n.norm() < 1e-9) n = fn.row(f).transpose();
      if (n.norm() > 1e-12) n.normalize();
      out.centroids.row(f) = c.transpose();
      out.normals.row(f) = n.transpose();
      const double edge = LocateEdge(ct, c, -n, search);
      out.edge_offset_mm(f) = static_cast<float>(edge);
      for (int s = 0; s < samples; ++s) {
        out.hu(f, s) = static_cast<float>(SampleTrilinear(ct, c - (edge + options.DepthAt(s)) * n));
      }
    }
  });
  return out;
}

}  // namespace fracrecon::classify
