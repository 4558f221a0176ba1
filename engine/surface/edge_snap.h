// Sub-voxel placement of a label's surface on the CT's own edge.
//
// A surface extracted from a binary label is only as good as the voxel grid:
// its vertices sit on voxel faces (smoothed), up to half a voxel from the
// true bone boundary. The CT itself knows better: across a bone surface the
// intensity rises from soft tissue to the bone's level, and the true
// boundary lies where it crosses halfway (the partial-volume midpoint; for a
// cortex thinner than the blur, the level of core/edge_level.h). Each
// vertex is moved along its normal to that crossing, the moves are smoothed
// over the mesh (the crossing of one noisy profile wanders), and vertices
// facing another label (a contact between touching fragments, where there is
// no edge to find) stay where the labels put them.
#pragma once

#include <cstdint>

#include "engine/core/edge_level.h"
#include "engine/core/mesh.h"
#include "engine/core/volume.h"

namespace fracrecon::surface {

struct EdgeSnapOptions {
  // Largest move along the normal (mm); a crossing further away is not the
  // label's own edge (or the profile holds none) and the vertex stays.
  double max_shift_mm = 0.6;
  // How far inward (mm) the profile is searched for the bone's level: about
  // two blur sigmas, where a blurred step reaches its plateau (the same
  // reach as the segmentation's boundary refinement).
  double reach_mm = 1.6;
  // Passes of averaging each vertex's move with its neighbours' moves.
  int smoothing_passes = 2;
};

struct EdgeSnapReport {
  int64_t moved = 0;     // vertices moved to a crossing found on their profile
  int64_t contact = 0;   // vertices facing another label, left in place
  int64_t no_edge = 0;   // vertices whose profile held no crossing within max_shift_mm
  double mean_abs_shift_mm = 0;  // over moved vertices, after smoothing
};

// Moves the vertices of `mesh` (the surface of `label` in `labels`, LPS mm,
// outward vertex normals filled) to the CT's half-level crossing along their
// normals; `edges` holds the scan's soft-tissue and dense-cortex levels and
// the edge fraction (edge_level.h: a thin cortex's edge is not at half its
// blurred peak; dense_cortex_hu 0 = the plain fraction). Normals are
// recomputed. The labels must share the CT's grid.
EdgeSnapReport SnapToEdges(Mesh& mesh, const Volume& ct, const LabelVolume& labels, uint16_t label,
                           const EdgeModel& edges, const EdgeSnapOptions& options = {});

}  // namespace fracrecon::surface
