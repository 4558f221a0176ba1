// ClassifyFragments on a synthetic bone whose tissues are known by
// construction: a cylinder with a thin cortical shell on its side, a thicker,
// less dense subchondral plate on its bottom (articular) and, on top, a cut
// through cancellous bone with no cortex (fracture). The intact "limb" is a
// longer cylinder of the same make, whose plate faces a partner bone across
// a joint gap.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "engine/classify/class_confusion.h"
#include "engine/classify/classify.h"
#include "tests/unit/partition/test_meshes.h"

namespace fracrecon::classify {
namespace {

struct Look {
  double soft = 40, cortex = 1600, plate = 1100, cancellous = 300;
  double cortex_mm = 1.0, plate_mm = 2.0;
  double noise = 20, offset = 0;
};

// Cylinder r = 12 mm from z = 0 to z_top; `cut_top`: cancellous exposed on
// top (else cortex); `partner`: a bone slab z in [-8, -2] (its plate on top).
Volume Render(double z_top, bool cut_top, bool partner, const Look& look, uint64_t seed) {
  ImageGeometry g;
  g.spacing_mm = Eigen::Vector3d(0.5, 0.5, 0.5);
  g.size = Eigen::Vector3i(72, 72, 2 * static_cast<int>(z_top) + 36);
  g.origin_mm = Eigen::Vector3d(-17.75, -17.75, -12.0);
  std::vector<float> hu(static_cast<size_t>(g.VoxelCount()));
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k));
        const double r = std::hypot(p.x(), p.y()), z = p.z();
        double v = look.soft;
        if (r < 12.0 && z > 0.0 && z < z_top) {
          v = look.cancellous;
          if (12.0 - r < look.cortex_mm) v = look.cortex;
          if (!cut_top && z_top - z < look.cortex_mm) v = look.cortex;
          if (z < look.plate_mm) v = look.plate;
        } else if (partner && r < 16.0 && z > -8.0 && z < -2.0) {
          v = z > -2.0 - look.plate_mm ? look.plate : look.cancellous;
        }
        hu[static_cast<size_t>(g.size.x() * (j + g.size.y() * static_cast<int64_t>(k)) + i)] =
            static_cast<float>(v);
      }
  // Point spread: two passes of a 3-voxel box filter per axis (sigma ~0.4 mm).
  std::vector<float> tmp(hu.size());
  const int64_t stride[3] = {1, g.size.x(), int64_t{g.size.x()} * g.size.y()};
  for (int pass = 0; pass < 2; ++pass) {
    for (int a = 0; a < 3; ++a) {
      for (int64_t idx = 0; idx < static_cast<int64_t>(hu.size()); ++idx) {
        const int64_t c = (idx / stride[a]) % g.size(a);
        const float lo = c > 0 ? hu[static_cast<size_t>(idx - stride[a])] : hu[static_cast<size_t>(idx)];
        const float hi = c + 1 < g.size(a) ? hu[static_cast<size_t>(idx + stride[a])] : hu[static_cast<size_t>(idx)];
        tmp[static_cast<size_t>(idx)] = (lo + hu[static_cast<size_t>(idx)] + hi) / 3.0f;
      }
      hu.swap(tmp);
    }
  }
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, look.noise);
  Volume out(g);
  for (size_t v = 0; v < hu.size(); ++v) {
    out.voxels[v] = static_cast<int16_t>(std::lround(hu[v] + look.offset + noise(rng)));
  }
  return out;
}

std::vector<int> TruthClasses(const Mesh& m, double z_top) {
  const Vertices n = FaceNormals(m);
  std::vector<int> truth(static_cast<size_t>(m.TriangleCount()), 0);
  for (int f = 0; f < m.TriangleCount(); ++f) {
    const double z = (m.vertices(m.triangles(f, 0), 2) + m.vertices(m.triangles(f, 1), 2) +
                      m.vertices(m.triangles(f, 2), 2)) / 3.0;
    if (n(f, 2) > 0.7 && z > z_top - 0.01) truth[static_cast<size_t>(f)] = 1;
    if (n(f, 2) < -0.7 && z < 0.01) truth[static_cast<size_t>(f)] = 2;
  }
  return truth;
}

struct Case {
  Volume fractured, intact;
  Mesh fragment, intact_surface;
};

Case MakeCase(const Look& look) {
  Case c;
  c.fractured = Render(24.0, true, false, look, 11);
  c.intact = Render(36.0, false, true, look, 12);
  c.fragment = testing::MakeCappedCylinder(12.0, 0.0, 24.0, 96, 0.8);
  c.intact_surface = testing::MakeCappedCylinder(12.0, 0.0, 36.0, 96, 0.8);
  return c;
}

ClassConfusion RunCase(const Case& c, bool with_intact, ClassifyResult* out = nullptr) {
  ClassifyInput in;
  in.fractured_ct = &c.fractured;
  in.fragments = {&c.fragment};
  if (with_intact) {
    in.intact_ct = &c.intact;
    in.intact_surface = &c.intact_surface;
  }
  auto r = ClassifyFragments(in);
  EXPECT_TRUE(r.ok()) << r.error().ToString();
  if (!r.ok()) return {};
  if (out != nullptr) *out = *r;
  return ScoreFaceClasses(c.fragment, r->fragments[0].face_class, TruthClasses(c.fragment, 24.0));
}

TEST(ClassifySynthetic, SeparatesCortexCutAndPlateWithIntactTraining) {
  const Case c = MakeCase({});
  ClassifyResult r;
  const ClassConfusion conf = RunCase(c, true, &r);
  EXPECT_GE(conf.Accuracy(), 0.92);
  EXPECT_GE(conf.Recall(SurfaceClass::kPeriosteal), 0.85);
  EXPECT_GE(conf.Recall(SurfaceClass::kFracture), 0.85);
  EXPECT_GE(conf.Recall(SurfaceClass::kArticular), 0.85);
  // The cut disc is pi 12^2 = 452 mm2.
  ASSERT_EQ(r.fragments.size(), 1u);
  EXPECT_NEAR(r.fragments[0].fracture_mm2, conf.TrueArea(SurfaceClass::kFracture),
              0.10 * conf.TrueArea(SurfaceClass::kFracture));
  EXPECT_NEAR(r.fragments[0].total_mm2, SurfaceArea(c.fragment), 1e-6);
  EXPECT_GT(r.model.training_intact[static_cast<int>(SurfaceClass::kArticular)], 0);
  EXPECT_GT(r.model.training_fragments[static_cast<int>(SurfaceClass::kFracture)], 0);
  // Outer faces are everything but fracture.
  const auto outer = r.fragments[0].OuterFaces();
  for (size_t f = 0; f < outer.size(); ++f) {
    EXPECT_EQ(outer[f] != 0, r.fragments[0].face_class[f] != SurfaceClass::kFracture);
  }
}

TEST(ClassifySynthetic, SameAnswerAfterHuShiftAndDoubledNoise) {
  for (double offset : {-150.0, 150.0}) {
    Look look;
    look.offset = offset;
    look.noise = 40.0;
    const ClassConfusion conf = RunCase(MakeCase(look), true);
    EXPECT_GE(conf.Accuracy(), 0.92) << offset;
    EXPECT_GE(conf.Recall(SurfaceClass::kFracture), 0.85) << offset;
    EXPECT_GE(conf.Recall(SurfaceClass::kArticular), 0.85) << offset;
  }
}

TEST(ClassifySynthetic, WithoutIntactTellsCortexFromCut) {
  const Case c = MakeCase({});
  ClassifyResult r;
  const ClassConfusion conf = RunCase(c, false, &r);
  // No articular training exists: the plate is outer surface (not fracture).
  EXPECT_FALSE(r.model.class_present[static_cast<int>(SurfaceClass::kArticular)]);
  EXPECT_FALSE(r.model.notes.empty());
  EXPECT_GE(conf.Recall(SurfaceClass::kFracture), 0.85);
  const double outer_true = conf.TrueArea(SurfaceClass::kPeriosteal) + conf.TrueArea(SurfaceClass::kArticular);
  const double outer_right = conf.area_mm2[0][0] + conf.area_mm2[0][2] + conf.area_mm2[2][0] + conf.area_mm2[2][2];
  EXPECT_GE(outer_right / outer_true, 0.9);
}

TEST(ClassifySynthetic, PatchOverrideRelabelsAWholePatch) {
  const Case c = MakeCase({});
  ClassifyResult first;
  RunCase(c, true, &first);
  ASSERT_EQ(first.fragments.size(), 1u);
  // The patch holding the most fracture area becomes periosteal.
  const auto& fc = first.fragments[0];
  std::vector<double> fracture(static_cast<size_t>(fc.patch_count), 0.0);
  const Eigen::VectorXd areas = FaceAreas(c.fragment);
  for (size_t f = 0; f < fc.face_class.size(); ++f) {
    if (fc.face_class[f] == SurfaceClass::kFracture) fracture[static_cast<size_t>(fc.face_patch[f])] += areas(static_cast<Eigen::Index>(f));
  }
  const int patch = static_cast<int>(std::max_element(fracture.begin(), fracture.end()) - fracture.begin());
  ClassifyInput in;
  in.fractured_ct = &c.fractured;
  in.fragments = {&c.fragment};
  in.intact_ct = &c.intact;
  in.intact_surface = &c.intact_surface;
  in.overrides = {{.fragment = 0, .patch = patch, .label = SurfaceClass::kPeriosteal}};
  auto r = ClassifyFragments(in);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_NEAR(r->fragments[0].fracture_mm2, fc.fracture_mm2 - fracture[static_cast<size_t>(patch)], 1e-6);
  in.overrides = {{.fragment = 0, .patch = 100000, .label = SurfaceClass::kPeriosteal}};
  EXPECT_FALSE(ClassifyFragments(in).ok());
}

TEST(ClassifySynthetic, RejectsBadInput) {
  ClassifyInput in;
  EXPECT_EQ(ClassifyFragments(in).error().code, ErrorCode::kInvalidArgument);
  const Case c = MakeCase({});
  in.fractured_ct = &c.fractured;
  EXPECT_FALSE(ClassifyFragments(in).ok());  // no fragments
  in.fragments = {&c.fragment};
  in.intact_ct = &c.intact;  // without its surface
  EXPECT_EQ(ClassifyFragments(in).error().code, ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace fracrecon::classify
