#include "engine/segment/fracture_gaps.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace fracrecon::segment {

Mask FindFractureGaps(const FloatVolume& smoothed, const Mask& candidates, const ScanLevels& levels,
                      const GapOptions& options) {
  Mask gaps(smoothed.geometry, 0);
  const Eigen::Vector3i n = smoothed.geometry.size;
  // The 13 directions of the 26-neighbourhood, one of each opposite pair.
  std::array<Eigen::Vector3i, 13> directions;
  int count = 0;
  for (int dk = -1; dk <= 1; ++dk)
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        const Eigen::Vector3i d(di, dj, dk);
        if (d == Eigen::Vector3i::Zero()) continue;
        // Keep the half whose first non-zero component is positive.
        const int first = di != 0 ? di : (dj != 0 ? dj : dk);
        if (first > 0) directions[static_cast<size_t>(count++)] = d;
      }
  // Steps of about min_step_mm whatever the voxel size (see the header):
  // each lattice direction is taken as a multiple of itself.
  for (auto& d : directions) {
    const double step_mm = d.cast<double>().cwiseProduct(smoothed.geometry.spacing_mm).norm();
    d *= static_cast<int>(std::clamp(std::lround(options.min_step_mm / std::max(step_mm, 1e-6)), 1L, 4L));
  }
  const int radius = std::clamp(options.max_radius_voxels, 1, 3);
  const float soft = static_cast<float>(levels.soft_tissue_hu);
  const float fraction = static_cast<float>(options.contrast_fraction);
  const float min_contrast = static_cast<float>(options.min_contrast_hu);
  const bool uneven = options.uneven_flanks;
  // Uneven flanks must both be cortical (see the header): against the dense
  // level alone, a cancellous voxel beside the inner face of a cortex with a
  // trabecular peak two steps the other way passed.
  const float cortical = static_cast<float>(levels.cortical_threshold_hu);
  // Dense bone on both sides (see the header): a valley between cancellous
  // sides is as deep as the trabecular texture.
  const float dense = static_cast<float>(levels.bone_threshold_hu + options.dense_side_fraction *
                                                   (levels.cortical_threshold_hu - levels.bone_threshold_hu));
  // Linear offsets of the directions; bounds are checked per axis on the
  // integer index (the same samples as indexing by (i, j, k)).
  const int64_t stride_y = n.x(), stride_z = int64_t{n.x()} * n.y();
  std::array<int64_t, 13> offsets;
  for (size_t d = 0; d < directions.size(); ++d) {
    offsets[d] = directions[d].x() + stride_y * directions[d].y() + stride_z * directions[d].z();
  }
  const float* v = smoothed.voxels.data();
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& range) {
    for (int k = range.begin(); k < range.end(); ++k)
      for (int j = 0; j < n.y(); ++j)
        for (int i = 0; i < n.x(); ++i) {
          const int64_t p = smoothed.LinearIndex(i, j, k);
          if (!candidates.voxels[static_cast<size_t>(p)]) continue;
          const float hu = v[p];
          // The valley test against a flank pair's darker side: deep enough,
          // and that side at least `floor` (dense, or cortical for uneven flanks).
          const auto deep_valley = [&](float side, float floor) {
            const float contrast = side - hu;
            return contrast > min_contrast && contrast > fraction * (side - soft) && side >= floor;
          };
          bool gap = false;
          for (size_t d = 0; d < directions.size() && !gap; ++d) {
            const int di = directions[d].x(), dj = directions[d].y(), dk = directions[d].z();
            // c + r d and c - r d both inside the grid.
            const auto both_inside = [&](int r) {
              return i + r * di >= 0 && i + r * di < n.x() && i - r * di >= 0 && i - r * di < n.x() &&
                     j + r * dj >= 0 && j + r * dj < n.y() && j - r * dj >= 0 && j - r * dj < n.y() &&
                     k + r * dk >= 0 && k + r * dk < n.z() && k - r * dk >= 0 && k - r * dk < n.z();
            };
            float near_max = 0;  // brighter of the two samples at r - 1 (r > 1)
            for (int r = 1; r <= radius && !gap; ++r) {
              if (!both_inside(r)) break;
              const float va = v[p + r * offsets[d]], vb = v[p - r * offsets[d]];
              const float side = std::min(va, vb);
              // Beyond one voxel the valley must already rise (by a quarter) on one side at
              // r - 1: a gap two voxels wide passes, but not the inner face
              // of a curved shell, where a chord tangent to it reaches the
              // cortex at both ends over a flat interior.
              gap = deep_valley(side, dense) && (r == 1 || near_max - hu > 0.25f * (side - hu));
              near_max = std::max(va, vb);
            }
            // Flanks at r = 1 on one side and r = 2 on the other (see the header).
            if (gap || !uneven || radius < 2 || !both_inside(2)) continue;
            gap = deep_valley(std::min(v[p + offsets[d]], v[p - 2 * offsets[d]]), cortical) ||
                  deep_valley(std::min(v[p + 2 * offsets[d]], v[p - offsets[d]]), cortical);
          }
          gaps.voxels[static_cast<size_t>(p)] = gap;
        }
  });
  return gaps;
}

}  // namespace fracrecon::segment
