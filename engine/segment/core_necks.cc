#include "engine/segment/core_necks.h"

#include <algorithm>
#include <array>
#include <map>
#include <numeric>
#include <queue>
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

// Calls f(u) for each face neighbour u of voxel v on a grid of size n.
template <typename F>
void ForFaceNeighbours(int64_t v, const Eigen::Vector3i& n, F&& f) {
  const int64_t sy = n.x(), sz = int64_t{n.x()} * n.y();
  const int i = static_cast<int>(v % n.x());
  const int j = static_cast<int>((v / n.x()) % n.y());
  const int l = static_cast<int>(v / sz);
  if (i > 0) f(v - 1);
  if (i + 1 < n.x()) f(v + 1);
  if (j > 0) f(v - sy);
  if (j + 1 < n.y()) f(v + sy);
  if (l > 0) f(v - sz);
  if (l + 1 < n.z()) f(v + sz);
}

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
  MergeTree tree(order.size());
  std::vector<uint8_t> contact(order.size(), 0);
  std::vector<std::pair<int32_t, int32_t>> kept_apart;  // nodes of the two parts when they met
  for (size_t k = 0; k < order.size(); ++k) {
    const int64_t v = order[k].index;
    // The roots of the face neighbours already flooded.
    std::array<int32_t, 6> roots{};
    int count = 0;
    const uint16_t own = cores.labels.voxels[static_cast<size_t>(v)];
    ForFaceNeighbours(v, n, [&](int64_t u) {
      if (cores.labels.voxels[static_cast<size_t>(u)] != own) return;
      const int32_t node = node_of[static_cast<size_t>(u)];
      if (node < 0) return;
      const int32_t root = tree.Find(node);
      if (std::find(roots.begin(), roots.begin() + count, root) == roots.begin() + count)
        roots[count++] = root;
    });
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

namespace {

// The 2-D sections of the cores in one slice (face connectivity in the
// slice): per section, its core label and its voxels (grid indices).
struct Section {
  uint16_t core = 0;
  std::vector<int64_t> voxels;
};

std::vector<Section> SlicePartsOfCores(const LabelVolume& cores, int axis, int slice) {
  const Eigen::Vector3i n = cores.geometry.size;
  const std::array<int64_t, 3> stride = {1, n.x(), int64_t{n.x()} * n.y()};
  const int u_axis = axis == 0 ? 1 : 0, v_axis = axis == 2 ? 1 : 2;
  std::vector<uint8_t> seen(static_cast<size_t>(n[u_axis]) * n[v_axis], 0);
  const auto index = [&](int a, int b) {
    return slice * stride[static_cast<size_t>(axis)] + a * stride[static_cast<size_t>(u_axis)] +
           b * stride[static_cast<size_t>(v_axis)];
  };
  std::vector<Section> sections;
  for (int b = 0; b < n[v_axis]; ++b) {
    for (int a = 0; a < n[u_axis]; ++a) {
      const uint16_t core = cores.voxels[static_cast<size_t>(index(a, b))];
      if (!core || seen[static_cast<size_t>(b) * n[u_axis] + a]) continue;
      Section section{core, {}};
      std::vector<Eigen::Vector2i> stack = {{a, b}};
      seen[static_cast<size_t>(b) * n[u_axis] + a] = 1;
      while (!stack.empty()) {
        const Eigen::Vector2i p = stack.back();
        stack.pop_back();
        section.voxels.push_back(index(p.x(), p.y()));
        for (const Eigen::Vector2i& d :
             {Eigen::Vector2i(1, 0), Eigen::Vector2i(-1, 0), Eigen::Vector2i(0, 1), Eigen::Vector2i(0, -1)}) {
          const Eigen::Vector2i q = p + d;
          if (q.x() < 0 || q.y() < 0 || q.x() >= n[u_axis] || q.y() >= n[v_axis]) continue;
          uint8_t& s = seen[static_cast<size_t>(q.y()) * n[u_axis] + q.x()];
          if (s || cores.voxels[static_cast<size_t>(index(q.x(), q.y()))] != core) continue;
          s = 1;
          stack.push_back(q);
        }
      }
      sections.push_back(std::move(section));
    }
  }
  return sections;
}

// Priority flood of one core from its markers (marker ids 1..M in `marker`,
// 0 elsewhere): deepest voxel first, ties by index, so deterministic.
// Hand-written: ITK's marker watershed would flood the whole grid, and the
// caller needs each marker's contact depth, which it does not report.
void FloodFromMarkers(const LabelVolume& cores, uint16_t core, const FloatVolume& depth,
                      std::vector<uint16_t>& marker) {
  struct Item {
    float depth;
    int64_t index;
    bool operator<(const Item& o) const { return depth != o.depth ? depth < o.depth : index > o.index; }
  };
  std::priority_queue<Item> queue;
  for (size_t i = 0; i < marker.size(); ++i) {
    if (marker[i]) queue.push({depth.voxels[i], static_cast<int64_t>(i)});
  }
  while (!queue.empty()) {
    const Item top = queue.top();
    queue.pop();
    const uint16_t m = marker[static_cast<size_t>(top.index)];
    ForFaceNeighbours(top.index, cores.geometry.size, [&](int64_t u) {
      const auto ui = static_cast<size_t>(u);
      if (marker[ui] || cores.voxels[ui] != core) return;
      marker[ui] = m;
      queue.push({depth.voxels[ui], u});
    });
  }
}

}  // namespace

Result<ShaftSplit> SplitCoresAtShafts(const Components& cores, const FloatVolume& depth,
                                      const ShaftSplitOptions& options) {
  if (depth.geometry.size != cores.labels.geometry.size) {
    return MakeError(ErrorCode::kInvalidArgument, "shaft split: depth and cores differ in size");
  }
  if (options.axis < 0 || options.axis > 2 ||
      !(options.max_section_ratio > 0 && options.max_section_ratio <= 1) ||
      !(options.max_contact_fraction > 0 && options.max_contact_fraction <= 1)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "shaft split: axis must be 0..2 and the fractions in (0, 1]");
  }
  ShaftSplit out{cores, {}, {}};
  const Eigen::Vector3i n = cores.labels.geometry.size;
  if (options.proximal_slice < 0 || options.proximal_slice >= n[options.axis]) return out;
  std::vector<Section> sections = SlicePartsOfCores(cores.labels, options.axis, options.proximal_slice);
  std::stable_sort(sections.begin(), sections.end(),
                   [](const Section& a, const Section& b) { return a.voxels.size() > b.voxels.size(); });
  // Per core: its markers, the largest section first.
  std::map<uint16_t, std::vector<const Section*>> markers;
  for (const Section& s : sections) {
    if (static_cast<int64_t>(s.voxels.size()) < options.min_section_voxels) continue;
    std::vector<const Section*>& m = markers[s.core];
    if (m.empty() || static_cast<double>(s.voxels.size()) <
                         options.max_section_ratio * static_cast<double>(m.front()->voxels.size())) {
      m.push_back(&s);
    }
  }
  LabelVolume& labels = out.cores.labels;
  int next = static_cast<int>(cores.voxels.size());
  std::vector<std::pair<int, int>> apart;
  for (const auto& [core, shafts] : markers) {
    if (shafts.size() < 2) continue;
    if (next + static_cast<int>(shafts.size()) > 65535) {
      return MakeError(ErrorCode::kResourceExhausted, "more than 65535 bone cores");
    }
    std::vector<uint16_t> marker(labels.voxels.size(), 0);
    for (size_t m = 0; m < shafts.size(); ++m) {
      for (int64_t v : shafts[m]->voxels) marker[static_cast<size_t>(v)] = static_cast<uint16_t>(m + 1);
    }
    FloodFromMarkers(cores.labels, core, depth, marker);
    // Per marker: its section's deepest voxel, and the deepest voxel where
    // its region meets another's.
    std::vector<float> shaft_depth(shafts.size() + 1, 0.0f), contact_depth(shafts.size() + 1, 0.0f);
    for (size_t m = 0; m < shafts.size(); ++m) {
      for (int64_t v : shafts[m]->voxels)
        shaft_depth[m + 1] = std::max(shaft_depth[m + 1], depth.voxels[static_cast<size_t>(v)]);
    }
    for (size_t i = 0; i < marker.size(); ++i) {
      if (!marker[i]) continue;
      ForFaceNeighbours(static_cast<int64_t>(i), n, [&](int64_t u) {
        const uint16_t mu = marker[static_cast<size_t>(u)];
        if (mu != 0 && mu != marker[i])
          contact_depth[marker[i]] = std::max(contact_depth[marker[i]], depth.voxels[i]);
      });
    }
    // Marker 1 keeps the core's label; the others take new ones where they
    // met the rest through a contact shallower than their own shaft, and go
    // back to marker 1 where they did not.
    std::vector<uint16_t> label_of(shafts.size() + 1, core);
    for (size_t m = 2; m <= shafts.size(); ++m) {
      const bool cut = contact_depth[m] < options.max_contact_fraction * shaft_depth[m];
      out.contacts.push_back(
          {.contact_depth_mm = contact_depth[m], .shaft_depth_mm = shaft_depth[m], .cut = cut});
      if (!cut) continue;
      label_of[m] = static_cast<uint16_t>(++next);
      apart.emplace_back(core, next);
    }
    // The contact voxels of the regions that stay joined are no contact.
    for (uint16_t& m : marker) {
      if (m && label_of[m] == core) m = 1;
    }
    for (size_t i = 0; i < marker.size(); ++i) {
      if (cores.labels.voxels[i] != core) continue;
      bool contact = false;
      ForFaceNeighbours(static_cast<int64_t>(i), n, [&](int64_t u) {
        const uint16_t mu = marker[static_cast<size_t>(u)];
        contact |= mu != 0 && mu != marker[i];
      });
      labels.voxels[i] = contact ? 0 : label_of[marker[i]];
    }
  }
  if (apart.empty()) return out;
  // Labels 1..N by decreasing size again (ties by the old label).
  std::vector<int64_t> size(static_cast<size_t>(next) + 1, 0);
  for (uint16_t l : labels.voxels) ++size[l];
  std::vector<int> order(static_cast<size_t>(next));
  std::iota(order.begin(), order.end(), 1);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return size[static_cast<size_t>(a)] > size[static_cast<size_t>(b)]; });
  std::vector<uint16_t> relabel(static_cast<size_t>(next) + 1, 0);
  out.cores.voxels.clear();
  for (size_t r = 0; r < order.size(); ++r) {
    relabel[static_cast<size_t>(order[r])] = static_cast<uint16_t>(r + 1);
    out.cores.voxels.push_back(size[static_cast<size_t>(order[r])]);
  }
  for (uint16_t& l : labels.voxels) l = relabel[l];
  for (const auto& [a, b] : apart) {
    const int x = relabel[static_cast<size_t>(a)], y = relabel[static_cast<size_t>(b)];
    out.apart.emplace_back(std::min(x, y), std::max(x, y));
  }
  std::sort(out.apart.begin(), out.apart.end());
  return out;
}

}  // namespace fracrecon::segment
