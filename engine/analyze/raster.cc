#include "engine/analyze/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/Geometry>

namespace fracrecon::analyze {

Eigen::Vector3d Camera::Project(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d d = p - center;
  return {0.5 * width + d.dot(right) * pixels_per_mm, 0.5 * height - d.dot(up) * pixels_per_mm,
          d.dot(toward_viewer)};
}

Camera FitCamera(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& toward_viewer,
                 const Eigen::Vector3d& up, int width, int height, double margin) {
  Camera c;
  c.width = std::max(1, width);
  c.height = std::max(1, height);
  c.toward_viewer = toward_viewer.normalized();
  Eigen::Vector3d u = up - up.dot(c.toward_viewer) * c.toward_viewer;
  if (u.norm() < 1e-9) u = c.toward_viewer.unitOrthogonal();
  c.up = u.normalized();
  c.right = c.up.cross(c.toward_viewer);  // right × up = toward_viewer
  c.center = 0.5 * (lo + hi);
  // Extent of the box's corners on the image axes.
  double half_x = 0.0, half_y = 0.0;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d corner((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(),
                                 (k & 4) ? hi.z() : lo.z());
    half_x = std::max(half_x, std::abs((corner - c.center).dot(c.right)));
    half_y = std::max(half_y, std::abs((corner - c.center).dot(c.up)));
  }
  const double m = std::clamp(margin, 0.0, 0.45);
  const double usable = 1.0 - 2.0 * m;
  const double sx = half_x > 0 ? usable * c.width / (2.0 * half_x) : 1.0;
  const double sy = half_y > 0 ? usable * c.height / (2.0 * half_y) : 1.0;
  c.pixels_per_mm = std::max(1e-9, std::min(sx, sy));
  return c;
}

Canvas::Canvas(int width, int height, Rgb background) {
  image_.width = std::max(1, width);
  image_.height = std::max(1, height);
  const size_t n = static_cast<size_t>(image_.width) * static_cast<size_t>(image_.height);
  image_.rgb.resize(n * 3);
  for (size_t i = 0; i < n; ++i) std::copy(background.begin(), background.end(), image_.rgb.begin() + i * 3);
  depth_.assign(n, -std::numeric_limits<double>::infinity());
}

void Canvas::Draw(const Mesh& mesh, const std::vector<Rgb>& face_colour, const Camera& camera,
                  const Eigen::Vector3d& light, double ambient) {
  const int w = image_.width, h = image_.height;
  const Eigen::Vector3d l = light.normalized();
  const double a = std::clamp(ambient, 0.0, 1.0);
  for (int f = 0; f < mesh.TriangleCount(); ++f) {
    const Eigen::Vector3d p0 = mesh.vertices.row(mesh.triangles(f, 0)).transpose();
    const Eigen::Vector3d p1 = mesh.vertices.row(mesh.triangles(f, 1)).transpose();
    const Eigen::Vector3d p2 = mesh.vertices.row(mesh.triangles(f, 2)).transpose();
    const Eigen::Vector3d n = (p1 - p0).cross(p2 - p0);
    if (n.norm() <= 0) continue;
    const double shade = a + (1.0 - a) * std::abs(n.normalized().dot(l));
    const Rgb base = static_cast<size_t>(f) < face_colour.size() ? face_colour[static_cast<size_t>(f)]
                                                                 : Rgb{200, 200, 200};
    Rgb colour;
    for (int k = 0; k < 3; ++k) {
      colour[static_cast<size_t>(k)] =
          static_cast<uint8_t>(std::clamp(std::lround(base[static_cast<size_t>(k)] * shade), 0L, 255L));
    }
    const Eigen::Vector3d s0 = camera.Project(p0), s1 = camera.Project(p1), s2 = camera.Project(p2);
    // Signed doubled area in image coordinates; edge functions below are
    // divided by it so that the barycentric weights are positive inside for
    // either winding.
    const double area = (s1.x() - s0.x()) * (s2.y() - s0.y()) - (s1.y() - s0.y()) * (s2.x() - s0.x());
    if (std::abs(area) < 1e-12) continue;
    if (!s0.allFinite() || !s1.allFinite() || !s2.allFinite()) continue;
    // Pixel range, clamped in floating point before the conversion to int.
    auto pixel_range = [](double lo, double hi, int n) {
      return std::pair<int, int>{static_cast<int>(std::clamp(std::floor(lo), 0.0, n - 1.0)),
                                 static_cast<int>(std::clamp(std::ceil(hi), -1.0, n - 1.0))};
    };
    const auto [x_lo, x_hi] =
        pixel_range(std::min({s0.x(), s1.x(), s2.x()}), std::max({s0.x(), s1.x(), s2.x()}), w);
    const auto [y_lo, y_hi] =
        pixel_range(std::min({s0.y(), s1.y(), s2.y()}), std::max({s0.y(), s1.y(), s2.y()}), h);
    for (int y = y_lo; y <= y_hi; ++y) {
      const double py = y + 0.5;
      for (int x = x_lo; x <= x_hi; ++x) {
        const double px = x + 0.5;
        // Barycentric weights of the pixel centre.
        const double w0 = ((s1.x() - px) * (s2.y() - py) - (s1.y() - py) * (s2.x() - px)) / area;
        const double w1 = ((s2.x() - px) * (s0.y() - py) - (s2.y() - py) * (s0.x() - px)) / area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const double z = w0 * s0.z() + w1 * s1.z() + w2 * s2.z();  // linear: orthographic
        const size_t i = static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x);
        if (z <= depth_[i]) continue;
        depth_[i] = z;
        std::copy(colour.begin(), colour.end(), image_.rgb.begin() + static_cast<std::ptrdiff_t>(i * 3));
      }
    }
  }
}

}  // namespace fracrecon::analyze
