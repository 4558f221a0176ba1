#include "engine/evaluate/fragment_matching.h"

#include <gtest/gtest.h>

namespace fracrecon::evaluate {
namespace {

LabelVolume Grid(int nx, int ny, int nz) {
  ImageGeometry g;
  g.size = Eigen::Vector3i(nx, ny, nz);
  return LabelVolume(g, 0);
}

void Fill(LabelVolume& v, Eigen::Vector3i lo, Eigen::Vector3i hi, uint16_t label) {
  for (int k = lo.z(); k < hi.z(); ++k) {
    for (int j = lo.y(); j < hi.y(); ++j) {
      for (int i = lo.x(); i < hi.x(); ++i) v.at(i, j, k) = label;
    }
  }
}

TEST(CountLabelOverlap, CountsEveryPairAndTotals) {
  LabelVolume truth = Grid(10, 4, 3);
  LabelVolume pred = Grid(10, 4, 3);
  Fill(truth, {0, 0, 0}, {5, 4, 3}, 1);   // 60 voxels
  Fill(truth, {5, 0, 0}, {10, 4, 3}, 2);  // 60 voxels
  Fill(pred, {0, 0, 0}, {6, 4, 3}, 7);    // 72: 60 of truth 1, 12 of truth 2
  Fill(pred, {6, 0, 0}, {9, 4, 3}, 9);    // 36: all truth 2
  pred.at(9, 0, 0) = 4;                   // a label nobody listed
  auto o = CountLabelOverlap(truth, {1, 2}, pred, {9, 7});
  ASSERT_TRUE(o.ok()) << o.error().ToString();
  EXPECT_EQ(o->counts(0, 0), 0);
  EXPECT_EQ(o->counts(0, 1), 60);
  EXPECT_EQ(o->counts(1, 0), 36);
  EXPECT_EQ(o->counts(1, 1), 12);
  EXPECT_EQ(o->truth_voxels, (std::vector<int64_t>{60, 60}));
  EXPECT_EQ(o->predicted_voxels, (std::vector<int64_t>{36, 72}));
}

TEST(CountLabelPairs, FindsEveryLabelAndScoresDiceByLabelValue) {
  LabelVolume truth = Grid(10, 4, 3);
  LabelVolume pred = Grid(10, 4, 3);
  Fill(truth, {0, 0, 0}, {5, 4, 3}, 1);   // 60 voxels
  Fill(truth, {5, 0, 0}, {10, 4, 3}, 2);  // 60 voxels
  Fill(pred, {0, 0, 0}, {6, 4, 3}, 7);    // 72: 60 of truth 1, 12 of truth 2
  Fill(pred, {6, 0, 0}, {10, 4, 3}, 9);   // 48: all truth 2
  auto c = CountLabelPairs(truth, pred);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->truth_labels, (std::vector<int>{1, 2}));
  EXPECT_EQ(c->predicted_labels, (std::vector<int>{7, 9}));
  EXPECT_EQ(c->TruthVoxels(2), 60);
  EXPECT_EQ(c->PredictedVoxels(7), 72);
  EXPECT_EQ(c->Both(2, 7), 12);
  EXPECT_EQ(c->Both(1, 9), 0);
  EXPECT_EQ(c->TruthVoxels(5), 0);  // absent label
  EXPECT_DOUBLE_EQ(c->Dice(1, 7), 2.0 * 60 / (60 + 72));
  EXPECT_EQ(c->BestMatch(2), (std::pair<int, double>{9, 2.0 * 48 / (60 + 48)}));
  EXPECT_EQ(c->BestMatch(5), (std::pair<int, double>{0, 0.0}));
}

TEST(CountLabelOverlap, RejectsMismatchedInputs) {
  EXPECT_EQ(CountLabelOverlap(Grid(2, 2, 2), {1}, Grid(2, 2, 3), {1}).error().code, ErrorCode::kInconsistent);
  EXPECT_EQ(CountLabelOverlap(Grid(2, 2, 2), {1, 1}, Grid(2, 2, 2), {1}).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountLabelOverlap(Grid(2, 2, 2), {1}, Grid(2, 2, 2), {0}).error().code,
            ErrorCode::kInvalidArgument);
}

TEST(MatchByOverlap, MaximisesOverlapOneToOne) {
  // Predicted 0 overlaps both true fragments; greedy would give it to true 0
  // (overlap 50) and leave true 1 unmatched; the optimum pairs 0-1 and 1-0.
  LabelOverlap o;
  o.counts.resize(2, 2);
  o.counts << 50, 45, 40, 0;
  o.truth_voxels = {100, 60};
  o.predicted_voxels = {95, 50};
  EXPECT_EQ(MatchByOverlap(o, 0.1), (std::vector<int>{1, 0}));
}

TEST(MatchByOverlap, GateOnTheTrueFragmentsShare) {
  LabelOverlap o;
  o.counts.resize(2, 1);
  o.counts << 9, 30;
  o.truth_voxels = {100, 40};
  o.predicted_voxels = {39};
  // 9 % of true 0 is below a 10 % gate; true 1 is covered 75 %.
  EXPECT_EQ(MatchByOverlap(o, 0.1), (std::vector<int>{-1, 0}));
  o.counts(1, 0) = 0;
  EXPECT_EQ(MatchByOverlap(o, 0.1), (std::vector<int>{-1, -1}));
  EXPECT_EQ(MatchByOverlap(o, 0.05), (std::vector<int>{0, -1}));
}

TEST(MatchByCentroid, NearestWithinTheGate) {
  const std::vector<Eigen::Vector3d> truth{{0, 0, 0}, {20, 0, 0}, {100, 0, 0}};
  const std::vector<Eigen::Vector3d> pred{{21, 1, 0}, {1, 0, 0}, {50, 0, 0}};
  EXPECT_EQ(MatchByCentroid(truth, pred, 10.0), (std::vector<int>{1, 0, -1}));
  EXPECT_EQ(MatchByCentroid(truth, pred, 0.5), (std::vector<int>{-1, -1, -1}));
}

}  // namespace
}  // namespace fracrecon::evaluate
