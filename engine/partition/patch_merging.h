// Merging of tiny patches into their best neighbour, so that every patch is
// large enough to classify from its CT profiles and to match later.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/partition/mesh_adjacency.h"

namespace fracrecon::partition {

struct PatchMergingOptions {
  double min_patch_area_mm2 = 25.0;  // patches below this merge; valid range [0, inf)
};

// face_patch (#F, in/out): relabelled to 0..P'-1 in order of first face.
// A small patch merges into the neighbour sharing the longest boundary with
// it (the neighbour it is least separated from); smallest patches go first.
// A patch without neighbours (an isolated component) stays. Returns P'.
int MergeSmallPatches(const Mesh& mesh, const FaceNeighbours& neighbours, const Eigen::VectorXd& face_areas,
                      std::vector<int>& face_patch, const PatchMergingOptions& options = {});

// Relabels patch ids to 0..P-1 in order of first appearance; returns P.
int CompactPatchIds(std::vector<int>& face_patch);

}  // namespace fracrecon::partition
