// CT intensity profiles along a surface's inward normals: the appearance the
// classifier reads (cortical layer, subchondral plate, exposed cancellous
// bone) and, outward, what lies beyond the surface (soft tissue, the joint
// partner).
#pragma once

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/core/volume.h"
#include "engine/core/voxel_sampling.h"  // SampleTrilinear, used with the profiles

namespace fracrecon::classify {

struct ProfileOptions {
  // Samples at t = begin, begin + step, ..., end (mm along the inward normal;
  // negative t lies outside the surface). Valid: begin < 0 < end, step > 0.
  double begin_mm = -5.0;
  double end_mm = 6.0;
  double step_mm = 0.5;
  // Passes of one-ring averaging of the vertex normals before sampling: the
  // voxel staircase and fracture roughness tilt single normals. 0..20.
  int normal_smoothing_passes = 3;
  // Edge alignment: depths are measured from the bone's own edge, found as
  // the steepest inward HU rise within +-edge_search_mm of the surface,
  // rather than from the mesh. A segmented surface (marching cubes of the
  // labels, smoothing, decimation) sits a fraction of a millimetre off the
  // edge, varying over the surface and by tissue, and fixed-depth samples of
  // a 0.8 mm cortex do not line up with those of the exact surface the model
  // may have learned from (decision 0031). Off by default: it makes the
  // segmented features match the exact-surface ones, but the measured
  // accuracy did not follow (0031). Valid: edge_search_mm in [0, 3].
  bool align_to_edge = false;
  double edge_search_mm = 1.5;

  int SampleCount() const;
  int ZeroIndex() const;  // index of t = 0 (the surface)
  double DepthAt(int i) const { return begin_mm + step_mm * i; }
};

struct FaceProfiles {
  Eigen::MatrixXf hu;  // #F by options.SampleCount(): HU at each depth
  Vertices centroids;  // #F by 3 sampling origins (face centroids)
  Vertices normals;    // #F by 3 unit outward normals used (smoothed)
  Eigen::VectorXf edge_offset_mm;  // #F: depth of the located edge below the mesh (0 without alignment)
};

// Depth (mm, inward positive) of the steepest HU rise along `inward` from
// `origin` within [-search_mm, search_mm], with parabolic refinement; ties
// and near-ties go to the depth nearest 0 (a mild proximity weight), and 0
// when HU nowhere rises inward.
double LocateEdge(const Volume& ct, const Eigen::Vector3d& origin, const Eigen::Vector3d& inward, double search_mm);

// One profile per face of `mesh` (LPS mm, outward normals) in `ct`.
FaceProfiles SampleFaceProfiles(const Mesh& mesh, const Volume& ct, const ProfileOptions& options = {});

}  // namespace fracrecon::classify
