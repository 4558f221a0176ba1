// Cuts the fractured leg's tibia into K fragments, in the anatomic frame.
//
// The base (proximal shaft) lies above a rough cut surface in the distal
// metaphysis: a plane at 30-50 mm above the plafond, tilted up to 20 degrees,
// with a low-frequency undulation. Below it, the bone is split into K-1
// pieces by an additively weighted Voronoi partition of random seeds inside
// the distal tibia, evaluated in a warped space (p + roughness * V(p), V a
// smooth fractal vector field of 12, 6 and 3 mm octaves), which makes the
// cell boundaries rough, meandering fracture surfaces. The warp is mild
// enough (|dV| ~ 0.4/mm per mm of roughness) to fold space only rarely. Every fragment is one 6-connected
// component (islands are merged into the neighbour they share most faces with) and at least min_fragment_mm3;
// otherwise new seeds are drawn.
//
// Each fragment is stored as a cell function c_f on the tibia's lattice over
// the fragment's box: negative inside the cell, about the distance to the
// cell boundary. The fragment is {tibia sdf < 0 and c_f < 0}; neighbouring
// cells share their boundaries exactly (c_f = -c_g between f and g) unless
// options.gap_mm > 0, which opens a gap of that width between them.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/phantom/anatomy.h"

namespace fracrecon::phantom {

// Most tibial fragments a phantom can have (the base included): issue 7's
// scaling sweep asks for 15.
inline constexpr int kMaxPhantomFragments = 15;

struct FractureOptions {
  uint64_t seed = 1;
  int fragments = 5;                    // K, including the base; 3..kMaxPhantomFragments
  double roughness_mm = 1.5;            // warp amplitude of the fracture surfaces, 0..3
  double roughness_wavelength_mm = 12;  // coarsest octave (then 6 and 3 mm)
  double cut_height_min_mm = 30.0;      // base cut height above the plafond (on the axis)
  double cut_height_max_mm = 48.0;
  double cut_tilt_max_deg = 20.0;
  double min_fragment_mm3 = 300.0;  // a smaller piece makes the draw start again
  int max_attempts = 40;
  // Width of the lucent line every cut leaves between the fragments it
  // separates (mm, 0..2; see OpenFractureGaps). 0 = the cells tile the tibia.
  double gap_mm = 0.0;
};

struct Fragment {
  int index = 0;       // generation order: 0 is the base
  ScalarGrid cell;     // c_f on the tibia lattice over the fragment's box (+2 voxels)
  int64_t voxels = 0;  // anatomy-lattice voxel centres inside the fragment
  double volume_mm3 = 0.0;
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();  // of those voxel centres
};

struct FracturePartition {
  std::vector<Fragment> fragments;        // [0] is the base
  std::vector<Eigen::Vector3d> seeds_mm;  // Voronoi seeds (not warped), one per non-base fragment
  Eigen::Vector3d cut_point_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d cut_normal = Eigen::Vector3d::UnitZ();
  int attempts = 0;        // seed draws until every fragment qualified
  int islands_merged = 0;  // voxel islands reassigned to a neighbour
};

// Is p (anatomic frame) inside fragment f of `leg`'s tibia?
bool InsideFragment(const Leg& leg, const Fragment& f, const Eigen::Vector3d& p);
// Signed value whose zero level is the fragment surface: max(tibia sdf, c_f).
float FragmentField(const Leg& leg, const Fragment& f, const Eigen::Vector3d& p);

// Errors: kInvalidArgument for options out of range; kInconsistent when no
// draw gives K qualifying fragments within max_attempts (e.g. K too large for
// min_fragment_mm3).
Result<FracturePartition> PartitionTibia(const Leg& leg, const FractureOptions& options,
                                         const Progress& progress = {});

// Opens a fracture gap of gap_mm between the cells: every cell function is
// raised by gap_mm / 2 times its own gradient norm (central differences on
// the lattice), so each cell recedes about gap_mm / 2 from the shared
// boundary and a sheet of about gap_mm between two fragments belongs to
// neither. A real fracture, even an undisplaced one, shows such a lucent
// line (blood and soft tissue in the crack); the CT renderer fills it with
// soft tissue and the truth surfaces, labels and volumes follow the receded
// cells. Recomputes each fragment's voxels, volume and centroid. The base's
// cap and the region above the distal slabs are not touched (no cut there).
void OpenFractureGaps(const Leg& leg, double gap_mm, FracturePartition& partition);

}  // namespace fracrecon::phantom
