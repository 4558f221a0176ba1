// One-to-one matching of predicted fragments to true ones: by voxel overlap
// of two label volumes on the same grid, or by centroid distance with a gate.
// Both maximise a total weight with MaxWeightAssignment; see
// docs/decisions/0003-evaluator-matching.md.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "engine/core/result.h"
#include "engine/core/volume.h"

namespace fracrecon::evaluate {

using CountMatrix = Eigen::Matrix<int64_t, Eigen::Dynamic, Eigen::Dynamic>;

struct LabelOverlap {
  // T by P: voxels labelled truth_labels[t] in the truth volume and
  // predicted_labels[p] in the predicted volume.
  CountMatrix counts;
  std::vector<int64_t> truth_voxels;      // T: all voxels of each true label
  std::vector<int64_t> predicted_voxels;  // P: all voxels of each predicted label
};

// Counts the overlap of the listed labels (distinct, 1..65535 each; other
// values are ignored) voxel by voxel. Both volumes must hold the same number
// of voxels; whether their geometry agrees is the caller's check.
// Parallel over slices (TBB), exact integer counts.
Result<LabelOverlap> CountLabelOverlap(const LabelVolume& truth, const std::vector<int>& truth_labels,
                                       const LabelVolume& predicted,
                                       const std::vector<int>& predicted_labels);

// The overlap of every non-zero label of both volumes, looked up by label
// value: what a benchmark or test needs to score a segmentation by Dice.
struct LabelPairCounts {
  std::vector<int> truth_labels;      // ascending, non-zero
  std::vector<int> predicted_labels;  // ascending, non-zero
  LabelOverlap overlap;               // in those orders

  int64_t TruthVoxels(int truth_label) const;          // 0 for an absent label
  int64_t PredictedVoxels(int predicted_label) const;  // 0 for an absent label
  int64_t Both(int truth_label, int predicted_label) const;
  double Dice(int truth_label, int predicted_label) const;  // 0 when either is absent
  // The predicted label with the highest Dice against `truth_label` and that
  // Dice; {0, 0} when nothing overlaps.
  std::pair<int, double> BestMatch(int truth_label) const;
};
// Both volumes must hold the same number of voxels.
Result<LabelPairCounts> CountLabelPairs(const LabelVolume& truth, const LabelVolume& predicted);

// Per true label index: the matched predicted index or -1. A pair is eligible
// when its overlap is at least min_overlap_share (0..1] of the true voxels;
// the assignment maximises the total overlapping voxel count.
std::vector<int> MatchByOverlap(const LabelOverlap& overlap, double min_overlap_share);

// Per true centroid: the matched predicted index or -1. A pair is eligible
// when the centroids are closer than gate_mm; the assignment maximises
// sum(gate_mm - distance) over the matched pairs: every eligible match adds
// weight, and a close pair adds more than a far one.
std::vector<int> MatchByCentroid(const std::vector<Eigen::Vector3d>& truth_centroids_mm,
                                 const std::vector<Eigen::Vector3d>& predicted_centroids_mm, double gate_mm);

}  // namespace fracrecon::evaluate
