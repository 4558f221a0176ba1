// Features of an intensity profile that tell the surface tissues apart, in
// the scan's own HU (the model that reads them is trained on the same scan,
// so no HU constant enters):
//   periosteal: a thin dense cortical layer over cancellous bone or marrow,
//               soft tissue outside;
//   fracture:   cancellous bone (or marrow) right at the surface, no layer;
//   articular:  a thicker, less dense subchondral plate, the joint space and
//               the partner bone's plate a few mm outside.
#pragma once

#include <Eigen/Core>

#include "engine/classify/intensity_profile.h"

namespace fracrecon::classify {

enum ProfileFeature : int {
  kPeakIn = 0,     // max HU over t in [0, 2] mm: the dense layer, if any
  kLayerMean,      // mean HU over t in [0, 2.5] mm: layer density x thickness
  kDeepMean,       // mean HU over t in [3, 6] mm: what lies under the layer
  kOutsideNear,    // mean HU over t in [-1.5, -0.5] mm
  kOutsideMax,     // max HU over t in [-5, -2] mm: a partner bone outside (the
                   // surface's own blur reaches ~1.5 mm out)
  kPeakDepth,      // depth of kPeakIn, mm
  kAt0, kAt05, kAt10, kAt15, kAt20, kAt25, kAt30,  // HU at t = 0, 0.5, ..., 3 mm: the layer's shape
  kProfileFeatureCount
};

using FeatureMatrix = Eigen::Matrix<double, Eigen::Dynamic, kProfileFeatureCount, Eigen::RowMajor>;  // #N by D

// One feature row per profile row. `hu` is #N by options.SampleCount().
FeatureMatrix ComputeProfileFeatures(const Eigen::MatrixXf& hu, const ProfileOptions& options);

// Two reference levels of a scan read from surface profiles: the soft tissue
// just outside bone and the dense (cortical) layer just inside. Used only to
// pick "obviously" cortical / cancellous training faces and to scale
// tolerances, never as class boundaries.
struct ScanReference {
  double soft_hu = 0.0;   // median outside HU (t in [-4, -2.5]) of outer-surface faces
  // A low quantile (kDenseLevelQuantile) of kPeakIn over outer-surface
  // faces: the level of the thin cortex, not of the shaft (decision 0078).
  double dense_hu = 0.0;
  double Contrast() const { return dense_hu - soft_hu; }
};

}  // namespace fracrecon::classify
