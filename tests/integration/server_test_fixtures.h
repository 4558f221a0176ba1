// Shared by the service's integration tests: a small bone-like CT and file
// reading. Header-only so each test stays one executable.
#pragma once

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "engine/core/volume.h"

namespace fracrecon::testing {

// A bone-like tube along z (cortex 1400 HU, cancellous 300 HU, soft tissue
// 40 HU, air outside), 40 x 40 x 24 voxels of 0.8 mm.
inline Volume TubePhantom() {
  ImageGeometry g;
  g.size = {40, 40, 24};
  g.spacing_mm = {0.8, 0.8, 0.8};
  g.origin_mm = {-16, -16, 0};
  Volume v(g, -1000);
  for (int k = 0; k < g.size.z(); ++k) {
    for (int j = 0; j < g.size.y(); ++j) {
      for (int i = 0; i < g.size.x(); ++i) {
        const double x = (i - 19.5) * 0.8, y = (j - 19.5) * 0.8;
        const double r = std::sqrt(x * x + y * y);
        int16_t hu = r < 15.0 ? 40 : -1000;
        if (r < 8.0) hu = 1400;
        if (r < 6.0) hu = 300;
        v.at(i, j, k) = hu;
      }
    }
  }
  return v;
}

// The whole file as bytes (empty when it cannot be read).
inline std::string ReadFile(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace fracrecon::testing
