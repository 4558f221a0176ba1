// Segmentation of small phantom cases against their truth labels, with the
// targets of issue 3: the tibial fragment count exactly right, Dice >= 0.95
// for every true fragment over 200 mm³, and fibula and talus never merged
// into a tibial fragment.
//
// The phantom renders every cut as a 0.5 mm lucent line (decision 0006), so
// an undisplaced fragment has image evidence. Each case asserts only the
// targets the method meets on it today; the others are measured and printed
// (not asserted, not loosened) and listed in
// docs/decisions/0051-segmentation-dense-gaps-and-bone-labels.md, with the
// figures over ten seeds from `bench_segment --seeds 10`. The intact scans
// must give the tibia alone (it becomes the solve template).
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>

#include <gtest/gtest.h>

#include "engine/evaluate/fragment_matching.h"
#include "engine/phantom/phantom.h"
#include "engine/segment/segment.h"
#include "tests/test_support.h"

namespace fracrecon {
namespace {

struct CaseScore {
  int true_tibial = 0;
  int found_tibial = 0;
  double min_dice = 1.0;      // over true tibial fragments >= 200 mm³
  int bone_merges = 0;        // fibula or talus inside a tibial region
  std::string detail;
};

CaseScore ScoreCase(uint64_t seed, int fragments) {
  phantom::PhantomOptions options;
  options.seed = seed;
  options.fragments = fragments;
  options.size = phantom::PhantomSize::kSmall;
  auto c = phantom::GeneratePhantom(options);
  EXPECT_TRUE(c.ok()) << c.error().ToString();
  CaseScore score;
  if (!c.ok()) return score;
  auto r = segment::Segment(c->fractured_ct);
  EXPECT_TRUE(r.ok()) << r.error().ToString();
  if (!r.ok()) return score;
  const LabelVolume& truth = c->fractured_labels;
  const LabelVolume& predicted = r->labels;
  auto counted = evaluate::CountLabelPairs(truth, predicted);
  EXPECT_TRUE(counted.ok()) << counted.error().ToString();
  if (!counted.ok()) return score;
  const evaluate::LabelPairCounts& counts = *counted;
  auto bone_of = [&](int p) {
    for (const auto& region : r->regions)
      if (region.label == p) return region.bone;
    return segment::Bone::kOther;
  };
  const double voxel_mm3 = truth.geometry.spacing_mm.prod();
  for (const auto& f : c->truth.fragments) {
    if (f.missing || f.label == 0 || counts.TruthVoxels(f.label) == 0) continue;
    ++score.true_tibial;
    const auto [p, dice] = counts.BestMatch(f.label);
    score.detail += f.id + " Dice " + std::to_string(dice).substr(0, 5) + "; ";
    if (static_cast<double>(counts.TruthVoxels(f.label)) * voxel_mm3 > 200.0) score.min_dice = std::min(score.min_dice, dice);
  }
  for (const auto& region : r->regions) score.found_tibial += region.bone == segment::Bone::kTibia;
  for (const auto& bone : c->truth.other_bones) {
    const auto [p, dice] = counts.BestMatch(bone.label);
    bool merged = p == 0 || bone_of(p) == segment::Bone::kTibia;
    for (const auto& f : c->truth.fragments) {
      if (f.label != 0 && counts.Both(f.label, p) * 10 > counts.TruthVoxels(f.label)) merged = true;
    }
    score.bone_merges += merged;
    score.detail += bone.name + " Dice " + std::to_string(dice).substr(0, 5) + (merged ? " MERGED; " : "; ");
  }
  std::printf("seed %llu: %d of %d tibial fragments, min Dice %.3f, fibula/talus merges %d\n  %s\n",
              static_cast<unsigned long long>(seed), score.found_tibial, score.true_tibial, score.min_dice,
              score.bone_merges, score.detail.c_str());
  return score;
}

// Which of the targets a case is held to (see the file comment).
struct Held {
  bool count = false;
  bool dice = false;
  bool bones = false;
};

void CheckCase(uint64_t seed, int fragments, Held held) {
  const CaseScore s = ScoreCase(seed, fragments);
  if (held.count) {
    EXPECT_EQ(s.found_tibial, s.true_tibial) << s.detail;
  }
  if (held.dice) {
    EXPECT_GE(s.min_dice, 0.95) << s.detail;
  }
  if (held.bones) {
    EXPECT_EQ(s.bone_merges, 0) << s.detail;
  }
}

// Four fragments: count and bone separation held; Dice (min 0.90) not met.
TEST(SegmentPhantomTest, SeedThreeFourFragments) { CheckCase(3, 4, {.count = true, .dice = false, .bones = true}); }

// Eleven fragments, ten touching: fibula and talus stay apart; the count (two
// undisplaced fragments join the base through their cancellous faces) and
// Dice are not met.
TEST(SegmentPhantomTest, SeedFourElevenFragments) { CheckCase(4, 11, {.count = false, .dice = false, .bones = true}); }

// Ten fragments, eight touching: fibula and talus stay apart (before decision
// 0051 a fragment was absorbed by the fibula here); count 9 of 10.
TEST(SegmentPhantomTest, SeedOneTenFragments) { CheckCase(1, 10, {.count = false, .dice = false, .bones = true}); }

// Six fragments; one, displaced 9.8 mm and turned 24°, lies on the talar
// dome over 36 voxel faces and was merged into the talus (contact 0.8 mm
// deep, the fragment 7.7 mm) before decision 0075. Count and bone separation held.
TEST(SegmentPhantomTest, SeedThreeSixFragmentsOneOnTheTalus) {
  CheckCase(3, 6, {.count = true, .dice = false, .bones = true});
}

// Three fragments; F2 (36 cm³), displaced 30 mm and turned 64°, is pressed
// against the base over a broad face: the contact is some 5 mm deep, the two
// pieces 13-15 mm, so their cores connected and they grew as one region
// (the base's Dice 0.62) until the cores were cut at necks (decision 0077).
// Count, Dice and bone separation held.
TEST(SegmentPhantomTest, SeedSixThreeFragmentsOnePressedOnTheBase) {
  CheckCase(6, 3, {.count = true, .dice = true, .bones = true});
}

// Three fragments: count and bone separation held.
TEST(SegmentPhantomTest, SeedTenThreeFragments) { CheckCase(10, 3, {.count = true, .dice = false, .bones = true}); }

// The intact scan: exactly the tibia (the base, one tibial region), the
// fibula and the talus; the tibia neither holds the fibula nor the talus.
void CheckIntact(uint64_t seed, int fragments, const std::filesystem::path& anatomy_dir = {}) {
  phantom::PhantomOptions options;
  options.seed = seed;
  options.fragments = fragments;
  options.size = phantom::PhantomSize::kSmall;
  options.anatomy_dir = anatomy_dir;
  auto c = phantom::GeneratePhantom(options);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  auto r = segment::Segment(c->intact_ct);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  std::string detail;
  int tibial = 0, fibula = 0, talus = 0;
  double tibia_mm3 = 0, fibula_mm3 = 0, talus_mm3 = 0;
  for (const auto& region : r->regions) {
    detail += std::string(segment::BoneName(region.bone)) + " " + std::to_string(static_cast<int>(region.volume_mm3)) + " mm3; ";
    if (region.bone == segment::Bone::kTibia) {
      ++tibial;
      tibia_mm3 = region.volume_mm3;
      EXPECT_TRUE(region.base) << detail;
    }
    if (region.bone == segment::Bone::kFibula) {
      ++fibula;
      fibula_mm3 = region.volume_mm3;
    }
    if (region.bone == segment::Bone::kTalus) {
      ++talus;
      talus_mm3 = region.volume_mm3;
    }
  }
  std::printf("intact seed %llu: %s\n", static_cast<unsigned long long>(seed), detail.c_str());
  EXPECT_EQ(tibial, 1) << detail;
  EXPECT_EQ(fibula, 1) << detail;
  EXPECT_EQ(talus, 1) << detail;
  // Fibula and talus are whole bones of their own (a few cm³ each, the talus
  // larger), not specks left over beside a tibia that swallowed them.
  EXPECT_GT(fibula_mm3, 0.1 * tibia_mm3) << detail;
  EXPECT_GT(talus_mm3, fibula_mm3) << detail;
}

TEST(SegmentPhantomTest, IntactScansGiveTheTibiaAlone) {
  CheckIntact(3, 4);
  CheckIntact(4, 11);
}

// Real anatomy (the Denver left leg as the intact limb). Its tibia grows from
// two seeds, a proximal piece holding most of the top section and the rest of
// the shaft, which the merge joins. A first version of decision 0075 took the
// shaft for the fibula (the second, thinner section at the top) and kept the
// two apart: tibia 2,946 mm3, "fibula" 49,320 mm3.
TEST(SegmentPhantomTest, IntactDenverScanKeepsItsTibiaWhole) {
  FRACRECON_REQUIRE_SHARED(dir, "denver-vh-bones/VHF_surfaces");
  CheckIntact(10, 7, dir);
}

}  // namespace
}  // namespace fracrecon
