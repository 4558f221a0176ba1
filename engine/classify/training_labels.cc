#include "engine/classify/training_labels.h"

#include <algorithm>


namespace fracrecon::classify {

std::vector<int> IntactTrainingLabels(const Mesh& intact, const Volume& ct, const FaceProfiles& profiles,
                                      const FeatureMatrix& features, const ScanReference& ref,
                                      const IntactLabelOptions& o) {
  const int nf = intact.TriangleCount();
  std::vector<int> labels(static_cast<size_t>(nf), kNoLabel);
  if (nf == 0) return labels;
  const auto [lo, hi] = BoundingBox(intact);
  const double partner_hu = ref.soft_hu + o.partner_fraction * ref.Contrast();
  const double plate_hu = ref.soft_hu + o.articular_min_peak_fraction * ref.Contrast();
  const ImageGeometry& g = ct.geometry;
  for (int f = 0; f < nf; ++f) {
    const Eigen::Vector3d c = profiles.centroids.row(f).transpose();
    const Eigen::Vector3d n = profiles.normals.row(f).transpose();
    if (c.z() > hi.z() - o.cap_exclusion_mm) continue;
    // Distance to the grid border in mm, per axis.
    const Eigen::Vector3d idx = g.WorldToIndex(c);
    bool near_border = false;
    for (int a = 0; a < 3; ++a) {
      const double mm = std::min(idx(a), g.size(a) - 1 - idx(a)) * g.spacing_mm(a);
      near_border = near_border || mm < o.border_exclusion_mm;
    }
    if (near_border) continue;
    const bool partner = features(f, kOutsideMax) > partner_hu;
    if (!partner) {
      labels[static_cast<size_t>(f)] = static_cast<int>(SurfaceClass::kPeriosteal);
    } else if (o.articular && c.z() < lo.z() + o.distal_zone_mm && n.z() < o.articular_max_normal_z &&
               features(f, kPeakIn) >= plate_hu) {
      labels[static_cast<size_t>(f)] = static_cast<int>(SurfaceClass::kArticular);
    }
  }
  return labels;
}

SelfTrainingThresholds SelfTrainingSplit(double interior_hu, double thin_cortical_hu,
                                         double typical_cortical_hu, const SelfTrainingOptions& o) {
  SelfTrainingThresholds t;
  t.interior_hu = interior_hu;
  t.thin_cortical_hu = thin_cortical_hu;
  t.typical_cortical_hu = typical_cortical_hu;
  const double thin_span = std::max(thin_cortical_hu - interior_hu, 1.0);
  const double typical_span = std::max(typical_cortical_hu - interior_hu, 1.0);
  t.split_hu = interior_hu + o.split_fraction * thin_span;
  t.cancellous_below_hu = t.split_hu - o.margin_fraction * thin_span;
  t.cortical_above_hu = interior_hu + (o.split_fraction + o.margin_fraction) * typical_span;
  return t;
}

std::vector<int> SelfTrainingLabels(const FeatureMatrix& x, const ScanReference& ref,
                                    const SelfTrainingThresholds& t, const SelfTrainingOptions& o) {
  const double partner_hu = ref.soft_hu + o.partner_fraction * ref.Contrast();
  std::vector<int> labels(static_cast<size_t>(x.rows()), kNoLabel);
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    if (x(r, kPeakIn) >= t.cortical_above_hu && x(r, kOutsideMax) < partner_hu) {
      labels[static_cast<size_t>(r)] = static_cast<int>(SurfaceClass::kPeriosteal);
    } else if (x(r, kPeakIn) <= t.cancellous_below_hu) {
      labels[static_cast<size_t>(r)] = static_cast<int>(SurfaceClass::kFracture);
    }
  }
  return labels;
}

int FragmentArticularLabels(const FeatureMatrix& x, const Vertices& centroids, const Vertices& normals,
                            const ScanReference& ref, const SelfTrainingThresholds& t,
                            const SelfTrainingOptions& o, std::vector<int>& labels) {
  if (!o.articular || x.rows() == 0) return 0;
  const double partner_hu = ref.soft_hu + o.partner_fraction * ref.Contrast();
  const double distal_z = centroids.col(2).minCoeff();
  int added = 0;
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    if (labels[static_cast<size_t>(r)] != kNoLabel) continue;
    if (x(r, kPeakIn) < t.cortical_above_hu || x(r, kOutsideMax) <= partner_hu) continue;
    if (normals(r, 2) >= o.articular_max_normal_z || centroids(r, 2) > distal_z + o.distal_zone_mm) continue;
    labels[static_cast<size_t>(r)] = static_cast<int>(SurfaceClass::kArticular);
    ++added;
  }
  return added;
}

}  // namespace fracrecon::classify
