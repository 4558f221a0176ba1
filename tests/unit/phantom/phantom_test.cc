// Whole-case properties of GeneratePhantom on tiny cases (about a second
// each, also under the sanitizers): determinism, ids and order, transforms,
// no interpenetration, volumes against labels, connectivity, class areas,
// truth surfaces against the anatomy, HU levels.
#include "engine/phantom/phantom.h"

#include <cmath>
#include <map>
#include <numbers>
#include <queue>

#include <gtest/gtest.h>

#include "engine/phantom/fragment_surface.h"
#include "tests/unit/phantom/tiny_case.h"

namespace fracrecon::phantom {
namespace {

using testing_support::TinyOptions;

// Generated once per (seed, fragments, missing); nullptr (and a failure) when
// generation fails.
const PhantomCase* Case(uint64_t seed, int fragments = 5, int missing = 0) {
  static std::map<std::tuple<uint64_t, int, int>, PhantomCase> cache;
  auto key = std::make_tuple(seed, fragments, missing);
  auto it = cache.find(key);
  if (it == cache.end()) {
    PhantomOptions o = TinyOptions(seed, fragments);
    o.missing = missing;
    auto c = GeneratePhantom(o);
    if (!c.ok()) {
      ADD_FAILURE() << "seed " << seed << ": " << c.error().ToString();
      return nullptr;
    }
    it = cache.emplace(key, std::move(c).value()).first;
  }
  return &it->second;
}

std::map<uint16_t, int64_t> LabelCounts(const LabelVolume& labels) {
  std::map<uint16_t, int64_t> counts;
  for (uint16_t l : labels.voxels) ++counts[l];
  return counts;
}

TEST(PhantomTest, SameSeedSameCaseOtherSeedOtherCaseWithProgress) {
  const PhantomCase* a = Case(33, 6);
  const PhantomCase* c = Case(34, 6);
  ASSERT_TRUE(a != nullptr && c != nullptr);
  std::vector<double> fractions;
  const Progress progress([&](double f, std::string_view) { fractions.push_back(f); });
  auto b = GeneratePhantom(TinyOptions(33, 6), progress);
  ASSERT_TRUE(b.ok()) << b.error().ToString();
  ASSERT_GT(fractions.size(), 5u);
  for (size_t i = 1; i < fractions.size(); ++i) EXPECT_GE(fractions[i], fractions[i - 1]);
  EXPECT_EQ(fractions.back(), 1.0);
  EXPECT_EQ(a->fractured_ct.voxels, b->fractured_ct.voxels);
  EXPECT_EQ(a->intact_ct.voxels, b->intact_ct.voxels);
  EXPECT_EQ(a->fractured_labels.voxels, b->fractured_labels.voxels);
  ASSERT_EQ(a->truth.fragments.size(), b->truth.fragments.size());
  for (size_t f = 0; f < a->truth.fragments.size(); ++f) {
    EXPECT_EQ(a->truth.fragments[f].transform.ToMatrix4(), b->truth.fragments[f].transform.ToMatrix4());
    EXPECT_EQ(a->truth.fragments[f].volume_mm3, b->truth.fragments[f].volume_mm3);
    EXPECT_EQ(a->truth.fragments[f].area.fracture_mm2, b->truth.fragments[f].area.fracture_mm2);
  }
  EXPECT_EQ(a->truth.fractured.series_instance_uid, b->truth.fractured.series_instance_uid);
  EXPECT_NE(a->truth.fractured.series_instance_uid, c->truth.fractured.series_instance_uid);
  EXPECT_NE(a->truth.fractured.series_instance_uid, a->truth.intact.series_instance_uid);
  EXPECT_NE(a->fractured_ct.voxels, c->fractured_ct.voxels);
  EXPECT_NE(a->truth.fragments[1].transform.ToMatrix4(), c->truth.fragments[1].transform.ToMatrix4());
}

TEST(PhantomTest, FragmentIdsLabelsAndOrder) {
  for (int k : {6, 8}) {
    const PhantomCase* cp = Case(k == 6 ? 33 : 31, k);
    ASSERT_NE(cp, nullptr);
    const PhantomCase& c = *cp;
    const auto& frags = c.truth.fragments;
    ASSERT_EQ(static_cast<int>(frags.size()), k);
    EXPECT_EQ(c.truth.base_fragment, "F1");
    for (int f = 0; f < k; ++f) {
      EXPECT_EQ(frags[f].id, "F" + std::to_string(f + 1));
      EXPECT_EQ(frags[f].label, f + 1);
      EXPECT_EQ(frags[f].bone, "tibia");
      EXPECT_FALSE(frags[f].missing);
      if (f >= 2) {
        EXPECT_GE(frags[f - 1].volume_mm3, frags[f].volume_mm3);
      }
    }
    EXPECT_TRUE(frags[0].transform.ToMatrix4().isIdentity(1e-12));
    ASSERT_EQ(c.truth.other_bones.size(), 2u);
    EXPECT_EQ(c.truth.other_bones[0].name, "fibula");
    EXPECT_EQ(c.truth.other_bones[0].label, k + 1);
    EXPECT_EQ(c.truth.other_bones[1].name, "talus");
    EXPECT_EQ(c.truth.other_bones[1].label, k + 2);
    // Every label in the volume is one of these.
    for (const auto& [label, count] : LabelCounts(c.fractured_labels)) EXPECT_LE(label, k + 2);
  }
}

TEST(PhantomTest, TransformsAreRigidAndMoveTheSurfaceOntoTheAnatomy) {
  const PhantomCase* cp = Case(34, 6);
  ASSERT_NE(cp, nullptr);
  const PhantomCase& c = *cp;
  const Leg& leg = c.anatomy->fractured;
  const double h = leg.tibia.sdf.spacing_mm;
  for (size_t f = 0; f < c.truth.fragments.size(); ++f) {
    const io::TruthFragment& t = c.truth.fragments[f];
    const Eigen::Matrix3d& r = t.transform.rotation;
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-9);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-9);
    // T maps the fractured surface onto the zero level of the fragment's
    // field in the anatomy (vertices lie on lattice edges, where the
    // interpolated field is exact).
    const Fragment& frag = c.partition->fragments[c.partition_index[f]];
    const ScalarGrid field = FragmentFieldGrid(leg, frag);
    const Mesh reduced = Transformed(c.fragments[f].fractured, t.transform);
    double worst = 0.0;
    for (int v = 0; v < reduced.VertexCount(); ++v) {
      worst =
          std::max(worst, std::abs(static_cast<double>(field.Sample(reduced.vertices.row(v).transpose()))));
    }
    EXPECT_LT(worst, 1e-3 * h) << t.id;
    // Outer faces lie on the unbroken tibia's surface (area-weighted mean
    // distance of their centroids well under a voxel; creases excepted).
    const Mesh& mesh = c.fragments[f].reduced;
    const Eigen::VectorXd areas = FaceAreas(mesh);
    double weighted = 0.0, area = 0.0;
    for (int face = 0; face < mesh.TriangleCount(); ++face) {
      if (c.fragments[f].face_class[face] == kFracture) continue;
      const Eigen::Vector3d centroid =
          (mesh.vertices.row(mesh.triangles(face, 0)) + mesh.vertices.row(mesh.triangles(face, 1)) +
           mesh.vertices.row(mesh.triangles(face, 2)))
              .transpose() /
          3.0;
      weighted += areas(face) * std::abs(leg.tibia.sdf.Sample(centroid));
      area += areas(face);
    }
    EXPECT_LT(weighted / area, 0.1 * h) << t.id;
    // Displacement and angles follow their definitions.
    EXPECT_NEAR(t.displacement_mm, (t.centroid_mm - t.transform.Apply(t.centroid_mm)).norm(), 1e-9);
    EXPECT_NEAR(t.rotation_angle_deg, t.transform.AngleRad() * 180.0 / std::numbers::pi, 1e-9);
    EXPECT_LE(t.angular_dislocation_deg, t.rotation_angle_deg + 1e-4);
    EXPECT_LT((VolumeCentroid(c.fragments[f].fractured) - t.centroid_mm).norm(), 1e-6);
  }
}

TEST(PhantomTest, LabelsMatchTruthVolumesSoNothingInterpenetrates) {
  for (uint64_t seed : {33, 34}) {
    const PhantomCase* cp = Case(seed, 6);
    ASSERT_NE(cp, nullptr);
    const PhantomCase& c = *cp;
    const auto counts = LabelCounts(c.fractured_labels);
    const double voxel = c.fractured_labels.geometry.spacing_mm.prod();
    for (const io::TruthFragment& t : c.truth.fragments) {
      const double labelled = (counts.count(t.label) ? counts.at(t.label) : 0) * voxel;
      EXPECT_NEAR(labelled, t.volume_mm3, 0.03 * t.volume_mm3) << "seed " << seed << " " << t.id;
    }
    for (const io::TruthBone& b : c.truth.other_bones) {
      EXPECT_NEAR(counts.at(static_cast<uint16_t>(b.label)) * voxel, b.volume_mm3, 0.03 * b.volume_mm3)
          << b.name;
    }
  }
}

TEST(PhantomTest, EveryFragmentIsConnectedInTheLabels) {
  const PhantomCase* cp = Case(31, 8);
  ASSERT_NE(cp, nullptr);
  const PhantomCase& c = *cp;
  const LabelVolume& lv = c.fractured_labels;
  const Eigen::Vector3i n = lv.geometry.size;
  for (const io::TruthFragment& t : c.truth.fragments) {
    std::vector<uint8_t> seen(lv.voxels.size(), 0);
    int64_t total = 0, largest = 0;
    for (size_t v = 0; v < lv.voxels.size(); ++v) {
      if (lv.voxels[v] != t.label) continue;
      ++total;
      if (seen[v]) continue;
      int64_t size = 0;
      std::queue<int64_t> todo;
      todo.push(static_cast<int64_t>(v));
      seen[v] = 1;
      while (!todo.empty()) {
        const int64_t u = todo.front();
        todo.pop();
        ++size;
        const int64_t x = u % n.x(), y = (u / n.x()) % n.y(), z = u / (int64_t{n.x()} * n.y());
        const int64_t nb[6] = {x > 0 ? u - 1 : -1,
                               x + 1 < n.x() ? u + 1 : -1,
                               y > 0 ? u - n.x() : -1,
                               y + 1 < n.y() ? u + n.x() : -1,
                               z > 0 ? u - int64_t{n.x()} * n.y() : -1,
                               z + 1 < n.z() ? u + int64_t{n.x()} * n.y() : -1};
        for (const int64_t w : nb) {
          if (w >= 0 && !seen[w] && lv.voxels[w] == t.label) {
            seen[w] = 1;
            todo.push(w);
          }
        }
      }
      largest = std::max(largest, size);
    }
    ASSERT_GT(total, 0) << t.id;
    EXPECT_GE(largest, 0.98 * total) << t.id;
  }
}

TEST(PhantomTest, ClassAreasAddUpAndCoverTheIntactSurface) {
  const PhantomCase* cp = Case(34, 6);
  ASSERT_NE(cp, nullptr);
  const PhantomCase& c = *cp;
  double outer = 0.0, articular = 0.0;
  for (size_t f = 0; f < c.truth.fragments.size(); ++f) {
    const io::TruthFragment& t = c.truth.fragments[f];
    EXPECT_NEAR(t.area.total_mm2, t.area.periosteal_mm2 + t.area.fracture_mm2 + t.area.articular_mm2, 1e-6);
    EXPECT_NEAR(t.area.total_mm2, SurfaceArea(c.fragments[f].fractured), 1e-6 * t.area.total_mm2);
    EXPECT_GT(t.area.fracture_mm2, 50.0) << t.id;
    EXPECT_GT(t.area.periosteal_mm2 + t.area.articular_mm2, 0.0) << t.id;
    EXPECT_TRUE(IsClosed(c.fragments[f].fractured)) << t.id;
    EXPECT_GT(SignedVolume(c.fragments[f].fractured), 0.0);
    EXPECT_EQ(c.fragments[f].face_class.size(),
              static_cast<size_t>(c.fragments[f].fractured.TriangleCount()));
    outer += t.area.periosteal_mm2 + t.area.articular_mm2;
    articular += t.area.articular_mm2;
  }
  // The fragments' outer faces reassemble the unbroken tibia's surface.
  auto whole = BoneSurface(c.anatomy->fractured.tibia);
  ASSERT_TRUE(whole.ok());
  // Short of the whole by the chamfers flying edges cuts along fracture
  // edges (fragment_surface_test.cc), a share that grows with the spacing.
  const double h = c.anatomy->fractured.tibia.sdf.spacing_mm;
  EXPECT_LT(outer, 1.01 * SurfaceArea(*whole));
  EXPECT_GT(outer, (1.0 - 0.02 - 0.025 * h) * SurfaceArea(*whole));
  // A plafond plus a malleolar facet: several hundred to a few thousand mm².
  EXPECT_GT(articular, 400.0);
  EXPECT_LT(articular, 3000.0);
  EXPECT_NEAR(c.truth.fragments[0].area.articular_mm2, 0.0, 1.0);  // the base is above the joint
  double fracture = 0.0;
  for (const auto& t : c.truth.fragments) fracture += t.area.fracture_mm2;
  EXPECT_NEAR(c.truth.total_fracture_area_mm2, fracture, 1e-6 * fracture);
}

TEST(PhantomTest, MissingFragmentsAreTheSmallestAndAbsentFromTheCt) {
  const PhantomCase* cp = Case(38, 6, 2);
  ASSERT_NE(cp, nullptr);
  const PhantomCase& c = *cp;
  const auto counts = LabelCounts(c.fractured_labels);
  int missing = 0;
  double smallest_present = 1e30, largest_missing = 0.0;
  for (const io::TruthFragment& t : c.truth.fragments) {
    if (t.missing) {
      ++missing;
      EXPECT_EQ(t.label, 0);
      EXPECT_TRUE(t.transform.ToMatrix4().isIdentity(1e-12));
      EXPECT_FALSE(t.touching);
      largest_missing = std::max(largest_missing, t.volume_mm3);
    } else {
      EXPECT_GT(counts.count(static_cast<uint16_t>(t.label)), 0u) << t.id;
      if (t.id != "F1") smallest_present = std::min(smallest_present, t.volume_mm3);
    }
  }
  EXPECT_EQ(missing, 2);
  EXPECT_LE(largest_missing, smallest_present);
  // The labels K-1 and K (the two smallest) do not occur.
  EXPECT_EQ(counts.count(6), 0u);
  EXPECT_EQ(counts.count(5), 0u);
  // Missing fragments' area is not in the case total.
  double present_fracture = 0.0;
  for (const auto& t : c.truth.fragments) present_fracture += t.missing ? 0.0 : t.area.fracture_mm2;
  EXPECT_NEAR(c.truth.total_fracture_area_mm2, present_fracture, 1e-6 * present_fracture);
}

TEST(PhantomTest, SomeFragmentsTouchAndSomeAreDisplacedClearly) {
  int touching = 0, displaced = 0;
  for (uint64_t seed : {33, 34}) {
    const PhantomCase* cp = Case(seed, 6);
    ASSERT_NE(cp, nullptr);
    const PhantomCase& c = *cp;
    for (const auto& t : c.truth.fragments) {
      touching += t.touching ? 1 : 0;
      displaced += t.displacement_mm > 3.0 || t.rotation_angle_deg > 10.0 ? 1 : 0;
    }
  }
  EXPECT_GT(touching, 3);
  EXPECT_GT(displaced, 3);
}

TEST(PhantomTest, HounsfieldLevelsOfTheTissues) {
  const PhantomCase* cp = Case(31, 8);
  ASSERT_NE(cp, nullptr);
  const PhantomCase& c = *cp;
  const Volume& ct = c.fractured_ct;
  const LabelVolume& lv = c.fractured_labels;
  const Leg& leg = c.anatomy->fractured;
  const ImageGeometry& g = ct.geometry;
  double cortex = 0, cancellous = 0, muscle = 0, fat = 0, air = 0;
  int64_t n_cortex = 0, n_cancellous = 0, n_muscle = 0, n_fat = 0, n_air = 0;
  const int base_label = c.truth.fragments[0].label;
  for (int z = 2; z < g.size.z() - 2; ++z)
    for (int y = 0; y < g.size.y(); ++y)
      for (int x = 0; x < g.size.x(); ++x) {
        const Eigen::Vector3d q = g.IndexToWorld(Eigen::Vector3d(x, y, z));
        const double v = ct.at(x, y, z);
        const uint16_t l = lv.at(x, y, z);
        const double skin = LimbDepth(c.fractured_limb, q);
        if (skin < -4.0) {
          air += v;
          ++n_air;
          continue;
        }
        if (l == base_label) {
          // Diaphyseal cortex: the middle of a shell thicker than 2.5 mm.
          const double depth = -leg.tibia.sdf.Sample(q);
          const double thick = leg.tibia.appearance.CortexThicknessAt(leg.HeightOf(q));
          if (thick > 2.5 && depth > 0.8 && depth < thick - 0.8 && leg.HeightOf(q) < leg.cap_z_mm - 3.0) {
            cortex += v;
            ++n_cortex;
          }
        } else if (l >= 2 && l <= static_cast<uint16_t>(c.truth.fragments.size())) {
          // Distal fragments: well inside both the outer surface and the cell.
          const io::TruthFragment& t = c.truth.fragments[l - 1];
          const Eigen::Vector3d p = t.transform.Apply(q);
          const Fragment& frag = c.partition->fragments[c.partition_index[l - 1]];
          if (leg.tibia.sdf.Sample(p) < -3.0 && frag.cell.Sample(p) < -2.5) {
            cancellous += v;
            ++n_cancellous;
          }
        } else if (l == 0) {
          if (skin > 2.5 && skin < 5.5) {
            fat += v;
            ++n_fat;
          } else if (skin > 12.0) {
            // Muscle away from every bone (no label within 3 voxels).
            bool near_bone = false;
            for (int d = -3; d <= 3 && !near_bone; ++d) {
              const int xs[2] = {std::clamp(x + d, 0, g.size.x() - 1), x};
              const int ys[2] = {y, std::clamp(y + d, 0, g.size.y() - 1)};
              for (int s = 0; s < 2; ++s) near_bone = near_bone || lv.at(xs[s], ys[s], z) != 0;
              near_bone = near_bone || lv.at(x, y, std::clamp(z + d, 0, g.size.z() - 1)) != 0;
            }
            if (!near_bone) {
              muscle += v;
              ++n_muscle;
            }
          }
        }
      }
  ASSERT_GT(n_cortex, 100);
  ASSERT_GT(n_cancellous, 100);
  ASSERT_GT(n_muscle, 100);
  ASSERT_GT(n_fat, 100);
  ASSERT_GT(n_air, 100);
  EXPECT_GT(cortex / n_cortex, 1000.0);
  EXPECT_GT(cancellous / n_cancellous, 100.0);
  EXPECT_LT(cancellous / n_cancellous, 500.0);
  EXPECT_GT(muscle / n_muscle, -150.0);
  EXPECT_LT(muscle / n_muscle, 100.0);
  EXPECT_LT(fat / n_fat, -40.0);
  EXPECT_GT(fat / n_fat, -150.0);
  EXPECT_LT(air / n_air, -900.0);
}

TEST(PhantomTest, TwoSeriesHaveTheirOwnGeometryAndTheMirrorMap) {
  const PhantomCase* cp = Case(33, 6);
  ASSERT_NE(cp, nullptr);
  const PhantomCase& c = *cp;
  const io::TruthSeries& f = c.truth.fractured;
  const io::TruthSeries& i = c.truth.intact;
  EXPECT_EQ(f.laterality, "R");
  EXPECT_EQ(i.laterality, "L");
  EXPECT_NE(f.spacing_mm, i.spacing_mm);
  EXPECT_NE(f.origin_mm, i.origin_mm);
  EXPECT_EQ(f.dimensions[2], c.fractured_ct.geometry.size.z());
  EXPECT_TRUE(c.fractured_ct.geometry.SameGrid(c.fractured_labels.geometry));
  // Intact slices are oblique but still a proper stack (normal = row x column).
  const Eigen::Matrix3d& d = i.direction;
  EXPECT_LT((d.col(2) - d.col(0).cross(d.col(1))).norm(), 1e-12);
  EXPECT_GT(std::abs(d(2, 1)), 0.01);
  // intact_to_fractured is a mirror (det -1) that maps the intact plafond onto
  // the fractured one (the parametric legs are mirror images up to the
  // asymmetry warp, which leaves the landmarks alone).
  const Eigen::Matrix4d& m = c.truth.intact_to_fractured;
  EXPECT_NEAR((m.topLeftCorner<3, 3>().determinant()), -1.0, 1e-9);
  const Eigen::Vector3d left_in_scanner = c.intact_pose.Apply(c.anatomy->intact.plafond_mm);
  const Eigen::Vector3d mapped = m.topLeftCorner<3, 3>() * left_in_scanner + m.topRightCorner<3, 1>();
  EXPECT_LT((mapped - c.anatomy->fractured.plafond_mm).norm(), 1e-6);
}

TEST(PhantomTest, ASliceCountKeepsTheScannedLengthOfTheLeg) {
  PhantomOptions o = TinyOptions(33, 4);
  o.fractured_slices = 160;  // TinyOptions: 100 slices of 1.3 mm
  auto c = GeneratePhantom(o);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->truth.fractured.dimensions[2], 160);
  EXPECT_EQ(c->fractured_ct.geometry.size.z(), 160);
  EXPECT_NEAR(c->truth.fractured.spacing_mm.z(), 100 * 1.3 / 160, 1e-9);
  EXPECT_TRUE(c->fractured_ct.geometry.SameGrid(c->fractured_labels.geometry));
  // The same bone, sampled more finely: the base's volume agrees with the
  // 100-slice case's within a few per cent.
  const PhantomCase* plain = Case(33, 4);
  ASSERT_NE(plain, nullptr);
  EXPECT_NEAR(c->truth.fragments[0].volume_mm3, plain->truth.fragments[0].volume_mm3,
              0.05 * plain->truth.fragments[0].volume_mm3);
  o.fractured_slices = 8;
  EXPECT_EQ(GeneratePhantom(o).error().code, ErrorCode::kInvalidArgument);
}

TEST(PhantomTest, AnIntactVoxelScaleSamplesTheSameFieldOfViewMoreFinely) {
  PhantomOptions o = TinyOptions(33, 4);
  o.intact_voxel_scale = 0.5;  // TinyOptions: 110 x 110 x 65 at 1.1 x 1.1 x 1.6 mm
  auto c = GeneratePhantom(o);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  const io::TruthSeries& i = c->truth.intact;
  EXPECT_EQ(i.dimensions, (std::array<int, 3>{220, 220, 130}));
  EXPECT_NEAR(i.spacing_mm.x(), 0.55, 1e-9);
  EXPECT_NEAR(i.spacing_mm.z(), 0.8, 1e-9);
  EXPECT_EQ(c->truth.fractured.dimensions, Case(33, 4)->truth.fractured.dimensions);  // untouched
  o.intact_voxel_scale = 0.2;
  EXPECT_EQ(GeneratePhantom(o).error().code, ErrorCode::kInvalidArgument);
}

TEST(PhantomTest, HonoursCancellation) {
  CancelToken token;
  token.Cancel();
  const Progress cancelled([](double, std::string_view) {}, token);
  auto result = GeneratePhantom(TinyOptions(41, 3), cancelled);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.error().code, ErrorCode::kCancelled);
}

TEST(PhantomTest, RejectsBadOptions) {
  PhantomOptions o = TinyOptions(1);
  o.fragments = 2;
  EXPECT_EQ(GeneratePhantom(o).error().code, ErrorCode::kInvalidArgument);
  o.fragments = kMaxPhantomFragments + 1;
  EXPECT_EQ(GeneratePhantom(o).error().code, ErrorCode::kInvalidArgument);
  o = TinyOptions(1);
  o.missing = 4;  // K - 1
  EXPECT_EQ(GeneratePhantom(o).error().code, ErrorCode::kInvalidArgument);
  o = TinyOptions(1);
  o.asymmetry_mm = 9.0;
  EXPECT_EQ(GeneratePhantom(o).error().code, ErrorCode::kInvalidArgument);
  o = TinyOptions(1);
  o.anatomy_dir = "/nonexistent/anatomy";
  EXPECT_EQ(GeneratePhantom(o).error().code, ErrorCode::kNotFound);
}

}  // namespace
}  // namespace fracrecon::phantom
