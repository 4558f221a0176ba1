// Closed test meshes with sharp creases, shared by the partition and
// classify tests: a finely subdivided box and a capped cylinder.
#pragma once

#include <cmath>
#include <map>
#include <numbers>
#include <tuple>
#include <vector>

#include "engine/core/mesh.h"

namespace fracrecon::testing {

// Box from lo to hi, every face an n x n grid of quads (2 triangles each),
// vertices shared along edges; outward normals.
inline Mesh MakeGridBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, int n) {
  std::map<std::tuple<long, long, long>, int> index;
  std::vector<Eigen::Vector3d> verts;
  std::vector<Eigen::Vector3i> tris;
  auto vertex = [&](const Eigen::Vector3d& p) {
    const auto key = std::make_tuple(std::lround(p.x() * 1e4), std::lround(p.y() * 1e4), std::lround(p.z() * 1e4));
    auto it = index.find(key);
    if (it != index.end()) return it->second;
    verts.push_back(p);
    index.emplace(key, static_cast<int>(verts.size()) - 1);
    return static_cast<int>(verts.size()) - 1;
  };
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      auto point = [&](int i, int j) {
        Eigen::Vector3d p;
        p(axis) = side ? hi(axis) : lo(axis);
        p(u) = lo(u) + (hi(u) - lo(u)) * i / n;
        p(v) = lo(v) + (hi(v) - lo(v)) * j / n;
        return vertex(p);
      };
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
          const int a = point(i, j), b = point(i + 1, j), c = point(i + 1, j + 1), d = point(i, j + 1);
          // (u, v, axis) is right-handed: counter-clockwise in (u, v) faces +axis.
          if (side) {
            tris.emplace_back(a, b, c);
            tris.emplace_back(a, c, d);
          } else {
            tris.emplace_back(a, c, b);
            tris.emplace_back(a, d, c);
          }
        }
      }
    }
  }
  Mesh m;
  m.vertices.resize(static_cast<Eigen::Index>(verts.size()), 3);
  for (size_t i = 0; i < verts.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = verts[i].transpose();
  m.triangles.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (size_t i = 0; i < tris.size(); ++i) m.triangles.row(static_cast<Eigen::Index>(i)) = tris[i].transpose();
  return m;
}

// Cylinder of `radius` around the z axis from z0 to z1, `segments` around,
// side rings every ~`step` mm, caps of concentric rings every ~`step` mm
// sharing the side's end rings; outward normals.
inline Mesh MakeCappedCylinder(double radius, double z0, double z1, int segments, double step) {
  std::vector<Eigen::Vector3d> verts;
  std::vector<Eigen::Vector3i> tris;
  const int side_rings = std::max(1, static_cast<int>(std::lround((z1 - z0) / step)));
  const int cap_rings = std::max(1, static_cast<int>(std::lround(radius / step)));
  auto ring = [&](double r, double z) {
    const int first = static_cast<int>(verts.size());
    for (int j = 0; j < segments; ++j) {
      const double a = 2.0 * std::numbers::pi * j / segments;
      verts.emplace_back(r * std::cos(a), r * std::sin(a), z);
    }
    return first;
  };
  // Strip between two rings; `outward` picks the winding.
  auto strip = [&](int r0, int r1, bool flip) {
    for (int j = 0; j < segments; ++j) {
      const int jn = (j + 1) % segments;
      const int a = r0 + j, b = r0 + jn, c = r1 + jn, d = r1 + j;
      if (!flip) {
        tris.emplace_back(a, b, c);
        tris.emplace_back(a, c, d);
      } else {
        tris.emplace_back(a, c, b);
        tris.emplace_back(a, d, c);
      }
    }
  };
  std::vector<int> side;
  for (int i = 0; i <= side_rings; ++i) side.push_back(ring(radius, z0 + (z1 - z0) * i / side_rings));
  for (int i = 0; i < side_rings; ++i) strip(side[static_cast<size_t>(i)], side[static_cast<size_t>(i) + 1], false);
  // Caps: rings inward from the side's end ring to a centre vertex.
  for (int cap = 0; cap < 2; ++cap) {
    const double z = cap ? z1 : z0;
    int outer = cap ? side.back() : side.front();
    for (int m = cap_rings - 1; m >= 1; --m) {
      const int inner = ring(radius * m / cap_rings, z);
      strip(outer, inner, cap == 0);
      outer = inner;
    }
    verts.emplace_back(0.0, 0.0, z);
    const int centre = static_cast<int>(verts.size()) - 1;
    for (int j = 0; j < segments; ++j) {
      const int a = outer + j, b = outer + (j + 1) % segments;
      if (cap) {
        tris.emplace_back(a, b, centre);
      } else {
        tris.emplace_back(a, centre, b);
      }
    }
  }
  Mesh m;
  m.vertices.resize(static_cast<Eigen::Index>(verts.size()), 3);
  for (size_t i = 0; i < verts.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = verts[i].transpose();
  m.triangles.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (size_t i = 0; i < tris.size(); ++i) m.triangles.row(static_cast<Eigen::Index>(i)) = tris[i].transpose();
  return m;
}

}  // namespace fracrecon::testing
