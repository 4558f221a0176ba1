// Neighbour smoothing, patch vote and rim growth on small planar meshes
// whose answers are known by construction.
#include "engine/classify/label_regularization.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "engine/partition/mesh_adjacency.h"

namespace fracrecon::classify {
namespace {

// nx by ny unit squares in the z = 0 plane, two triangles each (face 2q and
// 2q + 1 for square q = j * nx + i).
Mesh PlanarGrid(int nx, int ny) {
  Mesh m;
  m.vertices.resize((nx + 1) * (ny + 1), 3);
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) m.vertices.row(j * (nx + 1) + i) << i, j, 0.0;
  }
  m.triangles.resize(2 * nx * ny, 3);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 2, d = a + nx + 1;
      const int q = j * nx + i;
      m.triangles.row(2 * q) << a, b, c;
      m.triangles.row(2 * q + 1) << a, c, d;
    }
  }
  return m;
}

Vertices Centroids(const Mesh& m) {
  Vertices c(m.TriangleCount(), 3);
  for (int f = 0; f < m.TriangleCount(); ++f) {
    c.row(f) = (m.vertices.row(m.triangles(f, 0)) + m.vertices.row(m.triangles(f, 1)) +
                m.vertices.row(m.triangles(f, 2))) /
               3.0;
  }
  return c;
}

TEST(GrowFractureIntoRidges, ReachesIntoTheRidgeBandOnlyAndOnlyAsFarAsAllowed) {
  // 20 x 10 mm: fracture for x < 5, periosteal elsewhere; a ridge band at
  // 5 <= x < 9 (touching the fracture) and another at 13 <= x < 15 (not
  // touching it); the band's top rows (y >= 8) are articular.
  const Mesh m = PlanarGrid(20, 10);
  const Vertices c = Centroids(m);
  const int nf = m.TriangleCount();
  std::vector<SurfaceClass> cls(static_cast<size_t>(nf), SurfaceClass::kPeriosteal);
  std::vector<uint8_t> ridge(static_cast<size_t>(nf), 0);
  for (int f = 0; f < nf; ++f) {
    const double x = c(f, 0), y = c(f, 1);
    if (x < 5) cls[static_cast<size_t>(f)] = SurfaceClass::kFracture;
    if ((x >= 5 && x < 9) || (x >= 13 && x < 15)) ridge[static_cast<size_t>(f)] = 1;
    if (x >= 5 && x < 9 && y >= 8) cls[static_cast<size_t>(f)] = SurfaceClass::kArticular;
  }
  const auto nb = partition::ComputeFaceNeighbours(m);
  const Eigen::VectorXd areas = FaceAreas(m);

  std::vector<SurfaceClass> none = cls;
  EXPECT_EQ(GrowFractureIntoRidges(nb, c, areas, ridge, 0.0, none), 0.0);
  EXPECT_EQ(none, cls);

  std::vector<SurfaceClass> grown = cls;
  const double area = GrowFractureIntoRidges(nb, c, areas, ridge, 2.0, grown);
  EXPECT_GT(area, 0.0);
  double relabelled = 0.0;
  for (int f = 0; f < nf; ++f) {
    const double x = c(f, 0), y = c(f, 1);
    const SurfaceClass before = cls[static_cast<size_t>(f)], after = grown[static_cast<size_t>(f)];
    if (before != after) {
      relabelled += areas(f);
      EXPECT_EQ(before, SurfaceClass::kPeriosteal);
      EXPECT_EQ(after, SurfaceClass::kFracture);
      // Geodesic reach >= straight distance from the last fracture centroid (x = 4.67).
      EXPECT_LE(x, 4.67 + 2.0 + 1e-9) << "face " << f;
      EXPECT_EQ(ridge[static_cast<size_t>(f)], 1);
    }
    // Within 1.1 mm of the fracture along the band every periosteal face turns.
    if (x < 5.75 && x >= 5 && y < 7) {
      EXPECT_EQ(after, SurfaceClass::kFracture) << "face " << f;
    }
    if (before == SurfaceClass::kArticular) {
      EXPECT_EQ(after, SurfaceClass::kArticular);
    }
    if (x >= 13) {
      EXPECT_EQ(after, SurfaceClass::kPeriosteal) << "the detached band stays";
    }
    if (x >= 9 && x < 13) {
      EXPECT_EQ(after, before) << "no growth off the ridge band";
    }
  }
  EXPECT_DOUBLE_EQ(area, relabelled);
}

TEST(GrowFractureIntoRidges, ASplitBandStopsWhereThePeriostealSideIsNearerThanTheFractureSideAndItsLead) {
  // 30 x 4 mm: fracture for x < 6, a ridge band at 6 <= x < 16, periosteal
  // off the band for x >= 16. The reach (20 mm) would take the whole band;
  // split, a band face turns fracture while its distance to the last
  // fracture centroid (x ~ 5.67) is below its distance to the first
  // off-band periosteal centroid (x ~ 16.33) plus the lead.
  const Mesh m = PlanarGrid(30, 4);
  const Vertices c = Centroids(m);
  const int nf = m.TriangleCount();
  std::vector<SurfaceClass> cls(static_cast<size_t>(nf), SurfaceClass::kPeriosteal);
  std::vector<uint8_t> ridge(static_cast<size_t>(nf), 0);
  for (int f = 0; f < nf; ++f) {
    const double x = c(f, 0);
    if (x < 6) cls[static_cast<size_t>(f)] = SurfaceClass::kFracture;
    if (x >= 6 && x < 16) ridge[static_cast<size_t>(f)] = 1;
  }
  const auto nb = partition::ComputeFaceNeighbours(m);
  const Eigen::VectorXd areas = FaceAreas(m);

  std::vector<SurfaceClass> unsplit = cls;
  GrowFractureIntoRidges(nb, c, areas, ridge, 20.0, unsplit);
  for (int f = 0; f < nf; ++f) {
    if (ridge[static_cast<size_t>(f)] != 0) {
      EXPECT_EQ(unsplit[static_cast<size_t>(f)], SurfaceClass::kFracture);
    }
  }

  for (const double lead : {0.0, 2.0}) {
    std::vector<SurfaceClass> split = cls;
    GrowFractureIntoRidges(nb, c, areas, ridge, 20.0, split, lead);
    // The midpoint of the band, moved toward the periosteum by half the lead;
    // geodesic paths along the triangle graph are a little longer than
    // straight lines, so faces within 1 mm of it may go either way.
    const double boundary = 0.5 * (5.67 + 16.33) + 0.5 * lead;
    for (int f = 0; f < nf; ++f) {
      const double x = c(f, 0);
      const SurfaceClass after = split[static_cast<size_t>(f)];
      if (x < 6) {
        EXPECT_EQ(after, SurfaceClass::kFracture);
      } else if (x >= 16) {
        EXPECT_EQ(after, SurfaceClass::kPeriosteal) << "off-band periosteum never turns";
      } else if (x < boundary - 1.0) {
        EXPECT_EQ(after, SurfaceClass::kFracture) << "lead " << lead << " x " << x;
      } else if (x > boundary + 1.0) {
        EXPECT_EQ(after, SurfaceClass::kPeriosteal) << "lead " << lead << " x " << x;
      }
    }
  }
}

TEST(VotePatches, PurePatchTakesItsMajorityMixedPatchKeepsItsFaces) {
  const Mesh m = PlanarGrid(4, 1);  // 8 faces of 0.5 mm2
  const Eigen::VectorXd areas = FaceAreas(m);
  const std::vector<int> patch{0, 0, 0, 0, 1, 1, 1, 1};
  std::vector<SurfaceClass> cls{SurfaceClass::kFracture,   SurfaceClass::kFracture,  SurfaceClass::kFracture,
                                SurfaceClass::kPeriosteal, SurfaceClass::kFracture,  SurfaceClass::kFracture,
                                SurfaceClass::kArticular,  SurfaceClass::kArticular};
  EXPECT_EQ(VotePatches(patch, 2, areas, cls, {.min_purity = 0.7}), 1);
  for (int f = 0; f < 4; ++f) EXPECT_EQ(cls[static_cast<size_t>(f)], SurfaceClass::kFracture);
  EXPECT_EQ(cls[6], SurfaceClass::kArticular);  // 50 %: below purity, kept per face
}

TEST(VotePatches, AMinorityRegionContinuingANeighbourPatchKeepsItsClassAnIslandDoesNot) {
  // 30 x 10 mm. Patch 0 (x < 10) is articular. Patch 1 (x >= 10) is mostly
  // periosteal with two articular regions: a 40 mm2 band at 10 <= x < 14
  // that borders patch 0 (the articular surface running on past a patch
  // border where no ridge was) and a 16 mm2 island at 20 <= x < 24,
  // 3 <= y < 7 that borders nothing articular. Patch 1 is 72 % periosteal.
  const Mesh m = PlanarGrid(30, 10);
  const Vertices c = Centroids(m);
  const Eigen::VectorXd areas = FaceAreas(m);
  const auto nb = partition::ComputeFaceNeighbours(m);
  const int nf = m.TriangleCount();
  std::vector<int> patch(static_cast<size_t>(nf));
  std::vector<SurfaceClass> start(static_cast<size_t>(nf), SurfaceClass::kPeriosteal);
  const auto in_band = [&](int f) { return c(f, 0) >= 10 && c(f, 0) < 14; };
  const auto in_island = [&](int f) { return c(f, 0) >= 20 && c(f, 0) < 24 && c(f, 1) >= 3 && c(f, 1) < 7; };
  for (int f = 0; f < nf; ++f) {
    patch[static_cast<size_t>(f)] = c(f, 0) < 10 ? 0 : 1;
    if (c(f, 0) < 10 || in_band(f) || in_island(f)) start[static_cast<size_t>(f)] = SurfaceClass::kArticular;
  }
  const auto vote = [&](const PatchVoteOptions& options) {
    std::vector<SurfaceClass> cls = start;
    EXPECT_EQ(VotePatches(patch, 2, areas, cls, options, &nb), 2);
    return cls;
  };
  const auto count = [&](const std::vector<SurfaceClass>& cls, const auto& where) {
    int n = 0;
    for (int f = 0; f < nf; ++f) n += where(f) && cls[static_cast<size_t>(f)] == SurfaceClass::kArticular;
    return n;
  };
  const auto band_faces = count(start, in_band), island_faces = count(start, in_island);
  ASSERT_EQ(band_faces, 80);
  ASSERT_EQ(island_faces, 32);

  // Continuations only: the band stays articular, the island is voted over.
  auto cls = vote({.min_purity = 0.7, .min_region_mm2 = 10.0, .continuations_only = true});
  EXPECT_EQ(count(cls, in_band), band_faces);
  EXPECT_EQ(count(cls, in_island), 0);
  // Every region of the size kept: both stay.
  cls = vote({.min_purity = 0.7, .min_region_mm2 = 10.0, .continuations_only = false});
  EXPECT_EQ(count(cls, in_band), band_faces);
  EXPECT_EQ(count(cls, in_island), island_faces);
  // A floor above the band's area, or no neighbours given: the whole patch is voted.
  cls = vote({.min_purity = 0.7, .min_region_mm2 = 50.0, .continuations_only = true});
  EXPECT_EQ(count(cls, in_band), 0);
  std::vector<SurfaceClass> plain = start;
  VotePatches(patch, 2, areas, plain,
              {.min_purity = 0.7, .min_region_mm2 = 10.0, .continuations_only = true});
  EXPECT_EQ(count(plain, in_band), 0);
  // Patch 0 is untouched throughout.
  for (int f = 0; f < nf; ++f) {
    if (patch[static_cast<size_t>(f)] == 0) {
      EXPECT_EQ(cls[static_cast<size_t>(f)], SurfaceClass::kArticular);
    }
  }
}

}  // namespace
}  // namespace fracrecon::classify
