#include "engine/analyze/raster.h"

#include <gtest/gtest.h>

#include <limits>

#include "engine/core/mesh_primitives.h"

namespace fracrecon::analyze {
namespace {

constexpr Rgb kWhite = {255, 255, 255};

// 10 x 10 pixels, 1 px per mm, looking down -z at the square [0,10]².
Camera TenByTen() {
  Camera c;
  c.center = {5, 5, 0};
  c.right = Eigen::Vector3d::UnitX();
  c.up = Eigen::Vector3d::UnitY();
  c.toward_viewer = Eigen::Vector3d::UnitZ();
  c.pixels_per_mm = 1.0;
  c.width = c.height = 10;
  return c;
}

Mesh OneTriangle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  Mesh m;
  m.vertices.resize(3, 3);
  m.vertices.row(0) = a.transpose();
  m.vertices.row(1) = b.transpose();
  m.vertices.row(2) = c.transpose();
  m.triangles.resize(1, 3);
  m.triangles << 0, 1, 2;
  return m;
}

Mesh Square(double z) {  // [0,10]² at height z, two triangles
  Mesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, z, 10, 0, z, 10, 10, z, 0, 10, z;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 0, 2, 3;
  return m;
}

TEST(Raster, ATriangleCoversThePixelsWhoseCentresLieInside) {
  Canvas canvas(10, 10, kWhite);
  // World (0,0), (10,0), (0,10): on the image (y down) the lower-left half,
  // the pixels with x <= y (centres on the diagonal count as inside).
  canvas.Draw(OneTriangle({0, 0, 0}, {10, 0, 0}, {0, 10, 0}), {Rgb{200, 0, 0}}, TenByTen(),
              Eigen::Vector3d::UnitZ(), 0.0);
  int covered = 0;
  for (int y = 0; y < 10; ++y) {
    for (int x = 0; x < 10; ++x) {
      const bool inside = canvas.image().At(x, y) != kWhite;
      EXPECT_EQ(inside, x <= y) << x << "," << y;
      covered += inside;
    }
  }
  EXPECT_EQ(covered, 55);
  // Facing the light straight on: the full colour.
  EXPECT_EQ(canvas.image().At(0, 9), (Rgb{200, 0, 0}));
  EXPECT_EQ(canvas.DepthAt(9, 0), -std::numeric_limits<double>::infinity());
}

TEST(Raster, WindingDoesNotMatter) {
  Canvas a(10, 10, kWhite), b(10, 10, kWhite);
  a.Draw(OneTriangle({0, 0, 0}, {10, 0, 0}, {0, 10, 0}), {Rgb{0, 0, 200}}, TenByTen(),
         Eigen::Vector3d::UnitZ());
  b.Draw(OneTriangle({0, 0, 0}, {0, 10, 0}, {10, 0, 0}), {Rgb{0, 0, 200}}, TenByTen(),
         Eigen::Vector3d::UnitZ());
  EXPECT_EQ(a.image().rgb, b.image().rgb);
}

TEST(Raster, TrianglesOffTheImageOrNotFiniteDrawNothing) {
  Canvas canvas(10, 10, kWhite);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  canvas.Draw(OneTriangle({1e12, 0, 0}, {2e12, 0, 0}, {1e12, 1e12, 0}), {Rgb{1, 2, 3}}, TenByTen(),
              Eigen::Vector3d::UnitZ());
  canvas.Draw(OneTriangle({-50, -50, 0}, {-40, -50, 0}, {-50, -40, 0}), {Rgb{1, 2, 3}}, TenByTen(),
              Eigen::Vector3d::UnitZ());
  canvas.Draw(OneTriangle({nan, 0, 0}, {10, 0, 0}, {0, 10, 0}), {Rgb{1, 2, 3}}, TenByTen(),
              Eigen::Vector3d::UnitZ());
  EXPECT_EQ(canvas.image().rgb, Canvas(10, 10, kWhite).image().rgb);
}

TEST(Raster, TheNearerSurfaceWinsWhateverTheDrawingOrder) {
  const Rgb red = {200, 0, 0}, blue = {0, 0, 200};
  for (const bool near_first : {true, false}) {
    Canvas canvas(10, 10, kWhite);
    const Mesh near = Square(2.0), far = Square(1.0);
    if (near_first) {
      canvas.Draw(near, {blue, blue}, TenByTen(), Eigen::Vector3d::UnitZ(), 0.0);
      canvas.Draw(far, {red, red}, TenByTen(), Eigen::Vector3d::UnitZ(), 0.0);
    } else {
      canvas.Draw(far, {red, red}, TenByTen(), Eigen::Vector3d::UnitZ(), 0.0);
      canvas.Draw(near, {blue, blue}, TenByTen(), Eigen::Vector3d::UnitZ(), 0.0);
    }
    for (int y = 0; y < 10; ++y) {
      for (int x = 0; x < 10; ++x)
        ASSERT_EQ(canvas.image().At(x, y), blue) << x << "," << y << " " << near_first;
    }
    EXPECT_NEAR(canvas.DepthAt(5, 5), 2.0, 1e-12);
  }
}

TEST(Raster, LambertShadingDarkensFacesTurnedFromTheLight) {
  Canvas lit(10, 10, kWhite), grazing(10, 10, kWhite);
  const Mesh square = Square(0.0);
  lit.Draw(square, {Rgb{200, 200, 200}, Rgb{200, 200, 200}}, TenByTen(), Eigen::Vector3d::UnitZ(), 0.2);
  // Light at 60° from the normal: 0.2 + 0.8 · 0.5 = 0.6 of the colour.
  grazing.Draw(square, {Rgb{200, 200, 200}, Rgb{200, 200, 200}}, TenByTen(),
               Eigen::Vector3d(std::sqrt(3.0) / 2, 0, 0.5), 0.2);
  EXPECT_EQ(lit.image().At(5, 5)[0], 200);
  EXPECT_EQ(grazing.image().At(5, 5)[0], 120);
}

TEST(Raster, FitCameraFramesTheBoxInsideTheMargin) {
  const Eigen::Vector3d lo(-10, 20, 0), hi(30, 25, 80);
  // Anterior view in LPS: viewer at -y, superior up.
  const Camera cam = FitCamera(lo, hi, Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, 0, 1), 200, 100, 0.1);
  EXPECT_LT((cam.right - Eigen::Vector3d::UnitX()).norm(), 1e-12);  // the patient's left to the image's right
  EXPECT_LT((cam.right.cross(cam.up) - cam.toward_viewer).norm(), 1e-12);
  double min_x = 1e9, max_x = -1e9, min_y = 1e9, max_y = -1e9;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d p((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(), (k & 4) ? hi.z() : lo.z());
    const Eigen::Vector3d s = cam.Project(p);
    min_x = std::min(min_x, s.x());
    max_x = std::max(max_x, s.x());
    min_y = std::min(min_y, s.y());
    max_y = std::max(max_y, s.y());
  }
  EXPECT_GE(min_x, 20 - 1e-9);
  EXPECT_LE(max_x, 180 + 1e-9);
  EXPECT_GE(min_y, 10 - 1e-9);
  EXPECT_LE(max_y, 90 + 1e-9);
  EXPECT_NEAR(max_y - min_y, 80.0, 1e-9);  // the tall box fills the usable height
  // Superior is up: the top of the box has the smaller image y.
  EXPECT_LT(cam.Project({0, 20, 80}).y(), cam.Project({0, 20, 0}).y());
}

TEST(Raster, AClosedBoxShowsOnlyItsNearFace) {
  const Mesh box = MakeBox({0, 0, 0}, {10, 10, 10});
  std::vector<Rgb> colours(static_cast<size_t>(box.TriangleCount()), Rgb{0, 0, 0});
  const Vertices n = FaceNormals(box);
  for (int f = 0; f < box.TriangleCount(); ++f) {
    if (n(f, 2) > 0.9) colours[static_cast<size_t>(f)] = {0, 200, 0};  // the +z face, facing the viewer
  }
  const Camera cam =
      FitCamera({0, 0, 0}, {10, 10, 10}, Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY(), 40, 40);
  Canvas canvas(40, 40, kWhite);
  canvas.Draw(box, colours, cam, Eigen::Vector3d::UnitZ(), 0.0);
  EXPECT_EQ(canvas.image().At(20, 20), (Rgb{0, 200, 0}));
  EXPECT_NEAR(canvas.DepthAt(20, 20), 5.0, 1e-9);  // +z face, 5 mm in front of the centre
}

}  // namespace
}  // namespace fracrecon::analyze
