#include "engine/partition/ridge_detection.h"

#include <algorithm>
#include <queue>

namespace fracrecon::partition {

RidgeMap DetectRidges(const Mesh& mesh, const surface::Curvature& curvature, const RidgeOptions& options) {
  const int nv = mesh.VertexCount();
  RidgeMap out;
  out.vertex_ridge.assign(static_cast<size_t>(nv), 0);
  out.strength = Eigen::VectorXd::Zero(nv);
  if (curvature.k1.size() != nv) return out;
  for (int v = 0; v < nv; ++v) {
    out.strength(v) = options.include_valleys ? std::max(curvature.k1(v), -curvature.k2(v)) : curvature.k1(v);
  }
  // Vertex adjacency from the triangles (both directions of every edge).
  std::vector<std::vector<int>> adj(static_cast<size_t>(nv));
  for (int f = 0; f < mesh.TriangleCount(); ++f) {
    for (int e = 0; e < 3; ++e) {
      const int a = mesh.triangles(f, e), b = mesh.triangles(f, (e + 1) % 3);
      adj[static_cast<size_t>(a)].push_back(b);
      adj[static_cast<size_t>(b)].push_back(a);
    }
  }
  // Hysteresis thresholding: flood from strong vertices through candidates,
  // as in Canny edge linking, so a ridge is kept along its whole length even
  // where it weakens, while isolated weak bumps are dropped.
  const double weak = options.min_curvature_per_mm;
  const double strong = weak * std::max(1.0, options.strong_factor);
  std::queue<int> queue;
  for (int v = 0; v < nv; ++v) {
    if (out.strength(v) >= strong) {
      out.vertex_ridge[static_cast<size_t>(v)] = 1;
      queue.push(v);
    }
  }
  while (!queue.empty()) {
    const int v = queue.front();
    queue.pop();
    for (int w : adj[static_cast<size_t>(v)]) {
      if (out.vertex_ridge[static_cast<size_t>(w)] == 0 && out.strength(w) >= weak) {
        out.vertex_ridge[static_cast<size_t>(w)] = 1;
        queue.push(w);
      }
    }
  }
  out.ridge_vertices = static_cast<int>(std::count(out.vertex_ridge.begin(), out.vertex_ridge.end(), 1));
  return out;
}

}  // namespace fracrecon::partition
