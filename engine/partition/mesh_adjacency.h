// Face adjacency of a triangle mesh across its edges: the graph that patch
// growing walks.
#pragma once

#include <Eigen/Core>

#include "engine/core/mesh.h"

namespace fracrecon::partition {

using FaceNeighbours = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;  // #F by 3

// Row f, column e: the face across edge (triangles(f,e), triangles(f,(e+1)%3)),
// or -1 on a boundary edge or a non-manifold edge (more than two faces; such
// edges are treated as boundaries so growing never jumps between sheets).
FaceNeighbours ComputeFaceNeighbours(const Mesh& mesh);

}  // namespace fracrecon::partition
