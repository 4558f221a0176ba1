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
  // Curvature fit radius relative to the mesh's resolution: the fit uses
  // max(curvature.radius_mm, curvature_radius_edges * mean edge length).
  // A decimated segmented surface (edges ~1.3 mm) has too few vertices
  // within 1.5 mm for the quadric fit on its smooth parts (curvature 0
  // there) and rough fracture faces read as ridges everywhere, so patches
  // spanned fracture and periosteum (decision 0035). 0 disables. Valid [0, 10].
  double curvature_radius_edges = 0.0;
};

// Mean edge length of a mesh (mm), each edge counted once per face side.
double MeanEdgeLength(const Mesh& mesh);

struct SurfacePartition {
  std::vector<int> face_patch;  // #F: patch index 0..patch_count-1
  int patch_count = 0;
  std::vector<double> patch_area_mm2;  // patch_count
  Vertices patch_normal;               // patch_count by 3: area-weighted mean unit normal
  std::vector<uint8_t> vertex_ridge;   // #V: 1 on a ridge
  std::vector<uint8_t> face_ridge;     // #F: 1 on a ridge band
  surface::Curvature curvature;        // per vertex, as used
  double curvature_radius_mm = 0.0;    // the fit radius used
  double mean_edge_mm = 0.0;
  int patches_before_merge = 0;
  std::vector<std::pair<std::string, double>> timings_s;
};

// Errors: an empty mesh or bad indices (kInvalidArgument); curvature errors;
// kCancelled.
Result<SurfacePartition> PartitionSurface(const Mesh& mesh, const PartitionOptions& options = {},
                                          const Progress& progress = {});

}  // namespace fracrecon::partition
