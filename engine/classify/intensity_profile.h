// CT intensity profiles along a surface's inward normals: the appearance the
// classifier reads (cortical layer, subchondral plate, exposed cancellous
// bone) and, outward, what lies beyond the surface (soft tissue, the joint
// partner).
#pragma once

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/core/volume.h"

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

  int SampleCount() const;
  int ZeroIndex() const;  // index of t = 0 (the surface)
  double DepthAt(int i) const { return begin_mm + step_mm * i; }
};

// Trilinear HU at a world point (LPS mm); indices are clamped to the grid,
// so points beyond the volume read its border.
double SampleTrilinear(const Volume& ct, const Eigen::Vector3d& world_mm);

struct FaceProfiles {
  Eigen::MatrixXf hu;  // #F by options.SampleCount(): HU at each depth
  Vertices centroids;  // #F by 3 sampling origins (face centroids)
  Vertices normals;    // #F by 3 unit outward normals used (smoothed)
};

// One profile per face of `mesh` (LPS mm, outward normals) in `ct`.
FaceProfiles SampleFaceProfiles(const Mesh& mesh, const Volume& ct, const ProfileOptions& options = {});

}  // namespace fracrecon::classify
