#include "engine/classify/field_of_view.h"

namespace fracrecon::classify {

std::vector<uint8_t> FieldOfViewCutFaces(const Vertices& centroids, const Vertices& normals, const Volume& ct,
                                         const FieldOfViewOptions& o) {
  const ImageGeometry& g = ct.geometry;
  std::vector<uint8_t> out(static_cast<size_t>(centroids.rows()), 0);
  for (Eigen::Index f = 0; f < centroids.rows(); ++f) {
    const Eigen::Vector3d idx = g.WorldToIndex(centroids.row(f).transpose());
    const Eigen::Vector3d n = normals.row(f).transpose();
    for (int a = 0; a < 3; ++a) {
      const double along = n.dot(g.direction.col(a));  // + toward increasing index
      if (idx(a) < o.border_voxels && -along > o.min_outward_cos) out[static_cast<size_t>(f)] = 1;
      if (idx(a) > g.size(a) - 1 - o.border_voxels && along > o.min_outward_cos) out[static_cast<size_t>(f)] = 1;
    }
  }
  return out;
}

}  // namespace fracrecon::classify
