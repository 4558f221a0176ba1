// Surface partitioning (Thomas et al. 2011, "ridge walking"): split a
// fragment surface into patches bounded by its ridges so that no patch
// crosses a fracture edge; the classifier then labels whole patches.
//
//   curvature (quadric fit) -> ridge vertices (hysteresis) -> ridge faces ->
//   patch growing bounded by ridges and sharp dihedrals -> merge tiny patches
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/partition/patch_growing.h"
#include "engine/partition/patch_merging.h"
#include "engine/partition/ridge_detection.h"
#include "engine/surface/curvature.h"

namespace fracrecon::partition {

struct PartitionOptions {
  surface::CurvatureOptions curvature{.radius_mm = 1.5};
  RidgeOptions ridges;
  PatchGrowingOptions growing;
  PatchMergingOptions merging;
  // A face is on a ridge band when at least this many of its corners are
  // ridge vertices (1..3). 2 keeps bands thin; 1 closes more ridge gaps.
  int ridge_corners_per_face = 2;
};

struct SurfacePartition {
  std::vector<int> face_patch;  // #F: patch index 0..patch_count-1
  int patch_count = 0;
  std::vector<double> patch_area_mm2;  // patch_count
  Vertices patch_normal;               // patch_count by 3: area-weighted mean unit normal
  std::vector<uint8_t> vertex_ridge;   // #V: 1 on a ridge
  std::vector<uint8_t> face_ridge;     // #F: 1 on a ridge band
  surface::Curvature curvature;        // per vertex, as used
  int patches_before_merge = 0;
  std::vector<std::pair<std::string, double>> timings_s;
};

// Errors: an empty mesh or bad indices (kInvalidArgument); curvature errors;
// kCancelled.
Result<SurfacePartition> PartitionSurface(const Mesh& mesh, const PartitionOptions& options = {},
                                          const Progress& progress = {});

}  // namespace fracrecon::partition
