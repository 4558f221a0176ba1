// Patch growing on the face graph, bounded by ridges: the region-growing half
// of the paper's ridge walking. Faces off the ridges grow into connected
// patches that never step across a ridge or a sharp dihedral; ridge faces are
// then handed to the patch they continue most smoothly (a Prim-like flood in
// order of normal change, so a ridge band splits along its crease).
#pragma once

#include <cstdint>
#include <vector>

#include "engine/core/mesh.h"
#include "engine/partition/mesh_adjacency.h"

namespace fracrecon::partition {

struct PatchGrowingOptions {
  // Neighbouring faces join one patch in phase 1 only when their normals turn
  // less than this (degrees), so a crease the curvature missed still bounds a
  // patch. Valid range (0, 180].
  double max_dihedral_deg = 40.0;
};

// face_ridge: #F, 1 for faces on a ridge band (grown last). face_normals:
// #F by 3 unit normals. Returns #F patch indices 0..P-1, every face assigned
// (faces unreachable from any seed, e.g. a component made only of ridge
// faces, start patches of their own).
std::vector<int> GrowPatches(const Mesh& mesh, const FaceNeighbours& neighbours, const Vertices& face_normals,
                             const std::vector<uint8_t>& face_ridge, const PatchGrowingOptions& options = {});

}  // namespace fracrecon::partition
