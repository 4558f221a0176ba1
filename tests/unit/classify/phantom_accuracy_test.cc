// Issue 4's accuracy targets on phantom cases: generate a small case into a
// temporary directory, read its truth surfaces back (truth/classes/F*.ply:
// the fragment surface in its fractured position with the per-face truth
// class) and its fractured and intact CTs (DICOM), classify the truth
// surfaces and compare. The intact tibia surface is the phantom's true
// intact tibia (in the intact scanner frame): the segment stage merges
// tibia, fibula and talus of the intact scan today, which is not what is
// under test here.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "engine/classify/class_confusion.h"
#include "engine/classify/classify.h"
#include "engine/io/mesh_io.h"
#include "engine/io/truth_io.h"
#include "engine/phantom/case_writer.h"
#include "engine/phantom/isosurface.h"
#include "engine/phantom/phantom.h"
#include "engine/pipeline/ct_input.h"
#include "tests/test_support.h"

namespace fracrecon::classify {
namespace {

void CheckCase(uint64_t seed, phantom::PhantomSize size = phantom::PhantomSize::kSmall) {
  SCOPED_TRACE("phantom seed " + std::to_string(seed));
  phantom::PhantomOptions po;
  po.seed = seed;
  po.size = size;
  auto generated = phantom::GeneratePhantom(po);
  ASSERT_TRUE(generated.ok()) << generated.error().ToString();
  testing::TempDir dir("case");
  ASSERT_TRUE(phantom::WritePhantomCase(*generated, dir.path()).ok());

  auto truth = io::ReadTruth(dir / "truth.json");
  ASSERT_TRUE(truth.ok()) << truth.error().ToString();
  auto fractured = pipeline::LoadCt(dir / "fractured");
  ASSERT_TRUE(fractured.ok()) << fractured.error().ToString();
  auto intact_ct = pipeline::LoadCt(dir / "intact");
  ASSERT_TRUE(intact_ct.ok()) << intact_ct.error().ToString();
  auto iso = phantom::ExtractIsosurface(generated->anatomy->intact.tibia.sdf);
  ASSERT_TRUE(iso.ok());
  const Mesh intact = Transformed(*iso, generated->intact_pose);

  std::vector<io::PlyData> surfaces;
  for (const io::TruthFragment& f : truth->fragments) {
    if (f.missing) continue;
    ASSERT_FALSE(f.classes.empty()) << f.id;
    auto ply = io::ReadPly(dir.path() / f.classes);
    ASSERT_TRUE(ply.ok()) << ply.error().ToString();
    ASSERT_EQ(ply->face_values.size(), static_cast<size_t>(ply->mesh.TriangleCount()));
    surfaces.push_back(std::move(*ply));
  }
  ASSERT_GE(surfaces.size(), 3u);
  ClassifyInput in;
  in.fractured_ct = &fractured->volume;
  in.intact_ct = &intact_ct->volume;
  in.intact_surface = &intact;
  for (const auto& s : surfaces) in.fragments.push_back(&s.mesh);
  auto result = ClassifyFragments(in);
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  ASSERT_EQ(result->fragments.size(), surfaces.size());

  ClassConfusion all;
  double true_fracture = 0, predicted_fracture = 0;
  for (size_t i = 0; i < surfaces.size(); ++i) {
    const ClassConfusion c =
        ScoreFaceClasses(surfaces[i].mesh, result->fragments[i].face_class, surfaces[i].face_values);
    all.Add(c);
    const double tf = c.TrueArea(SurfaceClass::kFracture), pf = result->fragments[i].fracture_mm2;
    true_fracture += tf;
    predicted_fracture += pf;
    if (c.Total() >= 200.0 && tf > 0) {
      EXPECT_LE(std::abs(pf - tf), 0.10 * tf) << "fragment " << i << ": fracture " << pf << " vs " << tf << " mm2";
    }
  }
  EXPECT_GE(all.Accuracy(), 0.92);
  EXPECT_GE(all.Recall(SurfaceClass::kPeriosteal), 0.85);
  EXPECT_GE(all.Recall(SurfaceClass::kFracture), 0.85);
  EXPECT_GE(all.Recall(SurfaceClass::kArticular), 0.85);
  EXPECT_LE(std::abs(predicted_fracture - true_fracture), 0.05 * true_fracture)
      << "total fracture " << predicted_fracture << " vs " << true_fracture << " mm2";
  // The phantom's own area bookkeeping agrees with the surfaces read back.
  EXPECT_NEAR(true_fracture, truth->total_fracture_area_mm2, 0.01 * true_fracture);
}

TEST(PhantomAccuracy, Seed8) { CheckCase(8); }
TEST(PhantomAccuracy, Seed10) { CheckCase(10); }
// Seed 3's F2 has a fracture face that meets the periosteum with no ridge
// between them, inside one 3353 mm2 patch (62 % periosteal): before decision
// 0073 the patch vote made it all periosteal (F2 fracture -61 %, the case's
// -19 %).
TEST(PhantomAccuracy, Seed3FractureFaceSharingAPatchWithThePeriosteum) { CheckCase(3); }
// The clinical size (0.4 mm voxels): the shaft's cortex reads its full
// density there and the thin cortex and the plate about half of it. With
// the cortex's level read at the median (before decision 0078) the plate
// gate refused every articular training face and thin cortex trained the
// fracture class: this case gave accuracy 0.7329, periosteal recall 0.664,
// articular 0.000 and fracture area +73 %.
TEST(PhantomAccuracy, ClinicalSizeSeed2) { CheckCase(2, phantom::PhantomSize::kClinical); }

}  // namespace
}  // namespace fracrecon::classify
