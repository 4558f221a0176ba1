#include "engine/phantom/fracture_partition.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "engine/phantom/random.h"
#include "engine/phantom/smooth_noise.h"

namespace fracrecon::phantom {
namespace {

constexpr uint8_t kNone = 255;

struct Labels {
  std::vector<uint8_t> first, second, third;  // per distal voxel
  std::vector<float> m2, m3;                  // (d2 - d1) / 2, (d3 - d1) / 2
};

int Find(std::vector<int32_t>& parent, int32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

}  // namespace

bool InsideFragment(const Leg& leg, const Fragment& f, const Eigen::Vector3d& p) {
  return leg.tibia.sdf.Sample(p) < 0.0f && f.cell.Sample(p) < 0.0f;
}

float FragmentField(const Leg& leg, const Fragment& f, const Eigen::Vector3d& p) {
  return std::max(leg.tibia.sdf.Sample(p), f.cell.Sample(p));
}

Result<FracturePartition> PartitionTibia(const Leg& leg, const FractureOptions& o, const Progress& progress) {
  if (o.fragments < 3 || o.fragments > kMaxPhantomFragments) {
    return MakeError(ErrorCode::kInvalidArgument, "fragments must be in 3.." +
                                                      std::to_string(kMaxPhantomFragments) + ", got " +
                                                      std::to_string(o.fragments));
  }
  if (!(o.roughness_mm >= 0.0 && o.roughness_mm <= 3.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "roughness must be in [0, 3] mm");
  }
  if (!(o.gap_mm >= 0.0 && o.gap_mm <= 2.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "fracture gap must be in [0, 2] mm");
  }
  const ScalarGrid& tib = leg.tibia.sdf;
  const double h = tib.spacing_mm;
  const Eigen::Vector3i n = tib.size;
  const int cells = o.fragments - 1;  // distal cells; label 0 is the base
  Rng rng = MakeRng(o.seed, "fracture");

  FracturePartition out;
  // The base cut: a tilted plane with a low-frequency undulation.
  const double s_cut = Uniform(rng, o.cut_height_min_mm, o.cut_height_max_mm);
  const double tilt = Uniform(rng, 0.0, o.cut_tilt_max_deg) * std::numbers::pi / 180.0;
  const double phi = Uniform(rng, 0.0, 2.0 * std::numbers::pi);
  const Eigen::Vector3d across = std::cos(phi) * leg.medial + std::sin(phi) * leg.anterior;
  out.cut_normal = (std::cos(tilt) * leg.superior + std::sin(tilt) * across).normalized();
  out.cut_point_mm = leg.plafond_mm + s_cut * leg.superior;
  constexpr double kWaveMm = 2.5;
  const FractalNoise wave(SubSeed(o.seed, "cut-wave"), {.wavelength_mm = 25.0, .octaves = 2, .gain = 0.5});
  const VectorNoise warp(SubSeed(o.seed, "roughness"),
                         {.wavelength_mm = o.roughness_wavelength_mm, .octaves = 3, .gain = 0.35});
  const double s_limit = s_cut + 40.0 * std::tan(tilt) + 3.0 * kWaveMm + 3.0 * o.roughness_mm + 4.0;

  // Slices [0, k_limit) can hold distal fragments; above, everything is base.
  int k_limit = n.z();
  for (int k = 0; k < n.z(); ++k) {
    double smin = std::numeric_limits<double>::infinity();
    for (int c = 0; c < 4; ++c) {
      smin = std::min(smin, leg.HeightOf(tib.Point((c & 1) ? n.x() - 1 : 0, (c & 2) ? n.y() - 1 : 0, k)));
    }
    if (smin > s_limit) {
      k_limit = k;
      break;
    }
  }
  const int64_t distal = int64_t{n.x()} * n.y() * k_limit;
  // Band voxels (inside the bone or within 2 voxels of it) of the distal slabs,
  // with their warped position and cut value cached across seed draws.
  std::vector<int64_t> band;
  for (int64_t v = 0; v < distal; ++v) {
    if (tib.values[static_cast<size_t>(v)] < 2.0 * h) band.push_back(v);
  }
  std::vector<Eigen::Vector3f> warped(band.size());
  std::vector<float> cut_value(band.size());
  auto point_of = [&](int64_t v) {
    const int i = static_cast<int>(v % n.x());
    const int j = static_cast<int>((v / n.x()) % n.y());
    const int k = static_cast<int>(v / (int64_t{n.x()} * n.y()));
    return tib.Point(i, j, k);
  };
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, band.size(), 4096), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t b = r.begin(); b != r.end(); ++b) {
          const Eigen::Vector3d p = point_of(band[b]);
          const Eigen::Vector3d q = p + o.roughness_mm * warp(p);
          warped[b] = q.cast<float>();
          cut_value[b] = static_cast<float>((q - out.cut_point_mm).dot(out.cut_normal) + kWaveMm * wave(q));
        }
      });
  progress.Report(0.2, "fracture: roughness field");

  // Seed candidates: bone interior below the cut.
  std::vector<size_t> candidates;
  for (size_t b = 0; b < band.size(); ++b) {
    if (tib.values[static_cast<size_t>(band[b])] < -1.0f && cut_value[b] < -2.0f) candidates.push_back(b);
  }
  if (candidates.size() < static_cast<size_t>(cells) * 10) {
    return MakeError(ErrorCode::kInconsistent,
                     "fracture: the distal tibia below the cut is too small to split");
  }
  const double distal_volume = static_cast<double>(candidates.size()) * h * h * h;
  const int64_t min_voxels = static_cast<int64_t>(std::ceil(o.min_fragment_mm3 / (h * h * h)));

  Labels lab;
  lab.first.assign(static_cast<size_t>(distal), kNone);
  lab.second.assign(static_cast<size_t>(distal), kNone);
  lab.third.assign(static_cast<size_t>(distal), kNone);
  lab.m2.assign(static_cast<size_t>(distal), 0.0f);
  lab.m3.assign(static_cast<size_t>(distal), 0.0f);
  std::vector<int64_t> counts;
  bool qualified = false;
  for (int attempt = 1; attempt <= o.max_attempts && !qualified; ++attempt) {
    FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("fracture partition"));
    out.attempts = attempt;
    // Seeds with a minimum spacing, and additive weights (uneven sizes).
    double d_min = 0.75 * std::cbrt(distal_volume / cells);
    std::vector<Eigen::Vector3d> seeds;
    int tries = 0;
    while (static_cast<int>(seeds.size()) < cells) {
      const Eigen::Vector3d p = point_of(band[candidates[rng() % candidates.size()]]);
      bool ok = true;
      for (const auto& s : seeds) ok = ok && (s - p).norm() >= d_min;
      if (ok) seeds.push_back(p);
      if (++tries % 2000 == 0) d_min *= 0.85;
    }
    std::vector<double> weight(static_cast<size_t>(cells));
    for (double& w : weight) w = Uniform(rng, 0.0, 0.35 * d_min);

    tbb::parallel_for(tbb::blocked_range<size_t>(0, band.size(), 4096),
                      [&](const tbb::blocked_range<size_t>& r) {
                        std::array<double, kMaxPhantomFragments> d{};  // labels 0..cells
                        for (size_t b = r.begin(); b != r.end(); ++b) {
                          const Eigen::Vector3d q = warped[b].cast<double>();
                          double dmin = std::numeric_limits<double>::infinity();
                          for (int c = 0; c < cells; ++c) {
                            d[c + 1] = (q - seeds[c]).norm() - weight[c];
                            dmin = std::min(dmin, d[c + 1]);
                          }
                          d[0] = dmin - 2.0 * cut_value[b];  // base wins above the cut, by margin = cut value
                          int best[3] = {-1, -1, -1};
                          for (int c = 0; c <= cells; ++c) {
                            if (best[0] < 0 || d[c] < d[best[0]]) {
                              best[2] = best[1];
                              best[1] = best[0];
                              best[0] = c;
                            } else if (best[1] < 0 || d[c] < d[best[1]]) {
                              best[2] = best[1];
                              best[1] = c;
                            } else if (best[2] < 0 || d[c] < d[best[2]]) {
                              best[2] = c;
                            }
                          }
                          const size_t v = static_cast<size_t>(band[b]);
                          lab.first[v] = static_cast<uint8_t>(best[0]);
                          lab.second[v] = static_cast<uint8_t>(best[1]);
                          lab.third[v] = static_cast<uint8_t>(best[2]);
                          lab.m2[v] = static_cast<float>(std::max(0.5 * (d[best[1]] - d[best[0]]), 1e-4));
                          lab.m3[v] = static_cast<float>(0.5 * (d[best[2]] - d[best[0]]));
                        }
                      });

    // Islands: 6-connected components per label inside the bone; all but the
    // kept one of each label join the neighbour label they touch most.
    const int64_t nxy = int64_t{n.x()} * n.y();
    auto inside = [&](int64_t v) { return tib.values[static_cast<size_t>(v)] < 0.0f; };
    bool changed = true;
    for (int pass = 0; pass < 6 && changed; ++pass) {
      changed = false;
      std::vector<int32_t> parent(static_cast<size_t>(distal), -1);
      for (int64_t v = 0; v < distal; ++v) {
        if (!inside(v)) continue;
        parent[v] = static_cast<int32_t>(v);
        const int64_t i = v % n.x(), j = (v / n.x()) % n.y(), k = v / nxy;
        const int64_t nb[3] = {i > 0 ? v - 1 : -1, j > 0 ? v - n.x() : -1, k > 0 ? v - nxy : -1};
        for (const int64_t u : nb) {
          if (u < 0 || parent[u] < 0 || lab.first[u] != lab.first[v]) continue;
          const int32_t a = Find(parent, static_cast<int32_t>(u)), c = Find(parent, static_cast<int32_t>(v));
          if (a != c) parent[std::max(a, c)] = std::min(a, c);
        }
      }
      std::vector<int64_t> size(static_cast<size_t>(distal), 0);
      std::vector<uint8_t> touches_top(static_cast<size_t>(distal), 0);
      for (int64_t v = 0; v < distal; ++v) {
        if (parent[v] < 0) continue;
        const int32_t root = Find(parent, static_cast<int32_t>(v));
        ++size[root];
        if (v / nxy == k_limit - 1) touches_top[root] = 1;
      }
      // The kept component of each label is its largest; when slabs above
      // hold more base, every base component reaching them is kept instead
      // (they join through the shaft).
      // (Only if bone remains above the distal slabs; the cap may remove it.)
      bool anchored_base = false;
      for (int64_t v = distal; v < tib.VoxelCount() && !anchored_base; ++v) anchored_base = inside(v);
      std::vector<int32_t> largest(static_cast<size_t>(cells + 1), -1);
      for (int64_t v = 0; v < distal; ++v) {
        if (parent[v] != v) continue;
        const int l = lab.first[v];
        if (l == 0 && anchored_base) continue;
        if (largest[l] < 0 || size[v] > size[largest[l]]) largest[l] = static_cast<int32_t>(v);
      }
      auto kept = [&](int32_t root) {
        const int l = lab.first[root];
        return (l == 0 && anchored_base) ? touches_top[root] != 0 : largest[l] == root;
      };
      std::vector<std::array<int32_t, kMaxPhantomFragments>> votes;  // per island root, face counts per label
      std::vector<int32_t> island_of(static_cast<size_t>(distal), -1);
      std::vector<int32_t> roots;
      for (int64_t v = 0; v < distal; ++v) {
        if (parent[v] < 0) continue;
        const int32_t root = Find(parent, static_cast<int32_t>(v));
        if (kept(root)) continue;
        if (island_of[root] < 0) {
          island_of[root] = static_cast<int32_t>(roots.size());
          roots.push_back(root);
          votes.push_back({});
        }
        const int64_t i = v % n.x(), j = (v / n.x()) % n.y(), k = v / nxy;
        const int64_t nb[6] = {i > 0 ? v - 1 : -1,     i + 1 < n.x() ? v + 1 : -1,
                               j > 0 ? v - n.x() : -1, j + 1 < n.y() ? v + n.x() : -1,
                               k > 0 ? v - nxy : -1,   k + 1 < k_limit ? v + nxy : -1};
        for (const int64_t u : nb) {
          if (u >= 0 && inside(u) && lab.first[u] != lab.first[v]) ++votes[island_of[root]][lab.first[u]];
        }
      }
      std::vector<int> decision(roots.size(), -1);  // per island, the label it joins
      for (size_t s = 0; s < roots.size(); ++s) {
        const auto& vote = votes[s];
        const int best =
            static_cast<int>(std::max_element(vote.begin(), vote.begin() + cells + 1) - vote.begin());
        decision[s] = vote[best] == 0 ? -1 : best;  // -1: a separate piece of bone; leave it
      }
      for (int64_t v = 0; v < distal; ++v) {
        if (parent[v] < 0) continue;
        const int32_t root = Find(parent, static_cast<int32_t>(v));
        if (island_of[root] < 0) continue;
        const int to = decision[static_cast<size_t>(island_of[root])];
        if (to < 0 || to == lab.first[v]) continue;
        lab.third[v] = lab.second[v];
        lab.m3[v] = std::max(lab.m3[v], static_cast<float>(h));
        lab.second[v] = lab.first[v];
        lab.first[v] = static_cast<uint8_t>(to);
        lab.m2[v] = static_cast<float>(0.5 * h);
        changed = true;
      }
      if (changed) out.islands_merged += static_cast<int>(roots.size());
    }

    // Sizes.
    counts.assign(static_cast<size_t>(cells + 1), 0);
    for (int64_t v = 0; v < distal; ++v) {
      if (inside(v)) ++counts[lab.first[v]];
    }
    // Bone above the distal slabs is base too.
    for (int64_t v = distal; v < tib.VoxelCount(); ++v) counts[0] += inside(v) ? 1 : 0;
    qualified = true;
    for (int c = 0; c <= cells; ++c) qualified = qualified && counts[c] >= min_voxels;
    if (qualified) out.seeds_mm = seeds;
    progress.Report(0.2 + 0.6 * attempt / o.max_attempts, "fracture: seed draw");
  }
  if (!qualified) {
    return MakeError(ErrorCode::kInconsistent, "fracture: no draw of " + std::to_string(o.fragments) +
                                                   " fragments of at least " +
                                                   std::to_string(o.min_fragment_mm3) + " mm3 in " +
                                                   std::to_string(o.max_attempts) + " attempts");
  }

  // Cell functions per fragment over its box.
  out.fragments.resize(static_cast<size_t>(cells + 1));
  std::vector<Eigen::Vector3i> lo(static_cast<size_t>(cells + 1), n),
      hi(static_cast<size_t>(cells + 1), Eigen::Vector3i::Constant(-1));
  std::vector<Eigen::Vector3d> sum(static_cast<size_t>(cells + 1), Eigen::Vector3d::Zero());
  std::vector<int64_t> total(static_cast<size_t>(cells + 1), 0);
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      for (int i = 0; i < n.x(); ++i) {
        const int64_t v = tib.Index(i, j, k);
        if (tib.values[static_cast<size_t>(v)] >= 0.0f) continue;
        const int l = k < k_limit ? lab.first[static_cast<size_t>(v)] : 0;
        const Eigen::Vector3i idx(i, j, k);
        lo[l] = lo[l].cwiseMin(idx);
        hi[l] = hi[l].cwiseMax(idx);
        sum[l] += Eigen::Vector3d(i, j, k);
        ++total[l];
      }
    }
  }
  for (int f = 0; f <= cells; ++f) {
    Fragment& frag = out.fragments[f];
    frag.index = f;
    frag.voxels = total[f];
    frag.volume_mm3 = static_cast<double>(total[f]) * h * h * h;
    frag.centroid_mm = tib.origin_mm + h * sum[f] / std::max<int64_t>(1, total[f]);
    const Eigen::Vector3i a = lo[f] - Eigen::Vector3i::Constant(2), b = hi[f] + Eigen::Vector3i::Constant(2);
    frag.cell = Crop(tib, a, b);
    ScalarGrid& c = frag.cell;
    const Eigen::Vector3i off = c.OffsetIn(tib);
    tbb::parallel_for(tbb::blocked_range<int>(0, c.size.z()), [&](const tbb::blocked_range<int>& r) {
      for (int kk = r.begin(); kk != r.end(); ++kk) {
        const int k = kk + off.z();
        for (int jj = 0; jj < c.size.y(); ++jj) {
          for (int ii = 0; ii < c.size.x(); ++ii) {
            float value;
            if (k >= k_limit) {
              value = f == 0 ? -10.0f : 10.0f;
            } else {
              const size_t v = static_cast<size_t>(tib.Index(ii + off.x(), jj + off.y(), k));
              if (lab.first[v] == kNone)
                value = static_cast<float>(2.0 * h);
              else if (lab.first[v] == f)
                value = -lab.m2[v];
              else if (lab.second[v] == f)
                value = lab.m2[v];
              else if (lab.third[v] == f)
                value = lab.m3[v];
              else
                value = lab.m3[v] + static_cast<float>(h);
            }
            // The outermost layer reads as outside, so samples beyond the box
            // (clamped to it) never count as inside; it is two voxels from the
            // fragment's bone, so its surface does not change.
            const bool border = ii == 0 || jj == 0 || kk == 0 || ii == c.size.x() - 1 ||
                                jj == c.size.y() - 1 || kk == c.size.z() - 1;
            c.at(ii, jj, kk) = border ? std::max(value, static_cast<float>(h)) : value;
          }
        }
      }
    });
  }
  if (o.gap_mm > 0.0) OpenFractureGaps(leg, o.gap_mm, out);
  progress.Report(1.0, "fracture partition");
  return out;
}

void OpenFractureGaps(const Leg& leg, double gap_mm, FracturePartition& partition) {
  if (!(gap_mm > 0.0)) return;
  const ScalarGrid& tib = leg.tibia.sdf;
  for (Fragment& frag : partition.fragments) {
    const ScalarGrid original = frag.cell;
    ScalarGrid& c = frag.cell;
    const double h = c.spacing_mm;
    const Eigen::Vector3i n = c.size;
    const Eigen::Vector3i off = c.OffsetIn(tib);
    // Per slice (k) partial sums, combined in slice order: deterministic.
    std::vector<int64_t> count(static_cast<size_t>(n.z()), 0);
    std::vector<Eigen::Vector3d> sum(static_cast<size_t>(n.z()), Eigen::Vector3d::Zero());
    tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& r) {
      for (int k = r.begin(); k != r.end(); ++k) {
        for (int j = 0; j < n.y(); ++j) {
          for (int i = 0; i < n.x(); ++i) {
            // The border layer stays outside (see PartitionTibia).
            if (i == 0 || j == 0 || k == 0 || i == n.x() - 1 || j == n.y() - 1 || k == n.z() - 1) continue;
            const Eigen::Vector3d grad((original.at(i + 1, j, k) - original.at(i - 1, j, k)) / (2.0 * h),
                                       (original.at(i, j + 1, k) - original.at(i, j - 1, k)) / (2.0 * h),
                                       (original.at(i, j, k + 1) - original.at(i, j, k - 1)) / (2.0 * h));
            // Clamped: across the base's cap region the cell jumps (+-10 mm), not a cut.
            const double g = std::min(grad.norm(), 2.0);
            const float value = static_cast<float>(original.at(i, j, k) + 0.5 * gap_mm * g);
            c.at(i, j, k) = value;
            if (value < 0.0f && tib.at(i + off.x(), j + off.y(), k + off.z()) < 0.0f) {
              ++count[static_cast<size_t>(k)];
              sum[static_cast<size_t>(k)] += Eigen::Vector3d(i + off.x(), j + off.y(), k + off.z());
            }
          }
        }
      }
    });
    int64_t total = 0;
    Eigen::Vector3d index_sum = Eigen::Vector3d::Zero();
    for (int k = 0; k < n.z(); ++k) {
      total += count[static_cast<size_t>(k)];
      index_sum += sum[static_cast<size_t>(k)];
    }
    frag.voxels = total;
    frag.volume_mm3 = static_cast<double>(total) * h * h * h;
    frag.centroid_mm = tib.origin_mm + h * index_sum / static_cast<double>(std::max<int64_t>(1, total));
  }
}

}  // namespace fracrecon::phantom
