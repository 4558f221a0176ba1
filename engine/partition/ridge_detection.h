// Ridge (and valley) vertices of a surface from its principal curvatures:
// the sharp creases where a fracture surface meets the periosteal or
// articular surface, or where two fracture facets meet.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/surface/curvature.h"

namespace fracrecon::partition {

struct RidgeOptions {
  // A vertex is a ridge candidate when its largest absolute principal
  // curvature exceeds this (1/mm). A fracture edge turns ~60-120 degrees over
  // 1-3 mm (|k| ~ 0.4-1.5); smooth cortex stays below ~0.2 except at a
  // malleolar tip. Valid range (0, inf).
  double min_curvature_per_mm = 0.3;
  // Hysteresis: candidates above min_curvature_per_mm are kept only when their
  // connected ridge set holds a vertex above strong_factor * min; weak
  // isolated bumps (rough fracture texture, staircase remnants) drop out.
  // Valid range [1, inf).
  double strong_factor = 1.6;
  // Also mark valleys (concave creases, k2 < -min): re-entrant fracture edges.
  bool include_valleys = true;
};

struct RidgeMap {
  std::vector<uint8_t> vertex_ridge;  // #V: 1 on a ridge or valley
  Eigen::VectorXd strength;           // #V: max(k1, -k2) (or k1 only), 1/mm
  int ridge_vertices = 0;
};

// `curvature` must belong to `mesh` (#V entries).
RidgeMap DetectRidges(const Mesh& mesh, const surface::Curvature& curvature, const RidgeOptions& options = {});

}  // namespace fracrecon::partition
