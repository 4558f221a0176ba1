// Fracture gaps: thin sheets of lower density between brighter bone on both
// sides (a crack between two fragments, the joint space between tibia and
// talus, the syndesmosis between tibia and fibula). Blur lifts a gap of a
// millimetre or less above the cortical threshold, so cortical shells of
// touching bones connect through it; the gap still shows as a valley of the
// smoothed HU across it.
//
// A gap voxel's darker side must be dense bone (cortex, a subchondral
// plate): a valley between cancellous sides is no deeper than the trabecular
// texture, so most such valleys inside one bone were false gaps (decision
// 0051). An undisplaced fracture line therefore shows where it crosses the
// cortex; inside cancellous bone the growing and the cores do the rest.
#pragma once

#include "engine/segment/image_filters.h"
#include "engine/segment/scan_levels.h"

namespace fracrecon::segment {

struct GapOptions {
  // A voxel is a gap voxel when, along some of the 13 lattice
  // directions, the smoothed HU at distance r (1..max_radius_voxels voxels)
  // on BOTH sides exceeds its own by more than max(min_contrast_hu,
  // contrast_fraction * (the darker side - soft tissue)); beyond r = 1 one of
  // the two samples at r - 1 must already be brighter by a quarter of that
  // contrast (see the .cc); and the darker side is dense (below). Ranges:
  // fraction (0, 1), radius 1..3.
  double contrast_fraction = 0.25;
  double min_contrast_hu = 120.0;
  int max_radius_voxels = 2;
  // A "voxel" step above is a lattice step repeated to about min_step_mm
  // (round(min_step_mm / step), at least 1, at most 4): the valley of a
  // sub-millimetre gap is as wide as the blur (PSF and smoothing, ~0.8 mm
  // sigma), a physical width, so on 0.4 mm voxels two single steps stay in
  // its flanks and never reach the bone on either side. On 0.8 mm voxels, the
  // resolution the rule was measured on, a step is one voxel.
  double min_step_mm = 0.8;
  // The darker side is at least bone threshold + dense_side_fraction *
  // (cortical threshold - bone threshold): dense bone (cortex, subchondral
  // plate) on both sides. In [0, 1]. 0.6, not 1: a thin cortex (the distal
  // fibula, a fragment's rim) peaks after the blur at 600-700 HU, below a
  // scan's cortical threshold of ~800 HU, so at 1 a 2 mm gap between two
  // such shells (valley ~200 HU) was no gap and the bones merged; cancellous
  // sides (~260 HU) stay far below 0.6 (decision 0052).
  double dense_side_fraction = 0.6;
  // A valley two voxels wide whose flanks lie at different distances also
  // counts: a brighter sample at r = 1 on one side and at r = 2 on the other,
  // both at least the cortical threshold (not only dense) and past the
  // contrast test. The equal-radius rule misses such a valley when the far
  // flank at r = 2 is already on its way down into cancellous bone: an
  // intact ankle at 0.9 mm slices (clinical phantom seed 2) showed its
  // 1.5 mm joint space as 893 | 659 592 | 976 HU with 732 beyond, found no
  // gap across the middle of the joint, and the talus joined the tibia.
  // Against the dense level alone, cancellous voxels beside a cortex's inner
  // face passed and split an intact Denver tibia. Off (decision 0081): on,
  // bench/solve_cases within 2 mm fell 46 -> 42, 43 -> 40 and 43 -> 41 of
  // 118 at solver seeds 1, 2 and 3. Needs max_radius_voxels >= 2.
  bool uneven_flanks = false;
};

// 1 where `candidates` is set and the voxel is a gap voxel. Parallel (TBB) over slices.
Mask FindFractureGaps(const FloatVolume& smoothed, const Mask& candidates, const ScanLevels& levels,
                      const GapOptions& options = {});

}  // namespace fracrecon::segment
