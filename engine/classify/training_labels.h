// Training labels drawn from the scan itself, so that no user input and no
// HU constant is needed (issue 4):
//   - the intact (contralateral) tibia: it has no fracture surface; faces
//     near its distal end that face down onto a partner bone (the talus) are
//     articular, faces with nothing dense outside are periosteal, the rest
//     (the scan's cut cap, the fibular notch) are left out;
//   - every fragment's obviously cortical faces (periosteal) and obviously
//     exposed cancellous faces (fracture), split by Otsu's threshold on the
//     dense-layer peak with a safety margin;
//   - user training boxes (the paper's diaphysis / metaphysis / epiphysis
//     regions), which add faces of a given class.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "engine/classify/intensity_profile.h"
#include "engine/classify/profile_features.h"
#include "engine/core/mesh.h"
#include "engine/core/surface_class.h"
#include "engine/core/volume.h"

namespace fracrecon::classify {

inline constexpr int kNoLabel = -1;

struct IntactLabelOptions {
  double cap_exclusion_mm = 6.0;    // faces this close to the mesh's superior end (the scan cut) are skipped
  double border_exclusion_mm = 2.0; // faces this close to the CT grid's border are skipped
  double distal_zone_mm = 30.0;     // articular candidates lie this close to the distal end
  double articular_max_normal_z = -0.4;  // ... and face down (LPS z is superior): n_z below this
  // Something dense outside: kOutsideMax above soft + this fraction of the
  // scan's contrast (dense - soft). Valid range (0, 1).
  double partner_fraction = 0.5;
  // Articular candidates must also show a dense plate: kPeakIn above soft +
  // this fraction of the contrast. A face facing down with bone outside but
  // no dense layer of its own is not on the tibial plate: the segmented
  // intact surface there runs through the joint gap or over the talus, and
  // its profile (peak ~0.6 of the plate's on phantom seeds 2 and 8) would
  // widen the articular model until displaced plates read as periosteal.
  // Valid range [0, 1); 0 disables.
  double articular_min_peak_fraction = 0.8;
  // Articular faces of the intact scan are used for training. Off when the
  // intact segmentation cannot be trusted to separate the tibia from the
  // talus (a merged region has no tibial plafond on its surface, and its
  // "partner outside, facing down" faces are talus or gap faces).
  bool articular = true;
};

// #F labels for the intact surface (SurfaceClass values or kNoLabel).
std::vector<int> IntactTrainingLabels(const Mesh& intact, const Volume& intact_ct, const FaceProfiles& profiles,
                                      const FeatureMatrix& features, const ScanReference& reference,
                                      const IntactLabelOptions& options = {});

struct SelfTrainingOptions {
  // Split between cortical and cancellous peaks at this fraction of the way
  // from the interior level to the cortical level; faces within
  // margin_fraction of that span around the split are ambiguous and left
  // out. Valid ranges (0, 1) and [0, 0.5).
  double split_fraction = 0.5;
  double margin_fraction = 0.15;
  double partner_fraction = 0.5;  // as IntactLabelOptions: cortical faces with bone outside are left out
  // Articular examples from the fragments themselves (decision 0032): a
  // dense layer, a partner bone (the talus) within a few mm outside, facing
  // down (n_z below articular_max_normal_z) and within distal_zone_mm of the
  // fragments' most distal point. Cortical faces with bone outside elsewhere
  // (touching fragments, the fibular notch) stay unlabelled. Off by
  // default: on phantom seed 2 its examples were periosteal faces near the
  // talus and pulled half the periosteum to articular (decision 0032).
  bool articular = false;
  double distal_zone_mm = 25.0;
  double articular_max_normal_z = -0.5;
};

// The levels the split is drawn between, all measured on the scan:
// interior = median kDeepMean of the fragments' faces (the bone 3-6 mm
// beneath any surface: cancellous or marrow); two cortical levels from the
// intact tibia's periosteal training faces' kPeakIn: `thin_cortical_hu` at
// ClassifyOptions::dense_quantile (the lower quartile: the thin cortex) and
// `typical_cortical_hu` at the median. Without an intact scan both are the
// 75th percentile of the fragments' kPeakIn (not measured at fine voxels;
// decision 0078). (Otsu's threshold on the pooled peaks was tried first:
// with a thick-cortex shaft fragment it split thick from thin cortex instead
// of cortex from cancellous bone.)
//
// Each side is drawn from the level that bounds it (decision 0078): a face is
// obviously cancellous when its peak lies well below even the thin cortex's
// split, and obviously cortical when it lies well above the typical
// cortex's. At coarse voxels the two levels nearly agree; at fine ones the
// shaft reads about twice the thin cortex, and a split from the median alone
// put thin cortex among the cancellous examples (clinical-size phantom:
// fracture area +60 to +77 % per case), while one from the thin level alone
// let cut-cortex rim faces in as cortical examples.
struct SelfTrainingThresholds {
  double interior_hu = 0.0;
  double thin_cortical_hu = 0.0;
  double typical_cortical_hu = 0.0;
  double split_hu = 0.0;  // the thin level's split
  double cortical_above_hu = 0.0;
  double cancellous_below_hu = 0.0;
};
SelfTrainingThresholds SelfTrainingSplit(double interior_hu, double thin_cortical_hu,
                                         double typical_cortical_hu, const SelfTrainingOptions& options);

// Labels for pooled fragment faces (features of all fragments stacked):
// kPeriosteal for obviously cortical, kFracture for obviously cancellous,
// kNoLabel otherwise.
std::vector<int> SelfTrainingLabels(const FeatureMatrix& features, const ScanReference& reference,
                                    const SelfTrainingThresholds& thresholds,
                                    const SelfTrainingOptions& options = {});

// Adds kArticular labels (see SelfTrainingOptions::articular) to `labels`
// of the pooled fragment faces; `centroids` and `normals` are #N by 3 in the
// fractured frame (LPS, z superior). Returns the number added.
int FragmentArticularLabels(const FeatureMatrix& features, const Vertices& centroids, const Vertices& normals,
                            const ScanReference& reference, const SelfTrainingThresholds& thresholds,
                            const SelfTrainingOptions& options, std::vector<int>& labels);

// A user-marked training region: faces whose centroid lies in `box_mm` get
// `label`. on_intact: the box is in the intact CT's frame and marks intact
// faces; otherwise it is in the fractured frame and marks fragment faces.
struct TrainingBox {
  Eigen::AlignedBox3d box_mm;
  SurfaceClass label = SurfaceClass::kPeriosteal;
  bool on_intact = true;
};

}  // namespace fracrecon::classify
