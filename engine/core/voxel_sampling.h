// Trilinear interpolation in a voxel grid, shared by the stages that read
// intensities between voxel centres (segmentation boundary, surface edge
// snapping, classification profiles).
#pragma once

#include <algorithm>
#include <cmath>

#include <Eigen/Core>

#include "engine/core/volume.h"

namespace fracrecon {

// Trilinear value at a continuous voxel index; indices are clamped to the
// grid, so points beyond it read its border.
template <typename T>
double SampleTrilinearAtIndex(const VoxelGrid<T>& grid, const Eigen::Vector3d& index) {
  const Eigen::Vector3i& n = grid.geometry.size;
  int i0[3];
  double w[3];
  for (int a = 0; a < 3; ++a) {
    const double x = std::clamp(index(a), 0.0, static_cast<double>(n(a) - 1));
    i0[a] = std::min(static_cast<int>(std::floor(x)), std::max(n(a) - 2, 0));
    w[a] = std::clamp(x - i0[a], 0.0, 1.0);
  }
  auto at = [&](int di, int dj, int dk) {
    const int i = std::min(i0[0] + di, n(0) - 1), j = std::min(i0[1] + dj, n(1) - 1),
              k = std::min(i0[2] + dk, n(2) - 1);
    return static_cast<double>(grid.at(i, j, k));
  };
  const double c00 = at(0, 0, 0) * (1 - w[0]) + at(1, 0, 0) * w[0];
  const double c10 = at(0, 1, 0) * (1 - w[0]) + at(1, 1, 0) * w[0];
  const double c01 = at(0, 0, 1) * (1 - w[0]) + at(1, 0, 1) * w[0];
  const double c11 = at(0, 1, 1) * (1 - w[0]) + at(1, 1, 1) * w[0];
  const double c0 = c00 * (1 - w[1]) + c10 * w[1];
  const double c1 = c01 * (1 - w[1]) + c11 * w[1];
  return c0 * (1 - w[2]) + c1 * w[2];
}

// Trilinear value at a world point (LPS mm), clamped as above.
template <typename T>
double SampleTrilinear(const VoxelGrid<T>& grid, const Eigen::Vector3d& world_mm) {
  return SampleTrilinearAtIndex(grid, grid.geometry.WorldToIndex(world_mm));
}

}  // namespace fracrecon
