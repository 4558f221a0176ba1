#include "engine/partition/mesh_adjacency.h"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace fracrecon::partition {

FaceNeighbours ComputeFaceNeighbours(const Mesh& mesh) {
  const int nf = mesh.TriangleCount();
  FaceNeighbours out = FaceNeighbours::Constant(nf, 3, -1);
  // Sort half-edges by their undirected key; equal keys are one edge. A sort
  // is deterministic and cheaper in memory than a hash map of 3F entries.
  struct HalfEdge {
    uint64_t key;
    int face;
    int edge;
  };
  std::vector<HalfEdge> half;
  half.reserve(static_cast<size_t>(nf) * 3);
  for (int f = 0; f < nf; ++f) {
    for (int e = 0; e < 3; ++e) {
      const auto a = static_cast<uint64_t>(mesh.triangles(f, e));
      const auto b = static_cast<uint64_t>(mesh.triangles(f, (e + 1) % 3));
      half.push_back({(std::min(a, b) << 32) | std::max(a, b), f, e});
    }
  }
  std::sort(half.begin(), half.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.key != y.key ? x.key < y.key : x.face < y.face;
  });
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    while (j < half.size() && half[j].key == half[i].key) ++j;
    if (j - i == 2) {
      out(half[i].face, half[i].edge) = half[i + 1].face;
      out(half[i + 1].face, half[i + 1].edge) = half[i].face;
    }
    i = j;
  }
  return out;
}

}  // namespace fracrecon::partition
