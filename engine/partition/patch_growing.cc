#include "engine/partition/patch_growing.h"

#include <cmath>
#include <numbers>
#include <queue>
#include <tuple>

namespace fracrecon::partition {

std::vector<int> GrowPatches(const Mesh& mesh, const FaceNeighbours& neighbours, const Vertices& face_normals,
                             const std::vector<uint8_t>& face_ridge, const PatchGrowingOptions& options) {
  const int nf = mesh.TriangleCount();
  std::vector<int> patch(static_cast<size_t>(nf), -1);
  const double min_dot = std::cos(options.max_dihedral_deg * std::numbers::pi / 180.0);
  int next = 0;
  // Phase 1: connected components of non-ridge faces under the dihedral bound.
  std::vector<int> stack;
  for (int seed = 0; seed < nf; ++seed) {
    if (patch[static_cast<size_t>(seed)] >= 0 || face_ridge[static_cast<size_t>(seed)] != 0) continue;
    const int id = next++;
    patch[static_cast<size_t>(seed)] = id;
    stack.assign(1, seed);
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      for (int e = 0; e < 3; ++e) {
        const int g = neighbours(f, e);
        if (g < 0 || patch[static_cast<size_t>(g)] >= 0 || face_ridge[static_cast<size_t>(g)] != 0) continue;
        if (face_normals.row(f).dot(face_normals.row(g)) < min_dot) continue;
        patch[static_cast<size_t>(g)] = id;
        stack.push_back(g);
      }
    }
  }
  // Phase 2: flood the remaining faces from assigned ones, cheapest normal
  // change first (ties by face index, so the result is deterministic).
  using Item = std::tuple<double, int, int>;  // cost, face, from
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  auto push_neighbours = [&](int f) {
    for (int e = 0; e < 3; ++e) {
      const int g = neighbours(f, e);
      if (g >= 0 && patch[static_cast<size_t>(g)] < 0) {
        queue.emplace(1.0 - face_normals.row(f).dot(face_normals.row(g)), g, f);
      }
    }
  };
  for (int f = 0; f < nf; ++f) {
    if (patch[static_cast<size_t>(f)] >= 0) push_neighbours(f);
  }
  int unassigned_scan = 0;
  while (true) {
    while (!queue.empty()) {
      const auto [cost, g, from] = queue.top();
      queue.pop();
      if (patch[static_cast<size_t>(g)] >= 0) continue;
      patch[static_cast<size_t>(g)] = patch[static_cast<size_t>(from)];
      push_neighbours(g);
    }
    // Components without a seed: start a patch at their first face.
    while (unassigned_scan < nf && patch[static_cast<size_t>(unassigned_scan)] >= 0) ++unassigned_scan;
    if (unassigned_scan >= nf) break;
    patch[static_cast<size_t>(unassigned_scan)] = next++;
    push_neighbours(unassigned_scan);
  }
  return patch;
}

}  // namespace fracrecon::partition
