#include "engine/partition/patch_merging.h"

#include <algorithm>
#include <map>
#include <numeric>

namespace fracrecon::partition {

int CompactPatchIds(std::vector<int>& face_patch) {
  std::map<int, int> remap;
  for (int& p : face_patch) {
    auto [it, inserted] = remap.emplace(p, static_cast<int>(remap.size()));
    p = it->second;
  }
  return static_cast<int>(remap.size());
}

int MergeSmallPatches(const Mesh& mesh, const FaceNeighbours& neighbours, const Eigen::VectorXd& face_areas,
                      std::vector<int>& face_patch, const PatchMergingOptions& options) {
  int count = CompactPatchIds(face_patch);
  const int nf = mesh.TriangleCount();
  // Union-find over patch ids: merging is relabelling the root.
  std::vector<int> parent(static_cast<size_t>(count));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int p) {
    while (parent[static_cast<size_t>(p)] != p) {
      parent[static_cast<size_t>(p)] = parent[static_cast<size_t>(parent[static_cast<size_t>(p)])];
      p = parent[static_cast<size_t>(p)];
    }
    return p;
  };
  std::vector<double> area(static_cast<size_t>(count), 0.0);
  for (int f = 0; f < nf; ++f) area[static_cast<size_t>(face_patch[static_cast<size_t>(f)])] += face_areas(f);
  // Boundary lengths between patches, recomputed per round (rounds are few:
  // each merges every small patch once).
  for (int round = 0; round < 20; ++round) {
    std::map<std::pair<int, int>, double> shared;
    for (int f = 0; f < nf; ++f) {
      const int pf = find(face_patch[static_cast<size_t>(f)]);
      for (int e = 0; e < 3; ++e) {
        const int g = neighbours(f, e);
        if (g < 0) continue;
        const int pg = find(face_patch[static_cast<size_t>(g)]);
        if (pg == pf) continue;
        const double len =
            (mesh.vertices.row(mesh.triangles(f, e)) - mesh.vertices.row(mesh.triangles(f, (e + 1) % 3))).norm();
        shared[{pf, pg}] += len;  // each edge seen from both sides: symmetric
      }
    }
    std::vector<int> small;
    for (int p = 0; p < count; ++p) {
      if (find(p) == p && area[static_cast<size_t>(p)] < options.min_patch_area_mm2) small.push_back(p);
    }
    if (small.empty()) break;
    std::stable_sort(small.begin(), small.end(),
                     [&](int a, int b) { return area[static_cast<size_t>(a)] < area[static_cast<size_t>(b)]; });
    bool merged = false;
    for (int p : small) {
      const int rp = find(p);
      if (rp != p || area[static_cast<size_t>(rp)] >= options.min_patch_area_mm2) continue;
      int best = -1;
      double best_len = 0.0;
      for (auto it = shared.lower_bound({p, -1}); it != shared.end() && it->first.first == p; ++it) {
        const int q = find(it->first.second);
        if (q == rp) continue;
        if (it->second > best_len) {
          best_len = it->second;
          best = q;
        }
      }
      if (best < 0) continue;
      parent[static_cast<size_t>(rp)] = best;
      area[static_cast<size_t>(best)] += area[static_cast<size_t>(rp)];
      merged = true;
    }
    if (!merged) break;
  }
  for (int& p : face_patch) p = find(p);
  return CompactPatchIds(face_patch);
}

}  // namespace fracrecon::partition
