// Bone fragment segmentation of a CT: the probabilistic watershed of Shadid
// & Willis (cortical seeds grown into uncertain bone in order of their
// probability given the current labels), then bone labelling.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/core/volume.h"
#include "engine/segment/fracture_gaps.h"
#include "engine/segment/scan_levels.h"

namespace fracrecon::segment {

struct SegmentOptions {
  // Smoothing before thresholds and growing (mm). 0 disables.
  double smoothing_sigma_mm = 0.5;
  ScanLevelOptions levels;
  // Sensitivity in (0, 1]: how readily uncertain voxels join bone. Higher
  // grows further into low-density bone (probability threshold 1 - s).
  double sensitivity = 0.5;
  // Largest bone region a single seed may claim (mm³); 0 = no limit. Keeps a
  // runaway seed from flooding soft tissue in a noisy scan.
  double max_region_mm3 = 0;
  // Seeds: cortical components of at least this volume (mm³).
  double min_seed_mm3 = 8.0;
  // Regions below this volume after growing are dropped (specks).
  double min_fragment_mm3 = 50.0;
  // Adjacent regions merge when their contact is dense (mean smoothed HU at
  // the contact above bone threshold + merge_density_fraction * (the sparser
  // region's mean cancellous HU - bone threshold)) and wide (contact voxels / (smaller volume in voxels)^(2/3)
  // above merge_contact_ratio). Touching fragments meet at thin or
  // low-density contacts and stay apart.
  double merge_density_fraction = 0.6;
  double merge_contact_ratio = 0.6;
  // Fracture gaps (thin low-density sheets between brighter bone) cut the
  // cortical seeds, slow the growing (their likelihood is scaled by
  // gap_likelihood_factor, in (0, 1]) and veto a merge when more than
  // merge_max_gap_share of the contact faces touch a gap voxel.
  bool split_at_gaps = true;
  GapOptions gaps;
  double gap_likelihood_factor = 0.5;
  double merge_max_gap_share = 0.5;
  // Neck splitting: seeds are the cores of the bone (voxels deeper than
  // core_depth_mm inside bone, fracture gaps counted as outside), so bones
  // that touch through a contact narrower than 2 x core_depth_mm get one
  // seed each; growing is slowed near the surface (priority x
  // min(1, depth / core_depth_mm)) so fronts meet at the neck. Cortical seeds
  // remain for thin bone without a core. 0 disables (cortical seeds only).
  double core_depth_mm = 2.0;
  double min_core_mm3 = 20.0;
  // A core is also cut where two deep parts of it meet through a neck
  // shallower than core_neck_fraction x the shallower part's deepest voxel
  // (core_necks.h, decision 0077): a displaced fragment pressed broadly
  // against the base touches it through a contact 4-5 mm deep, too deep for
  // core_depth_mm, with 7-15 mm of bone behind it on each side. Only on an
  // ankle scan (a talus and a fibula beside the base): a pelvis's parts meet
  // through real necks (FracSegNet mean Dice 0.899 -> 0.835 with the cut
  // everywhere). [0, 1); 0 = off.
  double core_neck_fraction = 0.5;
  // A dense, gap-free contact also merges when it is a thick neck: its
  // deepest voxel is at least neck_merge_fraction of the shallower region's
  // deepest voxel (a bone's own neck, e.g. the talar neck, is nearly as thick
  // as the bone; a contact patch between touching fragments is thin). (0, 1];
  // 0 = off. Off by default: on the phantom it merged touching fragments
  // with broad contacts and did not rejoin the talar head (decision 0050).
  double neck_merge_fraction = 0.0;
  // The ankle's other bones are separate bones: a region merges with the
  // talus or the fibula (as labelled on the grown regions, before merging)
  // only through a neck at least joint_neck_fraction as deep as the shallower
  // region's deepest voxel. A tibial fragment pressed against the talar dome or
  // the fibula touches it over a shallow patch (contact depth 0-1 mm against
  // 4-8 mm inside the fragment on the phantom) and was merged into it; a
  // bone's own neck is nearly as thick as the bone. Only those two bones:
  // across one bone's fracture lines the same rule split real fragments that
  // are one piece (FracSegNet, decision 0075). Applied only when both bones
  // are found (an ankle scan). (0, 1]; 0 = off.
  double joint_neck_fraction = 0.5;
  // Weight of the neighbourhood term in the growing priority: 0 = pure
  // intensity watershed; 1 = probability x neighbour agreement.
  double neighbour_weight = 1.0;
  // Passes of half-maximum boundary refinement (each peels at most one voxel
  // layer, judged on the voxel's inward profile; decision 0053); 0 keeps the
  // grown boundary.
  int boundary_passes = 3;
  // How far inward (mm) a boundary voxel's profile is searched for its bone's
  // level: about two blur sigmas (scanner PSF ~0.6 mm and smoothing_sigma_mm
  // combine to ~0.8 mm), where a blurred step reaches its plateau.
  double boundary_reach_mm = 1.6;
  // Where between soft tissue and that level the boundary lies, in (0, 1):
  // 0.5, the partial-volume midpoint of an edge thick against the blur (a
  // thinner cortex comes out thick at 0.5, decision 0053, unless
  // boundary_thin_cortex below corrects it).
  double boundary_level_fraction = 0.5;
  // The refinement also adds background voxels at or above the half level
  // (beside one label only), so the boundary follows the profile both ways
  // (decision 0071).
  bool boundary_grow = true;
  // A thin cortex's level comes from the thin-layer model (edge_level.h,
  // decision 0074), not half of its blurred peak, which lies outside the
  // true edge.
  bool boundary_thin_cortex = true;
  // Bone labelling: a region touching the proximal end of the field of view
  // is a shaft (tibia, or fibula for the thinner one).
  bool label_bones = true;
  // The fibula's cross-section at the proximal end is at most this share of
  // the base's (adult fibula : tibia about 1 : 4 to 1 : 3). (0, 1].
  double fibula_max_section_ratio = 0.6;
  // A core that shows, at the proximal end of the field of view, a section
  // and a second one less than fibula_max_section_ratio of it (each at least
  // min_shaft_section_mm2) holds the tibia and the fibula joined lower down:
  // it is cut between them (core_necks.h SplitCoresAtShafts, decision 0085),
  // and the two regions rejoin only as a cut at a neck does. Needs
  // label_bones and core_depth_mm > 0.
  bool shaft_split = true;
  double min_shaft_section_mm2 = 4.0;
};

enum class Bone { kTibia, kFibula, kTalus, kOther };
std::string_view BoneName(Bone bone);

struct SegmentedRegion {
  int label = 0;      // value in SegmentResult::labels
  Bone bone = Bone::kOther;
  bool base = false;  // the proximal tibial shaft fragment
  int64_t voxels = 0;
  double volume_mm3 = 0;
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();
  std::array<int, 3> bbox_min{0, 0, 0}, bbox_max{0, 0, 0};  // voxel indices, inclusive
};

// One contact between two grown regions, as the merge step judged it
// (MergeRegions in segment.cc; the SegmentOptions::merge_* fields). For
// diagnosis: a wrong merge or a fragment left in two shows here why.
struct RegionContact {
  enum class Outcome {
    kMerged,
    kSparse,    // mean HU below the density bound
    kNarrow,    // ratio below merge_contact_ratio and no thick neck
    kAlongGap,  // more than merge_max_gap_share of the faces touch a fracture gap
    kNoNeck,    // a separate bone, or cores cut at a neck, and the contact is too shallow
  };
  std::array<double, 2> volume_mm3{};                   // the two regions (as merged so far), larger first
  Eigen::Vector3d centre_mm = Eigen::Vector3d::Zero();  // mean of the contact faces (patient mm)
  int64_t faces = 0;
  double ratio = 0;               // faces / (smaller volume in voxels)^(2/3)
  double mean_hu = 0;             // of the contact faces
  double dense_hu = 0;            // the density bound it was held to
  double gap_share = 0;           // share of faces touching a fracture gap
  double depth_mm = 0;            // the contact's deepest face inside bone
  double shallower_depth_mm = 0;  // the shallower region's deepest voxel
  Outcome outcome = Outcome::kMerged;
};
std::string_view OutcomeName(RegionContact::Outcome outcome);

struct SegmentResult {
  // 0 background; tibial fragments 1..K (1 = base, then by decreasing volume),
  // then fibula, then talus (when found).
  LabelVolume labels;
  std::vector<SegmentedRegion> regions;  // in label order
  ScanLevels levels;
  int seeds = 0;           // cortical seeds before merging
  int merges = 0;          // region merges performed
  std::vector<RegionContact> contacts;  // every contact the merge step judged, widest first
  int neck_cuts = 0;       // pairs of cores cut apart at a neck (SegmentOptions::core_neck_fraction)
  int shaft_cuts = 0;      // pairs of cores cut apart between two shafts (SegmentOptions::shaft_split)
  int64_t gap_voxels = 0;  // fracture-gap voxels found (fracture_gaps.h)
  int dropped_specks = 0;
  std::vector<std::string> warnings;
  std::vector<std::pair<std::string, double>> timings_s;  // per step
};

Result<SegmentResult> Segment(const Volume& ct, const SegmentOptions& options = {},
                              const Progress& progress = {});

}  // namespace fracrecon::segment
