#include "engine/segment/fracture_gaps.h"

#include <algorithm>
#include <array>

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
  const int radius = std::clamp(options.max_radius_voxels, 1, 3);
  const float soft = static_cast<float>(levels.soft_tissue_hu);
  const float fraction = static_cast<float>(options.contrast_fraction);
  const float min_contrast = static_cast<float>(options.min_contrast_hu);
  tbb::parallel_for(tbb::blocked_range<int>(0, n.z()), [&](const tbb::blocked_range<int>& range) {
    for (int k = range.begin(); k < range.end(); ++k)
      for (int j = 0; j < n.y(); ++j)
        for (int i = 0; i < n.x(); ++i) {
          const int64_t p = smoothed.LinearIndex(i, j, k);
          if (!candidates.voxels[static_cast<size_t>(p)]) continue;
          const float hu = smoothed.voxels[static_cast<size_t>(p)];
          bool gap = false;
          auto inside = [&](const Eigen::Vector3i& a) { return (a.array() >= 0).all() && (a.array() < n.array()).all(); };
          auto value = [&](const Eigen::Vector3i& a) { return smoothed.at(a.x(), a.y(), a.z()); };
          const Eigen::Vector3i c(i, j, k);
          for (const Eigen::Vector3i& d : directions) {
            float near_max = 0;  // brighter of the two samples at r - 1 (r > 1)
            for (int r = 1; r <= radius && !gap; ++r) {
              const Eigen::Vector3i a = c + r * d, b = c - r * d;
              if (!inside(a) || !inside(b)) break;
              const float side = std::min(value(a), value(b));
              const float contrast = side - hu;
              // Beyond one voxel the valley must already rise (by a quarter) on one side at
              // r - 1: a gap two voxels wide passes, but not the inner face
              // of a curved shell, where a chord tangent to it reaches the
              // cortex at both ends over a flat interior.
              gap = contrast > min_contrast && contrast > fraction * (side - soft) &&
                    (r == 1 || near_max - hu > 0.25f * contrast);
              near_max = std::max(value(a), value(b));
            }
            if (gap) break;
          }
          gaps.voxels[static_cast<size_t>(p)] = gap;
        }
  });
  return gaps;
}

}  // namespace fracrecon::segment
