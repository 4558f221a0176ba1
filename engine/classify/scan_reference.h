// Reference levels of a scan read from surface profiles, and Otsu's
// two-class threshold: the only "levels" the classifier uses, all measured on
// the scan itself.
#pragma once

#include <vector>

#include "engine/classify/intensity_profile.h"
#include "engine/classify/profile_features.h"

namespace fracrecon::classify {

// The quantile of the dense-layer peak (kPeakIn) that stands for "the
// cortex" wherever a level of it is needed: the dense reference, and the
// thin cortical level of the self-training split (decision 0078). Not the
// median: at fine voxels the 4 mm shaft cortex reads its full density while
// the 0.8 mm metaphyseal cortex and the subchondral plate are blurred by the
// scanner to about half of it, and the shaft is half the surface or more.
// With the median (the clinical-size phantom, 0.4 mm voxels) the articular
// gate, drawn as a fraction of the contrast, refused every plate face and
// the split put the thin cortex among the cancellous training faces:
// accuracy 0.744, fracture area +60 to +77 % per case. The lower quartile is
// the thin cortex's level at both sizes, and away from that cliff (with the
// quantile on both sides of the split, clinical accuracy 0.9732 / 0.9723 /
// 0.9756 at 0.1 / 0.25 / 0.4, 0.7440 at 0.5).
inline constexpr double kDenseLevelQuantile = 0.25;

// ScanReference (profile_features.h) from the profiles and features of the
// faces with mask[f] != 0 (mask empty: all faces). soft = median HU over
// t in [-4, -2.5] mm, dense = the dense_quantile quantile of kPeakIn.
ScanReference EstimateScanReference(const FaceProfiles& profiles, const FeatureMatrix& features,
                                    const ProfileOptions& options, const std::vector<uint8_t>& mask = {},
                                    double dense_quantile = kDenseLevelQuantile);

// Threshold maximising the between-class variance of `values` (256 bins over
// the 1st..99th percentile range). Returns the median for fewer than 2 values
// or a constant sample.
double OtsuThreshold(std::vector<double> values);

// q-quantile (0..1) by nth_element; 0 for an empty vector.
double Quantile(std::vector<double> values, double q);

}  // namespace fracrecon::classify
