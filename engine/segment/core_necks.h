// Splitting the bone's cores at necks (decision 0077).
//
// The cores are the voxels deeper than core_depth_mm inside bone; each
// connected core becomes one seed, so two bones touching through a contact
// narrower than twice that depth (4 mm) get a seed each. A fragment pressed
// against the base over a broad face touches it through a contact some 4-5 mm
// deep, while each side is 7-15 mm deep inside (phantom, decision 0077): the
// cores connect through it and both pieces grow from one seed, which no
// merge rule can undo. Here a core is cut where two deep parts of it meet
// through a neck shallower than `fraction` of the shallower part's deepest
// voxel, the same proportion by which decision 0075 keeps the talus and the
// fibula apart. A bone's own cancellous interior has no such neck: its depth
// rises from the surface to one deep region, and the shallow bumps of a
// rough surface meet the rest nearly as deep as they are.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "engine/core/result.h"
#include "engine/segment/image_filters.h"

namespace fracrecon::segment {

struct CoreNeckOptions {
  // Two deep parts of one core stay apart when the deepest path between them
  // (the saddle) is shallower than fraction x the shallower part's peak
  // depth. (0, 1); 0 = no split (the cores as given).
  double fraction = 0.5;
  // A part smaller than this (voxels, when it meets the other) is no separate
  // piece: it joins whatever it meets. [1, inf)
  int64_t min_voxels = 1;
};

struct SplitCores {
  Components cores;  // labelled 1..N by decreasing size
  // The pairs of labels (first < second) that touched through a neck and
  // were kept apart: the regions grown from them merge only through a neck
  // as deep as the rule asks (SegmentOptions::core_neck_fraction), or the
  // merge would undo the split wherever the contact is dense and wide.
  std::vector<std::pair<int, int>> necks;
};

// `cores` as ConnectedComponents gives them (face connectivity); `depth` on
// the same grid (mm, >= 0 inside bone). The voxels where two kept-apart parts
// touch are left unlabelled (the growing decides them, slowed there by the
// shallow depth, as between any two seeds). The flooding runs in order of
// decreasing depth (ties by index), a union-find merge tree: deterministic.
Result<SplitCores> SplitCoresAtNecks(const Components& cores, const FloatVolume& depth,
                                     const CoreNeckOptions& options);

}  // namespace fracrecon::segment
