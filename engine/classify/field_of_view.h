// Faces where the scan's field of view cut the bone: the surface extractor
// closes a bone leaving the grid with a flat cap whose inward profile shows
// the bone's interior (like a fracture surface), yet the break did not make
// it. They are labelled outer surface (periosteal, as the phantom's truth
// does: the cap is on the bone's outer boundary) and kept out of training.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/core/mesh.h"
#include "engine/core/volume.h"

namespace fracrecon::classify {

struct FieldOfViewOptions {
  // A face is at the cut when its centroid lies within this many voxels of a
  // grid face (or beyond it) and its normal points out through that face
  // (cosine above min_outward_cos). Valid ranges (0, inf) and [0, 1].
  double border_voxels = 1.5;
  double min_outward_cos = 0.6;
};

// #F: 1 where the face is a field-of-view cut of `ct`'s grid.
std::vector<uint8_t> FieldOfViewCutFaces(const Vertices& centroids, const Vertices& normals, const Volume& ct,
                                         const FieldOfViewOptions& options = {});

}  // namespace fracrecon::classify
