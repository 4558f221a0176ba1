// A small software rasterizer for the report's pictures: orthographic
// projection, a z-buffer, flat Lambert shading, one colour per triangle.
//
// Why hand-written: report.html is written on servers with neither a display
// nor a GPU. Debian 12's VTK 9.1 renders through X11/GLX only, so it needs an
// OpenGL context from a display server; there is no packaged off-screen (OSMesa/EGL)
// variant that works without one reliably, and a job must not depend on an
// Xvfb beside it. Flat-shaded opaque triangles with a z-buffer are ~150 lines
// and fully deterministic; see docs/decisions/0040-analyze-report.md.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "engine/core/mesh.h"

namespace fracrecon::analyze {

using Rgb = std::array<uint8_t, 3>;

// An 8-bit RGB image, rows top to bottom, 3 bytes per pixel.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // width * height * 3

  Rgb At(int x, int y) const {
    const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

// An orthographic camera. The image's x axis is `right`, its y axis `up`
// (drawn upwards), and the viewer looks along -toward_viewer; `center` maps to
// the image centre. right, up, toward_viewer: a right-handed orthonormal frame.
struct Camera {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // LPS mm
  Eigen::Vector3d right = Eigen::Vector3d::UnitX();
  Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  Eigen::Vector3d toward_viewer = Eigen::Vector3d::UnitZ();
  double pixels_per_mm = 1.0;  // > 0
  int width = 256;             // pixels
  int height = 256;

  // Image position (x right, y down, pixel centres at +0.5) and depth
  // (larger = nearer the viewer) of a world point.
  Eigen::Vector3d Project(const Eigen::Vector3d& p) const;
};

// A camera looking along -toward_viewer with `up` (made orthogonal to it)
// that frames the axis-aligned box [lo, hi] with `margin` (fraction of the
// image on each side, 0..0.45).
Camera FitCamera(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& toward_viewer,
                 const Eigen::Vector3d& up, int width, int height, double margin = 0.08);

// A colour buffer with its depth buffer.
class Canvas {
 public:
  Canvas(int width, int height, Rgb background);

  // Draws every triangle of `mesh` (taken as is, e.g. already transformed)
  // with face_colour[f] (#F entries) shaded by |n · light| (two-sided, so
  // orientation does not matter): colour · (ambient + (1 - ambient)·|n·l|).
  // `light`: unit direction towards the light in world coordinates.
  void Draw(const Mesh& mesh, const std::vector<Rgb>& face_colour, const Camera& camera,
            const Eigen::Vector3d& light, double ambient = 0.25);

  const RgbImage& image() const { return image_; }
  // Depth of the nearest surface at a pixel, or -infinity where none.
  double DepthAt(int x, int y) const {
    return depth_[static_cast<size_t>(y) * static_cast<size_t>(image_.width) + static_cast<size_t>(x)];
  }

 private:
  RgbImage image_;
  std::vector<double> depth_;
};

}  // namespace fracrecon::analyze
