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
// Parts of different input labels never join: the input may hold cores
// already cut apart (SplitCoresAtShafts), and they stay apart.
Result<SplitCores> SplitCoresAtNecks(const Components& cores, const FloatVolume& depth,
                                     const CoreNeckOptions& options);

// Splitting a core between the shafts it holds (decision 0085).
//
// Where the tibia and the fibula, or a fragment and the fibula, press against
// each other so closely that the valley between them stays bone (clinical
// phantom seed 2: 805 | 770 752 766 | 795 HU across a 1.2 mm syndesmosis
// gap), their cores join at the ankle and no neck is shallow enough to cut:
// the fibula then grows from the tibia's seed, and neither the merge rule
// nor the bone labelling can take it back. Higher up the leg the two are
// centimetres apart, so at the proximal end of the field of view such a core
// shows two separate sections, the fibula's several times thinner. Such a
// core is cut by a watershed on the depth from those sections as markers:
// the deepest free voxel beside a marker's region joins it (a priority flood),
// so the two meet at the shallowest point of the deepest path between them,
// the contact. The voxels where they meet are left unlabelled, as
// SplitCoresAtNecks leaves them. A shaft whose region met the rest no
// shallower than its own section (a fibula fused broadly to the tibia: the
// flood then stops somewhere along the shaft, where both fronts arrive at
// the same depth) is not cut off.
struct ShaftSplitOptions {
  int axis = 2;             // the grid's superior index axis
  int proximal_slice = -1;  // its index at the scan's proximal end (< 0: none on this grid, no split)
  // A section is a shaft's when it holds at least min_section_voxels core
  // voxels and, beside the largest, less than max_section_ratio of it (the
  // fibula; a section about as thick as the largest is a split tibia, left
  // alone as IdentifyBones would). [1, inf), (0, 1]
  int64_t min_section_voxels = 1;
  double max_section_ratio = 0.6;
  // Cut only where the deepest contact voxel is shallower than this share of
  // the shaft section's deepest voxel. (0, 1]
  double max_contact_fraction = 0.9;
};

struct ShaftContact {
  float contact_depth_mm = 0;  // the deepest voxel where the shaft's region met the rest
  float shaft_depth_mm = 0;    // the deepest voxel of its proximal section
  bool cut = false;
};

struct ShaftSplit {
  Components cores;  // labelled 1..N by decreasing size
  // Label pairs (first < second) cut apart between two shafts.
  std::vector<std::pair<int, int>> apart;
  std::vector<ShaftContact> contacts;  // per thinner shaft tried, cut or not
};

Result<ShaftSplit> SplitCoresAtShafts(const Components& cores, const FloatVolume& depth,
                                      const ShaftSplitOptions& options);

}  // namespace fracrecon::segment
