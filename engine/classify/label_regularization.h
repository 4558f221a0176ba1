// From per-face class scores to per-face classes that respect the surface's
// structure: a few passes of neighbour averaging of the log-posteriors (a
// cheap stand-in for an MRF: single faces' noisy profiles borrow evidence
// from their neighbours), then a vote per patch. A patch dominated by one
// class (the paper's assumption: a patch bounded by ridges is one tissue)
// takes that class whole; a mixed patch (its ridges leaked) keeps its
// per-face classes, so a leak costs accuracy locally instead of everywhere.
// Optionally a voted patch keeps a large minority region that continues a
// neighbour patch's class (PatchVoteOptions::min_region_mm2, decision 0073).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/core/surface_class.h"
#include "engine/partition/mesh_adjacency.h"

namespace fracrecon::classify {

// scores: #F by 3 (in/out). Each pass replaces a face's row by the mean of
// itself and its edge neighbours.
void SmoothFaceScores(const partition::FaceNeighbours& neighbours, int passes, Eigen::MatrixXd& scores);

struct PatchVoteOptions {
  // A patch takes its majority class when that class covers at least this
  // share of its area. Valid range (0.5, 1]; 1 disables whole-patch votes.
  double min_purity = 0.7;
  // A connected region of a minority class inside a voted patch keeps its
  // class when it covers at least this area (mm2); <= 0: the vote takes the
  // whole patch. A ridge-bounded patch can still hold two tissues where a
  // fracture surface meets the periosteum at a shallow angle (no ridge
  // between them). Alone, this keeps many wrong islands too (predicted
  // articular on thick shaft cortex; decision 0073), hence
  // continuations_only.
  double min_region_mm2 = 0.0;
  // With min_region_mm2 > 0: keep only regions that border a face of
  // another patch voted their class, i.e. that continue a neighbour's
  // tissue across a patch border drawn where no ridge separated the two
  // (an articular surface running smoothly into the metaphysis at the joint
  // margin). An island of one class inside a patch of another is voted over.
  bool continuations_only = false;
};

// face_class (#F, in/out), face_patch #F, face_areas #F; neighbours (edge
// adjacency) is read only for options.min_region_mm2 > 0. Returns how many
// patches were voted.
int VotePatches(const std::vector<int>& face_patch, int patch_count, const Eigen::VectorXd& face_areas,
                std::vector<SurfaceClass>& face_class, const PatchVoteOptions& options = {},
                const partition::FaceNeighbours* neighbours = nullptr);

// Rim growth (decision 0035): predicted fracture spreads into neighbouring
// periosteal-predicted faces that lie on a ridge band (face_ridge #F), up to
// max_distance_mm of geodesic distance (face centroid to face centroid)
// from the nearest fracture face. Where a fracture surface meets the
// periosteum, the inward profile of a fracture face within about a cortex
// thickness of the edge runs along the cut cortex and reads cortical; on a
// smoothed (segmented) surface that edge is a rounded ridge band, and the
// band, not the profile, says where the fracture surface ends.
//
// split_lead_mm >= 0 splits the band (decision 0036): the periosteal faces
// off the band grow into it too, and a band face turns fracture only when
// its nearest fracture face is nearer than its nearest off-band periosteal
// face plus split_lead_mm. The crest of the rounded edge, not the reach,
// then bounds the growth. split_lead_mm < 0: fracture alone grows, up to
// max_distance_mm.
//
// centroids: #F by 3. Returns the area relabelled (mm2). max_distance_mm
// <= 0: no-op.
double GrowFractureIntoRidges(const partition::FaceNeighbours& neighbours, const Vertices& centroids,
                              const Eigen::VectorXd& face_areas, const std::vector<uint8_t>& face_ridge,
                              double max_distance_mm, std::vector<SurfaceClass>& face_class,
                              double split_lead_mm = -1.0);

}  // namespace fracrecon::classify
