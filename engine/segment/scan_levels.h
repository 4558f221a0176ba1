// Intensity levels of a CT scan, estimated from its own histogram so that a
// scanner with other HU calibration or noise needs no new constants.
#pragma once

#include "engine/core/edge_level.h"
#include "engine/core/result.h"
#include "engine/segment/image_filters.h"

namespace fracrecon::segment {

struct ScanLevels {
  double soft_tissue_hu = 0;     // mode of the soft-tissue peak
  double soft_tissue_sigma_hu = 0;  // its spread (from the half-width at half maximum)
  double bone_threshold_hu = 0;  // bone vs non-bone
  double cortical_threshold_hu = 0;  // cortical vs cancellous / uncertain bone
  // Plateau of thick cortex (the shaft's): a high percentile of the voxels
  // above the cortical threshold. The density a thin cortex would reach
  // without blur, for the boundary's thin-layer model (edge_level.h).
  double dense_cortex_hu = 0;
  // The scan is bone-masked: a quarter or more of its voxels hold one exact
  // value within the soft-tissue window (a mask's fill, e.g. 0 outside the
  // bone in FracSegNet's crops; a real CT's noise never repeats one value so
  // often, and its padding is air). Set by the caller from the raw CT
  // (MaskedBackground). A mask's edge is a hard step, not a blurred one, so
  // the thin-layer model does not apply there.
  bool masked_background = false;
};

struct ScanLevelOptions {
  // Bone threshold = soft tissue + max(bone_sigmas * sigma, min_bone_contrast_hu).
  double bone_sigmas = 4.0;
  double min_bone_contrast_hu = 90.0;
  // Cortical threshold from Otsu over bone voxels, kept within
  // soft tissue + [min, max] contrast.
  double min_cortical_contrast_hu = 350.0;
  double max_cortical_contrast_hu = 1200.0;
  // Dense cortex: this percentile (0..100) of the voxels between the
  // cortical threshold and soft tissue + max_bone_contrast_hu (beyond it,
  // metal or contrast agent, not bone).
  double dense_cortex_percentile = 99.0;
  double max_bone_contrast_hu = 2500.0;
};

// `smoothed` should be the lightly smoothed CT (noise lowered, edges kept).
// Errors when the scan has no soft-tissue peak (e.g. all air) or no voxel
// above the bone threshold.
Result<ScanLevels> EstimateScanLevels(const FloatVolume& smoothed, const ScanLevelOptions& options = {});

// Whether the raw CT is bone-masked (see ScanLevels::masked_background).
bool MaskedBackground(const Volume& ct);

// The boundary model of a scan with these levels (edge_level.h): soft
// tissue and dense cortex, edges at `fraction`. Without `thin_cortex`, or
// when the scan is masked, no dense level: every edge at the plain fraction.
EdgeModel EdgeModelOf(const ScanLevels& levels, double fraction = 0.5, bool thin_cortex = true);

}  // namespace fracrecon::segment
