#include "engine/segment/core_necks.h"

#include <algorithm>
#include <array>
#include <numeric>
#include <vector>

#include <tbb/parallel_sort.h>

namespace fracrecon::segment {
namespace {

// Union-find over the core voxels in flooding order (node = rank in that
// order). Hand-written: the merge rule needs each part's peak at the moment
// two parts meet, which a plain connected-components filter does not expose.
struct MergeTree {
  std::vector<int32_t> parent;
  std::vector<int64_t> size;

  explicit MergeTree(size_t nodes) : parent(nodes), size(nodes, 1) {
    std::iota(parent.begin(), parent.end(), 0);
  }
  int32_t Find(int32_t x) {
    while (parent[static_cast<size_t>(x)] != x) {
      parent[static_cast<size_t>(x)] = parent[static_cast<size_t>(parent[static_cast<size_t>(x)])];
      x = parent[static_cast<size_t>(x)];
    }
    return x;
  }
  // Joins `part` into `into` (both roots).
  void Join(int32_t part, int32_t into) {
    parent[static_cast<size_t>(part)] = into;
    size[static_cast<size_t>(into)] += size[static_cast<size_t>(part)];
  }
};

}  // namespace

Result<SplitCores> SplitCoresAtNecks(const Components& cores, const FloatVolume& depth,
                                     const CoreNeckOptions& options) {
  if (depth.geometry.size != cores.labels.geometry.size) {
    return MakeError(ErrorCode::kInvalidArgument, "core neck split: depth and cores differ in size");
  }
  if (!(options.fraction >= 0.0 && options.fraction < 1.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "core neck split: fraction must be in [0, 1)");
  }
  if (options.fraction == 0.0) return SplitCores{cores, {}};

  // Flooding order: deepest first, ties by index. Node n is order[n].
  struct Entry {
    float depth;
    int64_t index;
  };
  std::vector<Entry> order;
  for (size_t i = 0; i < cores.labels.voxels.size(); ++i) {
    if (cores.labels.voxels[i]) order.push_back({depth.voxels[i], static_cast<int64_t>(i)});
  }
  if (order.size() >= static_cast<size_t>(INT32_MAX)) {
    return MakeError(ErrorCode::kResourceExhausted, "core neck split: too many core voxels");
  }
  tbb::parallel_sort(order.begin(), order.end(), [](const Entry& a, const Entry& b) {
    return a.depth != b.depth ? a.depth > b.depth : a.index < b.index;
  });
  std::vector<int32_t> node_of(cores.labels.voxels.size(), -1);

  const Eigen::Vector3i n = cores.labels.geometry.size;
  const int64_t sx = 1, sy = n.x(), sz = int64_t{n.x()} * n.y();
  MergeTree tree(order.size());
  std::vector<uint8_t> contact(order.size(), 0);
  std::vector<std::pair<int32_t, int32_t>> kept_apart;  // nodes of the two parts when they met
  for (size_t k = 0; k < order.size(); ++k) {
    const int64_t v = order[k].index;
    const int i = static_cast<int>(v % n.x());
    const int j = static_cast<int>((v / n.x()) % n.y());
    const int l = static_cast<int>(v / sz);
    // The roots of the face neighbours already flooded.
    std::array<int32_t, 6> roots{};
    int count = 0;
    auto visit = [&](bool inside, int64_t u) {
      if (!inside) return;
      const int32_t node = node_of[static_cast<size_t>(u)];
      if (node < 0) return;
      const int32_t root = tree.Find(node);
      if (std::find(roots.begin(), roots.begin() + count, root) == roots.begin() + count)
        roots[count++] = root;
    };
    visit(i > 0, v - sx);
    visit(i + 1 < n.x(), v + sx);
    visit(j > 0, v - sy);
    visit(j + 1 < n.y(), v + sy);
    visit(l > 0, v - sz);
    visit(l + 1 < n.z(), v + sz);
    const auto self = static_cast<int32_t>(k);
    node_of[static_cast<size_t>(v)] = self;
    if (count == 0) continue;  // a new peak
    // The deepest part takes the voxel (a root is its part's first, deepest
    // voxel, so its depth is the part's peak; ties by earlier node).
    const int32_t main = *std::min_element(roots.begin(), roots.begin() + count);
    tree.Join(self, main);
    const double saddle = order[k].depth;
    for (int r = 0; r < count; ++r) {
      const int32_t part = roots[static_cast<size_t>(r)];
      if (part == main) continue;
      const double peak = order[static_cast<size_t>(part)].depth;
      if (saddle >= options.fraction * peak || tree.size[static_cast<size_t>(part)] < options.min_voxels) {
        tree.Join(part, main);
      } else {
        contact[k] = 1;  // a neck between two parts that stay apart
        kept_apart.emplace_back(part, main);
      }
    }
  }

  // Parts → labels by decreasing size (ties by the part's peak node).
  std::vector<int64_t> part_voxels(order.size(), 0);
  for (size_t k = 0; k < order.size(); ++k) {
    if (!contact[k]) ++part_voxels[static_cast<size_t>(tree.Find(static_cast<int32_t>(k)))];
  }
  std::vector<int32_t> parts;
  for (size_t k = 0; k < order.size(); ++k) {
    if (part_voxels[k] > 0) parts.push_back(static_cast<int32_t>(k));
  }
  if (parts.size() > 65535) return MakeError(ErrorCode::kResourceExhausted, "more than 65535 bone cores");
  std::stable_sort(parts.begin(), parts.end(), [&](int32_t a, int32_t b) {
    return part_voxels[static_cast<size_t>(a)] > part_voxels[static_cast<size_t>(b)];
  });
  std::vector<uint16_t> label_of(order.size(), 0);
  SplitCores out;
  out.cores.labels = LabelVolume(cores.labels.geometry, 0);
  for (size_t p = 0; p < parts.size(); ++p) {
    label_of[static_cast<size_t>(parts[p])] = static_cast<uint16_t>(p + 1);
    out.cores.voxels.push_back(part_voxels[static_cast<size_t>(parts[p])]);
  }
  for (size_t k = 0; k < order.size(); ++k) {
    if (contact[k]) continue;
    out.cores.labels.voxels[static_cast<size_t>(order[k].index)] =
        label_of[static_cast<size_t>(tree.Find(static_cast<int32_t>(k)))];
  }
  // A part met later by a deeper one stays apart from what it was kept from
  // (the saddle only falls), so the pairs resolve to two distinct parts.
  for (const auto& [x, y] : kept_apart) {
    const int a = label_of[static_cast<size_t>(tree.Find(x))],
              b = label_of[static_cast<size_t>(tree.Find(y))];
    if (a != b) out.necks.emplace_back(std::min(a, b), std::max(a, b));
  }
  std::sort(out.necks.begin(), out.necks.end());
  out.necks.erase(std::unique(out.necks.begin(), out.necks.end()), out.necks.end());
  return out;
}

}  // namespace fracrecon::segment
