#include "engine/segment/segment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <queue>
#include <sstream>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "engine/core/edge_level.h"
#include "engine/core/voxel_sampling.h"
#include "engine/segment/core_necks.h"
#include "engine/segment/image_filters.h"

namespace fracrecon::segment {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Marks background pixels of each slice (k) that the slice border cannot
// reach through background: the medullary canal and other cavities enclosed
// by bone in-plane. Hand-written: a 2D flood fill per slice is simpler and
// faster than running ITK's fill-hole filter slice by slice.
// Slices are independent: parallel (TBB) over k, each slice written by one task.
void FillSliceHoles(Mask& mask, Mask& filled_from_hole) {
  const Eigen::Vector3i n = mask.geometry.size;
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& range) {
    std::vector<uint8_t> reached(static_cast<size_t>(n.x()) * n.y());
    std::vector<int> stack;
    for (int k = range.begin(); k < range.end(); ++k) {
      std::fill(reached.begin(), reached.end(), 0);
      auto at = [&](int i, int j) -> uint8_t& { return mask.at(i, j, k); };
      auto push = [&](int i, int j) {
        const size_t p = static_cast<size_t>(i + n.x() * j);
        if (reached[p] || at(i, j)) return;
        reached[p] = 1;
        stack.push_back(static_cast<int>(p));
      };
      for (int i = 0; i < n.x(); ++i) {
        push(i, 0);
        push(i, n.y() - 1);
      }
      for (int j = 0; j < n.y(); ++j) {
        push(0, j);
        push(n.x() - 1, j);
      }
      while (!stack.empty()) {
        const int p = stack.back();
        stack.pop_back();
        const int i = p % n.x(), j = p / n.x();
        if (i > 0) push(i - 1, j);
        if (i + 1 < n.x()) push(i + 1, j);
        if (j > 0) push(i, j - 1);
        if (j + 1 < n.y()) push(i, j + 1);
      }
      for (int j = 0; j < n.y(); ++j)
        for (int i = 0; i < n.x(); ++i)
          if (!at(i, j) && !reached[static_cast<size_t>(i + n.x() * j)]) {
            at(i, j) = 1;
            filled_from_hole.at(i, j, k) = 1;
          }
    }
  });
}

// Runs f(begin, end) over [0, count) in parallel chunks (element-wise loops
// whose iterations are independent).
template <typename F>
void ParallelVoxels(size_t count, F&& f) {
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count, size_t{1} << 16),
                    [&](const tbb::blocked_range<size_t>& r) { f(r.begin(), r.end()); });
}

// An index box [lo, hi) of a grid.
struct Box {
  Eigen::Vector3i lo = Eigen::Vector3i::Zero(), hi = Eigen::Vector3i::Zero();
  Eigen::Vector3i size() const { return hi - lo; }
};

// The bounding box of the set voxels of `a` or `b`, grown by pad voxels and
// clipped to the grid; an empty box (size 0) when none is set. Per-slice
// extents in parallel, combined in slice order.
Box BoundingBox(const Mask& a, const Mask& b, int pad) {
  const Eigen::Vector3i n = a.geometry.size;
  std::vector<Eigen::Vector2i> lo(static_cast<size_t>(n.z()), Eigen::Vector2i::Constant(1 << 30));
  std::vector<Eigen::Vector2i> hi(static_cast<size_t>(n.z()), Eigen::Vector2i::Constant(-1));
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& range) {
    for (int k = range.begin(); k < range.end(); ++k) {
      Eigen::Vector2i& l = lo[static_cast<size_t>(k)];
      Eigen::Vector2i& h = hi[static_cast<size_t>(k)];
      for (int j = 0; j < n.y(); ++j) {
        const size_t row = static_cast<size_t>(a.LinearIndex(0, j, k));
        for (int i = 0; i < n.x(); ++i) {
          if (!a.voxels[row + static_cast<size_t>(i)] && !b.voxels[row + static_cast<size_t>(i)]) continue;
          l = l.cwiseMin(Eigen::Vector2i(i, j));
          h = h.cwiseMax(Eigen::Vector2i(i, j));
        }
      }
    }
  });
  Box box;
  Eigen::Vector3i first = Eigen::Vector3i::Constant(1 << 30), last = Eigen::Vector3i::Constant(-1);
  for (int k = 0; k < n.z(); ++k) {
    if (hi[static_cast<size_t>(k)].x() < 0) continue;
    first =
        first.cwiseMin(Eigen::Vector3i(lo[static_cast<size_t>(k)].x(), lo[static_cast<size_t>(k)].y(), k));
    last = last.cwiseMax(Eigen::Vector3i(hi[static_cast<size_t>(k)].x(), hi[static_cast<size_t>(k)].y(), k));
  }
  if (last.x() < 0) return box;
  box.lo = (first.array() - pad).max(0).matrix();
  box.hi = (last.array() + 1 + pad).min(n.array()).matrix();
  return box;
}

// The sub-grid of `grid` inside `box`, with the geometry of that sub-grid.
template <typename T>
VoxelGrid<T> Crop(const VoxelGrid<T>& grid, const Box& box) {
  ImageGeometry geometry = grid.geometry;
  geometry.size = box.size();
  geometry.origin_mm = grid.geometry.IndexToWorld(box.lo.cast<double>());
  VoxelGrid<T> out(geometry);
  const Eigen::Vector3i s = box.size();
  tbb::parallel_for(tbb::blocked_range<int>(0, s.z()), [&](const tbb::blocked_range<int>& range) {
    for (int k = range.begin(); k < range.end(); ++k)
      for (int j = 0; j < s.y(); ++j) {
        const auto from = grid.voxels.begin() + grid.LinearIndex(box.lo.x(), box.lo.y() + j, box.lo.z() + k);
        std::copy(from, from + s.x(), out.voxels.begin() + out.LinearIndex(0, j, k));
      }
  });
  return out;
}

// Writes `crop` (from Crop(grid, box)) back into `grid` at `box`.
template <typename T>
void Paste(const VoxelGrid<T>& crop, const Box& box, VoxelGrid<T>& grid) {
  const Eigen::Vector3i s = box.size();
  tbb::parallel_for(tbb::blocked_range<int>(0, s.z()), [&](const tbb::blocked_range<int>& range) {
    for (int k = range.begin(); k < range.end(); ++k)
      for (int j = 0; j < s.y(); ++j) {
        const auto from = crop.voxels.begin() + crop.LinearIndex(0, j, k);
        std::copy(from, from + s.x(),
                  grid.voxels.begin() + grid.LinearIndex(box.lo.x(), box.lo.y() + j, box.lo.z() + k));
      }
  });
}

struct QueueItem {
  float priority;
  int64_t index;
  uint16_t label;
  bool operator<(const QueueItem& o) const {
    // Highest priority first; ties by index for determinism.
    return priority < o.priority || (priority == o.priority && index > o.index);
  }
};

// The growing rule. Differs from the paper in two stated ways: the
// likelihood of bone is a logistic of the smoothed HU around the scan's own
// bone threshold (the paper fits class-conditional densities), and the
// neighbourhood term is the share of already-labelled face neighbours that
// carry the candidate label (the paper's lamellar and splinter models reward
// the same thing: a voxel joins the label that surrounds it).
class Grower {
 public:
  Grower(const FloatVolume& smoothed, const Mask& candidates, const Mask& holes, const Mask& gaps,
         const FloatVolume* depth, const ScanLevels& levels, const SegmentOptions& options, LabelVolume& labels)
      : smoothed_(smoothed), candidates_(candidates), holes_(holes), gaps_(gaps), depth_(depth), labels_(labels),
        options_(options) {
    width_hu_ = std::max(levels.soft_tissue_sigma_hu, 15.0);
    threshold_hu_ = levels.bone_threshold_hu;
    const Eigen::Vector3i n = labels.geometry.size;
    stride_ = {1, n.x(), int64_t{n.x()} * n.y()};
  }

  void Run(int label_count, int64_t max_region_voxels) {
    region_voxels_.assign(static_cast<size_t>(label_count) + 1, 0);
    for (size_t i = 0; i < labels_.voxels.size(); ++i) {
      if (labels_.voxels[i]) ++region_voxels_[labels_.voxels[i]];
    }
    for (int64_t i = 0; i < static_cast<int64_t>(labels_.voxels.size()); ++i) {
      if (labels_.voxels[static_cast<size_t>(i)]) PushNeighbours(i);
    }
    while (!queue_.empty()) {
      const QueueItem item = queue_.top();
      queue_.pop();
      uint16_t& l = labels_.voxels[static_cast<size_t>(item.index)];
      if (l) continue;
      if (max_region_voxels > 0 && region_voxels_[item.label] >= max_region_voxels) continue;
      l = item.label;
      ++region_voxels_[item.label];
      PushNeighbours(item.index);
    }
  }

 private:
  float Likelihood(int64_t index) const {
    if (holes_.voxels[static_cast<size_t>(index)]) return 0.3f;  // enclosed cavity: bone interior
    const double z = (smoothed_.voxels[static_cast<size_t>(index)] - threshold_hu_) / width_hu_;
    double p = 1.0 / (1.0 + std::exp(-z));
    // A fracture gap is bright only through blur: fronts meet there.
    if (gaps_.voxels[static_cast<size_t>(index)]) p *= options_.gap_likelihood_factor;
    // Near the surface, slower: fronts from two cores meet at the neck between them.
    if (depth_ != nullptr) {
      p *= std::clamp(static_cast<double>(depth_->voxels[static_cast<size_t>(index)]) / options_.core_depth_mm, 0.05, 1.0);
    }
    return static_cast<float>(p);
  }

  void PushNeighbours(int64_t index) {
    const uint16_t label = labels_.voxels[static_cast<size_t>(index)];
    ForNeighbours(index, [&](int64_t nb) {
      if (labels_.voxels[static_cast<size_t>(nb)] || !candidates_.voxels[static_cast<size_t>(nb)]) return;
      int same = 0, any = 0;
      ForNeighbours(nb, [&](int64_t nn) {
        const uint16_t l = labels_.voxels[static_cast<size_t>(nn)];
        if (!l) return;
        ++any;
        same += l == label;
      });
      const double agree = any > 0 ? static_cast<double>(same) / any : 0.0;
      const double w = options_.neighbour_weight;
      const float priority = static_cast<float>(Likelihood(nb) * ((1.0 - w) + w * agree));
      queue_.push({priority, nb, label});
    });
  }

  template <typename F>
  void ForNeighbours(int64_t index, F&& f) const {
    const Eigen::Vector3i n = labels_.geometry.size;
    const int i = static_cast<int>(index % n.x());
    const int j = static_cast<int>((index / n.x()) % n.y());
    const int k = static_cast<int>(index / (int64_t{n.x()} * n.y()));
    if (i > 0) f(index - stride_[0]);
    if (i + 1 < n.x()) f(index + stride_[0]);
    if (j > 0) f(index - stride_[1]);
    if (j + 1 < n.y()) f(index + stride_[1]);
    if (k > 0) f(index - stride_[2]);
    if (k + 1 < n.z()) f(index + stride_[2]);
  }

  const FloatVolume& smoothed_;
  const Mask& candidates_;
  const Mask& holes_;
  const Mask& gaps_;
  const FloatVolume* depth_;  // depth inside bone (mm), or null
  LabelVolume& labels_;
  const SegmentOptions& options_;
  double width_hu_ = 20, threshold_hu_ = 200;
  std::array<int64_t, 3> stride_{};
  std::vector<int64_t> region_voxels_;
  std::priority_queue<QueueItem> queue_;
};

// What the regions are (labels; -1 = none): the base, the tibial shaft piece
// thickest at the proximal end of the field of view; the fibula, a clearly
// thinner shaft; the talus, the most inferior large region that is no shaft.
struct BoneRoles {
  int base = -1, fibula = -1, talus = -1;
  bool base_from_size = false;  // no region reaches the proximal end: the largest is the base
};

struct Contact {
  int64_t faces = 0;
  int64_t gap_faces = 0;  // faces with a fracture-gap voxel on either side
  double hu_sum = 0;
  float max_depth_mm = 0;  // deepest face (the shallower side's depth)
  Eigen::Vector3d index_sum = Eigen::Vector3d::Zero();  // of the face midpoints
};

// Whether the grown regions show an ankle: a talus and a fibula beside the
// base, the fibula shallower than the base. Both or neither: a scan that
// shows no fibula beside the tibia is no ankle (a pelvis gives a "talus", its
// lowest large region, and the joint-neck rule split its real fragments:
// FracSegNet mean Dice 0.899 -> 0.879). And the fibula is thinner than the
// tibia: a "fibula" deeper than the base is the tibia's own shaft, its
// proximal section taken by a piece split off it (an intact Denver scan lost
// its tibia to the rule so).
// `max_depth[l]`: region l's deepest voxel (mm).
bool AnkleScan(const BoneRoles& roles, const std::vector<float>& max_depth) {
  const auto known = [&](int l) { return l > 0 && static_cast<size_t>(l) < max_depth.size(); };
  return known(roles.base) && known(roles.talus) && known(roles.fibula) &&
         max_depth[static_cast<size_t>(roles.fibula)] < max_depth[static_cast<size_t>(roles.base)];
}

// Each region's deepest voxel (mm), indexed by label 0..label_count.
std::vector<float> RegionMaxDepths(const LabelVolume& labels, const FloatVolume& depth, int label_count) {
  std::vector<float> max_depth(static_cast<size_t>(label_count) + 1, 0.0f);
  for (size_t i = 0; i < labels.voxels.size(); ++i) {
    float& d = max_depth[labels.voxels[i]];
    d = std::max(d, depth.voxels[i]);
  }
  return max_depth;
}

// Merges adjacent regions whose contact is both dense and wide (the same
// fragment meeting itself through cancellous bone); thin or low-density
// contacts are where touching fragments meet, and stay as boundaries.
int MergeRegions(LabelVolume& labels, const FloatVolume& smoothed, const Mask& holes, const Mask& gaps,
                 const FloatVolume* depth, const ScanLevels& levels, const SegmentOptions& options,
                 int label_count, const BoneRoles& provisional, const std::vector<std::pair<int, int>>& necks,
                 std::vector<RegionContact>& judged) {
  const Eigen::Vector3i n = labels.geometry.size;
  std::map<std::pair<int, int>, Contact> contacts;
  std::vector<int64_t> volume(static_cast<size_t>(label_count) + 1, 0);
  // Each region's own cancellous level: mean smoothed HU of its non-cortical voxels.
  std::vector<double> interior_sum(static_cast<size_t>(label_count) + 1, 0.0);
  std::vector<int64_t> interior_count(static_cast<size_t>(label_count) + 1, 0);
  std::vector<float> max_depth(static_cast<size_t>(label_count) + 1, 0.0f);
  const float kDenseHu = static_cast<float>(levels.cortical_threshold_hu);
  const int64_t strides[3] = {1, n.x(), int64_t{n.x()} * n.y()};
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        const int64_t p = labels.LinearIndex(i, j, k);
        const int a = labels.voxels[static_cast<size_t>(p)];
        if (!a) continue;
        ++volume[static_cast<size_t>(a)];
        if (depth != nullptr) {
          max_depth[static_cast<size_t>(a)] = std::max(max_depth[static_cast<size_t>(a)], depth->voxels[static_cast<size_t>(p)]);
        }
        const float hu = smoothed.voxels[static_cast<size_t>(p)];
        if (hu < levels.cortical_threshold_hu && hu >= levels.bone_threshold_hu) {
          interior_sum[static_cast<size_t>(a)] += hu;
          ++interior_count[static_cast<size_t>(a)];
        }
        const bool inside[3] = {i + 1 < n.x(), j + 1 < n.y(), k + 1 < n.z()};
        for (int axis = 0; axis < 3; ++axis) {
          if (!inside[axis]) continue;
          const int b = labels.voxels[static_cast<size_t>(p + strides[axis])];
          if (!b || b == a) continue;
          Contact& c = contacts[{std::min(a, b), std::max(a, b)}];
          ++c.faces;
          c.index_sum += Eigen::Vector3d(i, j, k);
          c.index_sum[axis] += 0.5;
          c.gap_faces += gaps.voxels[static_cast<size_t>(p)] || gaps.voxels[static_cast<size_t>(p + strides[axis])];
          if (depth != nullptr) {
            c.max_depth_mm = std::max(c.max_depth_mm, std::min(depth->voxels[static_cast<size_t>(p)],
                                                               depth->voxels[static_cast<size_t>(p + strides[axis])]));
          }
          // A cavity enclosed by bone (filled medullary canal) counts as
          // dense: it is the bone's own interior, not a fracture.
          const size_t q = static_cast<size_t>(p + strides[axis]);
          const float hu_p = holes.voxels[static_cast<size_t>(p)] ? std::max(smoothed.voxels[static_cast<size_t>(p)], kDenseHu)
                                                                 : smoothed.voxels[static_cast<size_t>(p)];
          const float hu_q = holes.voxels[q] ? std::max(smoothed.voxels[q], kDenseHu) : smoothed.voxels[q];
          c.hu_sum += 0.5 * (hu_p + hu_q);
        }
      }
  auto interior_hu = [&](int l) {
    const auto c = interior_count[static_cast<size_t>(l)];
    return c > 0 ? interior_sum[static_cast<size_t>(l)] / static_cast<double>(c) : levels.bone_threshold_hu;
  };
  const double voxel_mm3 = labels.geometry.spacing_mm.prod();  // for the contact log
  std::vector<int> parent(static_cast<size_t>(label_count) + 1);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[static_cast<size_t>(x)] != x) x = parent[static_cast<size_t>(x)] = parent[static_cast<size_t>(parent[static_cast<size_t>(x)])];
    return x;
  };
  // Widest contacts first, so the decision for a pair sees merged volumes.
  std::vector<std::pair<std::pair<int, int>, Contact>> order(contacts.begin(), contacts.end());
  std::sort(order.begin(), order.end(), [](const auto& x, const auto& y) {
    return x.second.faces > y.second.faces || (x.second.faces == y.second.faces && x.first < y.first);
  });
  // The talus and the fibula of the grown regions stay separate bones
  // (SegmentOptions::joint_neck_fraction), on an ankle scan only. Without a
  // depth map every depth is 0 and the rule is off.
  std::vector<uint8_t> separate(static_cast<size_t>(label_count) + 1, 0);
  if (options.joint_neck_fraction > 0 && AnkleScan(provisional, max_depth)) {
    separate[static_cast<size_t>(provisional.talus)] = 1;
    separate[static_cast<size_t>(provisional.fibula)] = 1;
  }
  int merges = 0;
  for (const auto& [pair, contact] : order) {
    const int a = find(pair.first), b = find(pair.second);
    if (a == b) continue;
    const double mean_hu = contact.hu_sum / static_cast<double>(contact.faces);
    const double smaller = static_cast<double>(std::min(volume[static_cast<size_t>(a)], volume[static_cast<size_t>(b)]));
    const double ratio = static_cast<double>(contact.faces) / std::pow(std::max(smaller, 1.0), 2.0 / 3.0);
    // Dense: the contact is about as dense as the sparser region's own
    // cancellous bone. The watershed makes labels meet at the least dense
    // voxels, so a contact through a fracture line sits near the bone threshold.
    const double dense_hu = levels.bone_threshold_hu +
        options.merge_density_fraction * (std::min(interior_hu(a), interior_hu(b)) - levels.bone_threshold_hu);
    const float shallower = std::min(max_depth[static_cast<size_t>(a)], max_depth[static_cast<size_t>(b)]);
    const bool thick_neck = depth != nullptr && options.neck_merge_fraction > 0 &&
                            contact.max_depth_mm >= options.neck_merge_fraction * shallower;
    RegionContact& entry = judged.emplace_back();
    entry.volume_mm3 = {voxel_mm3 * static_cast<double>(std::max(volume[static_cast<size_t>(a)],
                                                                 volume[static_cast<size_t>(b)])),
                        voxel_mm3 * smaller};
    entry.centre_mm = labels.geometry.IndexToWorld(contact.index_sum / static_cast<double>(contact.faces));
    entry.faces = contact.faces;
    entry.ratio = ratio;
    entry.mean_hu = mean_hu;
    entry.dense_hu = dense_hu;
    entry.gap_share = static_cast<double>(contact.gap_faces) / static_cast<double>(contact.faces);
    entry.depth_mm = contact.max_depth_mm;
    entry.shallower_depth_mm = shallower;
    using Outcome = RegionContact::Outcome;
    if (mean_hu < dense_hu) {
      entry.outcome = Outcome::kSparse;
      continue;
    }
    if (ratio < options.merge_contact_ratio && !thick_neck) {
      entry.outcome = Outcome::kNarrow;
      continue;
    }
    // A contact along a fracture gap is a fracture, however dense the blur made it.
    if (static_cast<double>(contact.gap_faces) >
        options.merge_max_gap_share * static_cast<double>(contact.faces)) {
      entry.outcome = Outcome::kAlongGap;
      continue;
    }
    // Into a separate bone only through a neck about as deep as the
    // shallower of the two regions; and regions whose cores were cut apart at
    // a neck rejoin only through a contact as deep as the cut asked (decision 0077).
    const bool necked = std::any_of(necks.begin(), necks.end(), [&](const std::pair<int, int>& x) {
      const int p = find(x.first), q = find(x.second);
      return (p == a && q == b) || (p == b && q == a);
    });
    const double neck_fraction = std::max(separate[static_cast<size_t>(a)] || separate[static_cast<size_t>(b)]
                                              ? options.joint_neck_fraction
                                              : 0.0,
                                          necked ? options.core_neck_fraction : 0.0);
    if (contact.max_depth_mm < neck_fraction * shallower) {
      entry.outcome = Outcome::kNoNeck;
      continue;
    }
    const int keep = std::min(a, b), drop = std::max(a, b);
    separate[static_cast<size_t>(keep)] |= separate[static_cast<size_t>(drop)];
    parent[static_cast<size_t>(drop)] = keep;
    volume[static_cast<size_t>(keep)] += volume[static_cast<size_t>(drop)];
    interior_sum[static_cast<size_t>(keep)] += interior_sum[static_cast<size_t>(drop)];
    interior_count[static_cast<size_t>(keep)] += interior_count[static_cast<size_t>(drop)];
    max_depth[static_cast<size_t>(keep)] = std::max(max_depth[static_cast<size_t>(keep)], max_depth[static_cast<size_t>(drop)]);
    ++merges;
  }
  if (merges > 0) {
    for (auto& l : labels.voxels) {
      if (l) l = static_cast<uint16_t>(find(l));
    }
  }
  return merges;
}

// The bone threshold sits low (just above soft tissue) so that cancellous
// bone is found; around dense cortex the blurred edge then crosses it well
// outside the true surface. Peels boundary voxels (those with a background
// face neighbour) that lie below the half-maximum between soft tissue and
// their own bone's level, which puts the surface at the partial-volume
// midpoint whatever the contrast. The bone's level is the highest smoothed
// HU on the voxel's inward profile within reach_mm: a blurred step reaches
// its plateau within about two blur sigmas, and looking no further, and only
// along the label surface's inward normal, keeps a cancellous fracture face
// from being judged against the cortex beside or behind it (the earlier
// 5-voxel cube did exactly that and peeled up to three layers of exposed
// cancellous bone). Dense voxels are peeled too: outside a 1500 HU cortex
// the blur stays above the cortical threshold for a voxel or more.
//
// With `grow`, the same rule also adds: a background voxel whose face
// neighbours carry one label only and that lies at or above that label's
// half level joins it. The bone threshold follows the scan's noise (4 sigma
// of soft tissue), so under twice the noise it rises above the half level of
// a cancellous fracture face, and the grown label falls short of the face
// (decision 0071); judged on the profile, the face comes back. A voxel
// touching two labels stays background (the contact between touching
// fragments has no edge to find).
//
// The level is `model`'s (edge_level.h): the plain fraction of the peak,
// or, with a dense-cortex level, the thin-layer model's: a cortex thinner
// than the blur peaks below its density, and half of that peak lies
// 0.3-0.6 mm outside it (decision 0074).
//
// Returns the voxels changed. Each pass judges every boundary voxel on the
// labels as they were at its start: parallel (TBB) over slices, then applied.
int64_t RefineBoundary(LabelVolume& labels, const FloatVolume& smoothed, const EdgeModel& model, int passes,
                       double reach_mm, bool grow) {
  const Eigen::Vector3i n = labels.geometry.size;
  const Eigen::Vector3d spacing = labels.geometry.spacing_mm;
  const double step_mm = 0.25 * spacing.minCoeff();
  const int steps = std::max(1, static_cast<int>(std::ceil(reach_mm / step_mm)));
  // The interior beyond the reach matters only to the layer model.
  const int interior_steps = model.dense_cortex_hu > model.soft_tissue_hu ? 2 * steps : steps;
  // The edge level at voxel (i, j, k) for label l, from l's inward profile
  // (model.fraction of the way to the peak, or the layer model's); NaN when
  // l has no inward direction there.
  auto half_level = [&](int i, int j, int k, uint16_t l) {
    // Inward: toward the label's own voxels around (the mean offset of
    // same-label voxels in the 5³ neighbourhood), the label surface's
    // normal. Not the HU gradient: at the rim of a cancellous fracture face
    // that points at the cortex beside it.
    Eigen::Vector3d inward = Eigen::Vector3d::Zero();
    for (int dk = -2; dk <= 2; ++dk)
      for (int dj = -2; dj <= 2; ++dj)
        for (int di = -2; di <= 2; ++di) {
          const int a = i + di, b = j + dj, c = k + dk;
          if (a < 0 || b < 0 || c < 0 || a >= n.x() || b >= n.y() || c >= n.z()) continue;
          if (labels.at(a, b, c) == l) inward += Eigen::Vector3d(di, dj, dk).cwiseProduct(spacing);
        }
    const double inward_norm = inward.norm();
    if (!(inward_norm > 0)) return std::numeric_limits<double>::quiet_NaN();
    const Eigen::Vector3d step_index = (inward / inward_norm * step_mm).cwiseQuotient(spacing);
    // The peak, and the lowest value beyond it (the interior behind a thin
    // cortex; the peak itself on a plateau). The interior is read up to twice
    // the reach, while the samples stay in the label: within one reach the
    // thin cortex's blur still lifts it, and the model then under-corrects
    // (the thin block of the unit test came out 5.6 % large, not 1 %).
    ProfilePeak profile(smoothed.at(i, j, k));
    Eigen::Vector3d at(i, j, k);
    for (int s = 0; s < interior_steps; ++s) {
      at += step_index;
      if (s >= steps) {
        const Eigen::Vector3i v = (at.array() + 0.5).floor().cast<int>();
        if ((v.array() < 0).any() || (v.array() >= n.array()).any() || labels.at(v.x(), v.y(), v.z()) != l)
          break;
      }
      // Samples in float, as the smoothed volume holds them.
      const auto hu = static_cast<float>(SampleTrilinearAtIndex(smoothed, at));
      if (s < steps)
        profile.Add(hu);
      else
        profile.AddDeeper(hu);
    }
    return EdgeLevel(model, profile.peak, profile.interior);
  };
  int64_t changed_total = 0;
  for (int pass = 0; pass < passes; ++pass) {
    std::vector<std::vector<std::pair<int64_t, uint16_t>>> change_by_slice(static_cast<size_t>(n.z()));
    tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& range) {
      for (int k = range.begin(); k < range.end(); ++k) {
        auto& change = change_by_slice[static_cast<size_t>(k)];
        for (int j = 0; j < n.y(); ++j)
          for (int i = 0; i < n.x(); ++i) {
            const int64_t p = labels.LinearIndex(i, j, k);
            const uint16_t own = labels.voxels[static_cast<size_t>(p)];
            if (!own && !grow) continue;
            // Face neighbours: a background one makes a labelled voxel a
            // boundary voxel; a background voxel needs exactly one label
            // among them.
            bool background_beside = false, two_labels = false;
            uint16_t beside = 0;
            auto visit = [&](uint16_t l) {
              if (!l)
                background_beside = true;
              else if (beside && beside != l)
                two_labels = true;
              else
                beside = l;
            };
            if (i > 0) visit(labels.at(i - 1, j, k));
            if (i + 1 < n.x()) visit(labels.at(i + 1, j, k));
            if (j > 0) visit(labels.at(i, j - 1, k));
            if (j + 1 < n.y()) visit(labels.at(i, j + 1, k));
            if (k > 0) visit(labels.at(i, j, k - 1));
            if (k + 1 < n.z()) visit(labels.at(i, j, k + 1));
            const float hu = smoothed.voxels[static_cast<size_t>(p)];
            if (own) {
              if (!background_beside) continue;
              const double half = half_level(i, j, k, own);
              if (hu < half) change.emplace_back(p, uint16_t{0});
            } else {
              if (!beside || two_labels) continue;
              const double half = half_level(i, j, k, beside);
              if (hu >= half) change.emplace_back(p, beside);
            }
          }
      }
    });
    int64_t changed = 0;
    for (const auto& change : change_by_slice) {
      for (const auto& [p, l] : change) labels.voxels[static_cast<size_t>(p)] = l;
      changed += static_cast<int64_t>(change.size());
    }
    changed_total += changed;
    if (changed == 0) break;
  }
  return changed_total;
}

struct RegionStats {
  int64_t voxels = 0;
  int64_t proximal_voxels = 0;  // in the three most proximal slices (set by the caller)
  Eigen::Vector3d index_sum = Eigen::Vector3d::Zero();
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(1 << 30), hi = Eigen::Vector3i::Constant(-1);
};

std::map<int, RegionStats> CollectStats(const LabelVolume& labels) {
  std::map<int, RegionStats> stats;
  const Eigen::Vector3i n = labels.geometry.size;
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        const int l = labels.at(i, j, k);
        if (!l) continue;
        RegionStats& s = stats[l];
        ++s.voxels;
        s.index_sum += Eigen::Vector3d(i, j, k);
        s.lo = s.lo.cwiseMin(Eigen::Vector3i(i, j, k));
        s.hi = s.hi.cwiseMax(Eigen::Vector3i(i, j, k));
      }
  return stats;
}

// The regions of `stats` with at least min_voxels voxels, largest first;
// *dropped (when given) counts the others.
std::vector<int> RegionsBySize(const std::map<int, RegionStats>& stats, int64_t min_voxels, int* dropped) {
  std::vector<int> by_size;
  for (const auto& [label, s] : stats) {
    if (s.voxels >= min_voxels)
      by_size.push_back(label);
    else if (dropped != nullptr)
      ++*dropped;
  }
  std::sort(by_size.begin(), by_size.end(), [&](int a, int b) {
    const int64_t va = stats.at(a).voxels, vb = stats.at(b).voxels;
    return va > vb || (va == vb && a < b);
  });
  return by_size;
}

Eigen::Vector3d WorldCentroid(const ImageGeometry& geometry, const RegionStats& s) {
  return geometry.IndexToWorld(s.index_sum / static_cast<double>(s.voxels));
}

// The grid's superior index axis and its index at the proximal end.
struct ProximalEnd {
  int axis = 0;
  int index = 0;
  bool superior_is_high = true;
};

ProximalEnd ProximalEndOf(const ImageGeometry& geometry) {
  ProximalEnd end;
  geometry.direction.row(2).cwiseAbs().maxCoeff(&end.axis);
  end.superior_is_high = geometry.direction(2, end.axis) > 0;
  end.index = end.superior_is_high ? geometry.size[end.axis] - 1 : 0;
  return end;
}

// The pairs `apart` of `before`'s labels, as pairs of the labels `after`
// cut them into (each label of `after` lies within one of `before`), added
// to `pairs` (sorted, unique).
void AddSplitPairs(const LabelVolume& before, const LabelVolume& after,
                   const std::vector<std::pair<int, int>>& apart, std::vector<std::pair<int, int>>& pairs) {
  if (apart.empty()) return;
  std::map<int, int> from;  // label of `after` -> label of `before`
  for (size_t i = 0; i < after.voxels.size(); ++i) {
    if (after.voxels[i]) from.emplace(after.voxels[i], before.voxels[i]);
  }
  for (const auto& [p, a] : from) {
    for (const auto& [q, b] : from) {
      if (p < q && std::find(apart.begin(), apart.end(), std::make_pair(std::min(a, b), std::max(a, b))) !=
                       apart.end())
        pairs.emplace_back(p, q);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
}

// Sets stats[l].proximal_voxels. `by_size` as RegionsBySize gives it, not empty.
BoneRoles IdentifyBones(const LabelVolume& labels, const std::vector<int>& by_size,
                        std::map<int, RegionStats>& stats, const SegmentOptions& options) {
  BoneRoles roles;
  const ImageGeometry& geometry = labels.geometry;
  const double voxel_mm3 = geometry.spacing_mm.prod();
  const auto [axis, proximal_index, superior_is_high] = ProximalEndOf(geometry);
  auto touches_proximal = [&](const RegionStats& s) {
    return superior_is_high ? s.hi[axis] >= proximal_index - 1 : s.lo[axis] <= proximal_index + 1;
  };
  auto world_centroid = [&](const RegionStats& s) { return WorldCentroid(geometry, s); };
  // Shafts: regions reaching the proximal end, thickest there first (the
  // tibial shaft is about twice the fibula's width; a short base piece can
  // hold less volume than the fibula).
  {
    const Eigen::Vector3i n = labels.geometry.size;
    for (int s = 0; s < 3; ++s) {
      const int slice = superior_is_high ? proximal_index - s : proximal_index + s;
      if (slice < 0 || slice >= n[axis]) continue;
      Eigen::Vector3i lo = Eigen::Vector3i::Zero(), hi = n;
      lo[axis] = slice;
      hi[axis] = slice + 1;
      for (int k = lo.z(); k < hi.z(); ++k)
        for (int j = lo.y(); j < hi.y(); ++j)
          for (int i = lo.x(); i < hi.x(); ++i) {
            const int l = labels.at(i, j, k);
            if (l) ++stats[l].proximal_voxels;
          }
    }
  }
  std::vector<int> shafts;
  for (int l : by_size) {
    if (touches_proximal(stats[l])) shafts.push_back(l);
  }
  std::stable_sort(shafts.begin(), shafts.end(),
                   [&](int a, int b) { return stats[a].proximal_voxels > stats[b].proximal_voxels; });
  if (!shafts.empty()) roles.base = shafts[0];
  // The fibula: the next shaft, if it is clearly thinner than the base (a
  // shaft about as thick as the base is a split piece of the tibia).
  if (shafts.size() >= 2 &&
      stats[shafts[1]].proximal_voxels <
          options.fibula_max_section_ratio * static_cast<double>(stats[shafts[0]].proximal_voxels)) {
    roles.fibula = shafts[1];
  }
  if (roles.base < 0) {
    roles.base = by_size[0];
    roles.base_from_size = true;
  }
  // Talus: the most inferior of the large regions that are not shafts.
  const double large_mm3 = 5000.0;
  double lowest = 1e300;
  for (int l : by_size) {
    if (l == roles.base || l == roles.fibula) continue;
    if (stats[l].voxels * voxel_mm3 < large_mm3) continue;
    const double z = world_centroid(stats[l]).z();
    if (z < lowest && z < world_centroid(stats[roles.base]).z()) {
      lowest = z;
      roles.talus = l;
    }
  }
  return roles;
}
}  // namespace

std::string_view OutcomeName(RegionContact::Outcome outcome) {
  switch (outcome) {
    case RegionContact::Outcome::kMerged:
      return "merged";
    case RegionContact::Outcome::kSparse:
      return "sparse";
    case RegionContact::Outcome::kNarrow:
      return "narrow";
    case RegionContact::Outcome::kAlongGap:
      return "along a gap";
    case RegionContact::Outcome::kNoNeck:
      return "no neck";
  }
  return "merged";
}

std::string_view BoneName(Bone bone) {
  switch (bone) {
    case Bone::kTibia: return "tibia";
    case Bone::kFibula: return "fibula";
    case Bone::kTalus: return "talus";
    case Bone::kOther: return "other";
  }
  return "other";
}

Result<SegmentResult> Segment(const Volume& ct, const SegmentOptions& options, const Progress& progress) {
  if (ct.empty() || ct.voxels.size() != static_cast<size_t>(ct.geometry.VoxelCount())) {
    return MakeError(ErrorCode::kInvalidArgument, "CT volume is empty or its size does not match its geometry");
  }
  if (!(options.sensitivity > 0 && options.sensitivity <= 1)) {
    return MakeError(ErrorCode::kInvalidArgument, "sensitivity must be in (0, 1]");
  }
  SegmentResult result;
  const double voxel_mm3 = ct.geometry.spacing_mm.prod();
  auto step_start = Clock::now();
  auto finish_step = [&](const char* name) {
    result.timings_s.emplace_back(name, Seconds(step_start));
    step_start = Clock::now();
  };

  FRACRECON_ASSIGN_OR_RETURN(FloatVolume smoothed, SmoothGaussian(ct, options.smoothing_sigma_mm));
  finish_step("smooth");
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("segmentation"));
  progress.Report(0.1, "scan levels");
  FRACRECON_ASSIGN_OR_RETURN(result.levels, EstimateScanLevels(smoothed, options.levels));
  result.levels.masked_background = MaskedBackground(ct);
  const ScanLevels& levels = result.levels;

  // Candidate bone: probability >= 1 - sensitivity, i.e. HU above the
  // logistic's corresponding level; then in-plane cavities filled.
  const double width = std::max(levels.soft_tissue_sigma_hu, 15.0);
  const double p_min = 1.0 - options.sensitivity;
  const double candidate_hu = levels.bone_threshold_hu +
      (p_min <= 0 ? -1e9 : width * std::log(p_min / std::max(1e-9, 1.0 - p_min)));
  Mask candidates(ct.geometry, 0), cortical(ct.geometry, 0), holes(ct.geometry, 0);
  ParallelVoxels(smoothed.voxels.size(), [&](size_t begin, size_t end) {
    for (size_t i = begin; i < end; ++i) {
      candidates.voxels[i] = smoothed.voxels[i] >= candidate_hu;
      cortical.voxels[i] = smoothed.voxels[i] >= levels.cortical_threshold_hu;
    }
  });
  FillSliceHoles(candidates, holes);
  Mask gaps(ct.geometry, 0);
  if (options.split_at_gaps) {
    gaps = FindFractureGaps(smoothed, candidates, levels, options.gaps);
    ParallelVoxels(gaps.voxels.size(), [&](size_t begin, size_t end) {
      for (size_t i = begin; i < end; ++i) {
        if (gaps.voxels[i]) cortical.voxels[i] = 0;
      }
    });
    result.gap_voxels = std::count(gaps.voxels.begin(), gaps.voxels.end(), uint8_t{1});
  }
  finish_step("classify");
  progress.Report(0.2, "seeds");

  // Seeds, depth and the components below involve only bone (candidate or
  // cortical voxels), so they are computed inside the bone's bounding box
  // and pasted back: outside it every mask is empty, the depth is 0 and no
  // label is set. The box keeps a 2-voxel margin of background so the
  // distance map sees the same bone surface as on the whole grid.
  const Box box = BoundingBox(candidates, cortical, 2);
  if ((box.size().array() <= 0).any()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "no cortical bone found (threshold " + std::to_string(levels.cortical_threshold_hu) + " HU)");
  }
  const Mask box_candidates = Crop(candidates, box);
  const auto min_seed_voxels = static_cast<int64_t>(std::ceil(options.min_seed_mm3 / voxel_mm3));
  FRACRECON_ASSIGN_OR_RETURN(const Components cortical_seeds,
                             ConnectedComponents(Crop(cortical, box), false, min_seed_voxels));
  std::optional<FloatVolume> depth;
  std::optional<Components> cores;        // box grid
  std::vector<uint8_t> cortical_in_core;  // per cortical seed: lies in a piece of bone that holds a core
  std::vector<std::pair<int, int>> shaft_pairs;  // core labels cut apart between two shafts
  FloatVolume box_depth;                  // depth on the box grid
  const auto min_core_voxels = static_cast<int64_t>(std::ceil(options.min_core_mm3 / voxel_mm3));
  if (options.core_depth_mm > 0) {
    // Depth inside bone, fracture gaps counted as outside. ITK's Maurer map
    // computes in float from indices relative to the image start, so its last
    // bits depend on where the image starts: it runs on the box extended to
    // index 0 ([0, box.hi)), which gives the same values as the whole grid.
    const Box depth_box{Eigen::Vector3i::Zero(), box.hi};
    const Mask depth_candidates = Crop(candidates, depth_box);
    const Mask depth_gaps = Crop(gaps, depth_box);
    Mask depth_bone(depth_candidates.geometry, 0);
    ParallelVoxels(depth_bone.voxels.size(), [&](size_t begin, size_t end) {
      for (size_t i = begin; i < end; ++i)
        depth_bone.voxels[i] = depth_candidates.voxels[i] && !depth_gaps.voxels[i];
    });
    {
      FRACRECON_ASSIGN_OR_RETURN(FloatVolume depth_map, SignedDistance(depth_bone));
      box_depth = Crop(depth_map, box);  // box is also an index box of depth_box's grid
    }
    const Mask bone = Crop(depth_bone, box);
    Mask core(bone.geometry, 0);
    ParallelVoxels(core.voxels.size(), [&](size_t begin, size_t end) {
      for (size_t i = begin; i < end; ++i) {
        box_depth.voxels[i] = std::max(0.0f, -box_depth.voxels[i]);
        core.voxels[i] = box_depth.voxels[i] >= options.core_depth_mm;
      }
    });
    depth.emplace(ct.geometry, 0.0f);
    Paste(box_depth, box, *depth);
    FRACRECON_ASSIGN_OR_RETURN(cores, ConnectedComponents(core, false, min_core_voxels));
    if (options.shaft_split && options.label_bones) {
      const ProximalEnd end = ProximalEndOf(ct.geometry);
      const double pixel_mm2 = ct.geometry.spacing_mm.prod() / ct.geometry.spacing_mm[end.axis];
      FRACRECON_ASSIGN_OR_RETURN(
          ShaftSplit shafts,
          SplitCoresAtShafts(
              *cores, box_depth,
              {.axis = end.axis,
               .proximal_slice = end.index - box.lo[end.axis],
               .min_section_voxels = std::max<int64_t>(
                   1, static_cast<int64_t>(std::ceil(options.min_shaft_section_mm2 / pixel_mm2))),
               .max_section_ratio = options.fibula_max_section_ratio}));
      cores = std::move(shafts.cores);
      shaft_pairs = std::move(shafts.apart);
      result.shaft_cuts = static_cast<int>(shaft_pairs.size());
    }
    // The cortical components lying in a piece of bone that holds no core
    // (thin bone) stay seeds beside the cores.
    FRACRECON_ASSIGN_OR_RETURN(Components pieces, ConnectedComponents(bone, false, 1));
    std::vector<uint8_t> piece_has_core(pieces.voxels.size() + 1, 0);
    for (size_t i = 0; i < core.voxels.size(); ++i) {
      if (cores->labels.voxels[i]) piece_has_core[pieces.labels.voxels[i]] = 1;
    }
    cortical_in_core.assign(cortical_seeds.voxels.size() + 1, 0);
    for (size_t i = 0; i < core.voxels.size(); ++i) {
      const uint16_t seed = cortical_seeds.labels.voxels[i];
      if (seed && piece_has_core[pieces.labels.voxels[i]]) cortical_in_core[seed] = 1;
    }
  }
  finish_step("seeds");
  std::optional<SplitCores> split;  // the cores cut at necks (decision 0077)
  if (cores && options.core_neck_fraction > 0) {
    FRACRECON_ASSIGN_OR_RETURN(
        split, SplitCoresAtNecks(*cores, box_depth,
                                 {.fraction = options.core_neck_fraction, .min_voxels = min_core_voxels}));
    finish_step("necks");
  }
  box_depth = FloatVolume{};  // the whole-grid `depth` serves from here on
  // Seeds: the cores (or the cortical components without a depth map), plus
  // the cortical components in thin bone; grown into the candidates; bone no
  // seed reached (e.g. a small cancellous fragment) becomes regions of its own.
  const auto min_fragment_voxels = static_cast<int64_t>(std::ceil(options.min_fragment_mm3 / voxel_mm3));
  auto seed_and_grow = [&](const Components* core_seeds, LabelVolume& labels, int& label_count) -> Status {
    LabelVolume box_seeds;
    if (core_seeds == nullptr) {
      box_seeds = cortical_seeds.labels;
      label_count = static_cast<int>(cortical_seeds.voxels.size());
    } else {
      std::vector<uint16_t> extra(cortical_seeds.voxels.size() + 1, 0);
      int next = static_cast<int>(core_seeds->voxels.size());
      for (size_t l = 1; l < cortical_in_core.size(); ++l) {
        if (!cortical_in_core[l] && next < 65535) extra[l] = static_cast<uint16_t>(++next);
      }
      box_seeds = core_seeds->labels;
      for (size_t i = 0; i < box_seeds.voxels.size(); ++i) {
        if (!box_seeds.voxels[i]) box_seeds.voxels[i] = extra[cortical_seeds.labels.voxels[i]];
      }
      label_count = next;
    }
    result.seeds = label_count;
    if (label_count == 0) {
      return MakeError(
          ErrorCode::kInvalidArgument,
          "no cortical bone found (threshold " + std::to_string(levels.cortical_threshold_hu) + " HU)");
    }
    labels = LabelVolume(ct.geometry, 0);
    Paste(box_seeds, box, labels);
    const auto max_region_voxels =
        options.max_region_mm3 > 0 ? static_cast<int64_t>(options.max_region_mm3 / voxel_mm3) : int64_t{0};
    Grower(smoothed, candidates, holes, gaps, depth ? &*depth : nullptr, levels, options, labels)
        .Run(label_count, max_region_voxels);
    // Candidates lie inside the box (see the seeds above).
    LabelVolume box_labels = Crop(labels, box);
    Mask unreached(box_labels.geometry, 0);
    ParallelVoxels(unreached.voxels.size(), [&](size_t begin, size_t end) {
      for (size_t i = begin; i < end; ++i)
        unreached.voxels[i] = box_candidates.voxels[i] && !box_labels.voxels[i];
    });
    FRACRECON_ASSIGN_OR_RETURN(Components orphans,
                               ConnectedComponents(unreached, false, min_fragment_voxels));
    if (label_count + orphans.voxels.size() > 65535) {
      return MakeError(ErrorCode::kResourceExhausted, "more than 65535 bone regions");
    }
    ParallelVoxels(box_labels.voxels.size(), [&](size_t begin, size_t end) {
      for (size_t i = begin; i < end; ++i) {
        if (orphans.labels.voxels[i])
          box_labels.voxels[i] = static_cast<uint16_t>(label_count + orphans.labels.voxels[i]);
      }
    });
    Paste(box_labels, box, labels);
    label_count += static_cast<int>(orphans.voxels.size());
    return Status{};
  };
  // The bones as the grown regions show them: the talus and the fibula stay
  // separate bones in the merge (SegmentOptions::joint_neck_fraction), and
  // the cores are cut at necks (decision 0077), on an ankle scan only.
  auto provisional_bones = [&](const LabelVolume& labels) {
    BoneRoles roles;
    if (!options.label_bones) return roles;
    std::map<int, RegionStats> grown = CollectStats(labels);
    const std::vector<int> by_size = RegionsBySize(grown, min_fragment_voxels, nullptr);
    if (!by_size.empty()) roles = IdentifyBones(labels, by_size, grown, options);
    return roles;
  };
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("segmentation"));
  progress.Report(0.3, "growing");

  LabelVolume labels;
  int label_count = 0;
  FRACRECON_RETURN_IF_ERROR(seed_and_grow(cores ? &*cores : nullptr, labels, label_count));
  const bool cut_any = split && !split->necks.empty();
  BoneRoles provisional;
  if (options.joint_neck_fraction > 0 || cut_any) provisional = provisional_bones(labels);
  finish_step("grow");
  std::vector<std::pair<int, int>> necks = shaft_pairs;  // seed labels kept apart at a neck or between shafts
  if (cut_any && AnkleScan(provisional, RegionMaxDepths(labels, *depth, label_count))) {
    // A pelvis has real necks between parts of one bone (FracSegNet mean
    // Dice 0.899 -> 0.835 with the cut everywhere): an ankle scan only.
    FRACRECON_RETURN_IF_ERROR(seed_and_grow(&split->cores, labels, label_count));
    necks = split->necks;
    AddSplitPairs(cores->labels, split->cores.labels, shaft_pairs, necks);
    result.neck_cuts = static_cast<int>(necks.size());
    provisional = provisional_bones(labels);
    finish_step("regrow");
  }
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("segmentation"));
  progress.Report(0.7, "merging");

  result.merges = MergeRegions(labels, smoothed, holes, gaps, depth ? &*depth : nullptr, levels, options,
                               label_count, provisional, necks, result.contacts);
  finish_step("merge");
  RefineBoundary(labels, smoothed,
                 EdgeModelOf(levels, options.boundary_level_fraction, options.boundary_thin_cortex),
                 options.boundary_passes, options.boundary_reach_mm, options.boundary_grow);
  finish_step("refine");
  progress.Report(0.8, "labelling bones");

  // Regions, specks dropped.
  std::map<int, RegionStats> stats = CollectStats(labels);
  const std::vector<int> by_size = RegionsBySize(stats, min_fragment_voxels, &result.dropped_specks);
  int base = -1, fibula = -1, talus = -1;
  if (options.label_bones && !by_size.empty()) {
    const BoneRoles roles = IdentifyBones(labels, by_size, stats, options);
    base = roles.base;
    fibula = roles.fibula;
    talus = roles.talus;
    if (roles.base_from_size) {
      result.warnings.push_back("no bone reaches the proximal end of the field of view; the largest region is taken as the base");
    }
  } else if (!by_size.empty()) {
    base = by_size[0];
  }
  auto world_centroid = [&](const RegionStats& s) { return WorldCentroid(ct.geometry, s); };

  // Final label order: base, other tibial fragments by size, fibula, talus.
  std::vector<std::pair<int, Bone>> order;
  if (base >= 0) order.emplace_back(base, Bone::kTibia);
  for (int l : by_size) {
    if (l != base && l != fibula && l != talus) order.emplace_back(l, options.label_bones ? Bone::kTibia : Bone::kOther);
  }
  if (fibula >= 0) order.emplace_back(fibula, Bone::kFibula);
  if (talus >= 0) order.emplace_back(talus, Bone::kTalus);
  std::vector<uint16_t> remap(static_cast<size_t>(label_count) + 1, 0);
  for (size_t r = 0; r < order.size(); ++r) {
    const int old = order[r].first;
    remap[static_cast<size_t>(old)] = static_cast<uint16_t>(r + 1);
    const RegionStats& s = stats[old];
    SegmentedRegion region;
    region.label = static_cast<int>(r + 1);
    region.bone = order[r].second;
    region.base = old == base;
    region.voxels = s.voxels;
    region.volume_mm3 = static_cast<double>(s.voxels) * voxel_mm3;
    region.centroid_mm = world_centroid(s);
    region.bbox_min = {s.lo.x(), s.lo.y(), s.lo.z()};
    region.bbox_max = {s.hi.x(), s.hi.y(), s.hi.z()};
    result.regions.push_back(region);
  }
  for (auto& l : labels.voxels) l = remap[l];
  result.labels = std::move(labels);
  finish_step("label");
  progress.Report(1.0, "segmentation done");
  return result;
}

}  // namespace fracrecon::segment
