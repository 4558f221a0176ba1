// Reference levels of a scan read from surface profiles, and Otsu's
// two-class threshold: the only "levels" the classifier uses, all measured on
// the scan itself.
#pragma once

#include <vector>

#include "engine/classify/intensity_profile.h"
#include "engine/classify/profile_features.h"

namespace fracrecon::classify {

// ScanReference (profile_features.h) from the profiles and features of the
// faces with mask[f] != 0 (mask empty: all faces). soft = median HU over
// t in [-4, -2.5] mm, dense = median kPeakIn.
ScanReference EstimateScanReference(const FaceProfiles& profiles, const FeatureMatrix& features,
                                    const ProfileOptions& options, const std::vector<uint8_t>& mask = {});

// Threshold maximising the between-class variance of `values` (256 bins over
// the 1st..99th percentile range). Returns the median for fewer than 2 values
// or a constant sample.
double OtsuThreshold(std::vector<double> values);

// q-quantile (0..1) by nth_element; 0 for an empty vector.
double Quantile(std::vector<double> values, double q);

}  // namespace fracrecon::classify
