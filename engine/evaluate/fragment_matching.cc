#include "engine/evaluate/fragment_matching.h"

#include <algorithm>
#include <set>
#include <string>

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include "engine/evaluate/assignment.h"

namespace fracrecon::evaluate {

namespace {

// Label value -> row/column index, or -1. `what` names the list in errors.
Result<std::vector<int>> LookupTable(const std::vector<int>& labels, const char* what) {
  std::vector<int> lut(65536, -1);
  for (size_t i = 0; i < labels.size(); ++i) {
    const int label = labels[i];
    if (label < 1 || label > 65535) {
      return MakeError(ErrorCode::kInvalidArgument,
                       std::string(what) + " label " + std::to_string(label) + " is not in 1..65535");
    }
    if (lut[label] != -1) {
      return MakeError(ErrorCode::kInvalidArgument,
                       std::string(what) + " label " + std::to_string(label) + " is listed twice");
    }
    lut[label] = static_cast<int>(i);
  }
  return lut;
}

}  // namespace

Result<LabelOverlap> CountLabelOverlap(const LabelVolume& truth, const std::vector<int>& truth_labels,
                                       const LabelVolume& predicted,
                                       const std::vector<int>& predicted_labels) {
  if (truth.voxels.size() != predicted.voxels.size()) {
    return MakeError(ErrorCode::kInconsistent,
                     "label volumes differ in size: " + std::to_string(truth.voxels.size()) + " and " +
                         std::to_string(predicted.voxels.size()) + " voxels");
  }
  FRACRECON_ASSIGN_OR_RETURN(const std::vector<int> truth_lut, LookupTable(truth_labels, "true"));
  FRACRECON_ASSIGN_OR_RETURN(const std::vector<int> predicted_lut,
                             LookupTable(predicted_labels, "predicted"));
  const int t_count = static_cast<int>(truth_labels.size());
  const int p_count = static_cast<int>(predicted_labels.size());
  // Row t_count / column p_count collect voxels of unlisted labels.
  const CountMatrix zero = CountMatrix::Zero(t_count + 1, p_count + 1);
  constexpr size_t kChunk = size_t{1} << 20;
  const size_t n = truth.voxels.size();
  const CountMatrix full = tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, (n + kChunk - 1) / kChunk), zero,
      [&](const tbb::blocked_range<size_t>& chunks, CountMatrix acc) {
        for (size_t c = chunks.begin(); c != chunks.end(); ++c) {
          const size_t end = std::min(n, (c + 1) * kChunk);
          for (size_t i = c * kChunk; i < end; ++i) {
            const int t = truth_lut[truth.voxels[i]];
            const int p = predicted_lut[predicted.voxels[i]];
            if (t >= 0 || p >= 0) ++acc(t >= 0 ? t : t_count, p >= 0 ? p : p_count);
          }
        }
        return acc;
      },
      [](const CountMatrix& a, const CountMatrix& b) -> CountMatrix { return a + b; });

  LabelOverlap out;
  out.counts = full.topLeftCorner(t_count, p_count);
  out.truth_voxels.resize(t_count);
  out.predicted_voxels.resize(p_count);
  for (int t = 0; t < t_count; ++t) out.truth_voxels[t] = full.row(t).sum();
  for (int p = 0; p < p_count; ++p) out.predicted_voxels[p] = full.col(p).sum();
  return out;
}

namespace {

std::vector<int> DistinctNonZero(const LabelVolume& labels) {
  std::vector<uint8_t> seen(65536, 0);
  for (const uint16_t v : labels.voxels) seen[v] = 1;
  std::vector<int> out;
  for (int v = 1; v < 65536; ++v) {
    if (seen[static_cast<size_t>(v)] != 0) out.push_back(v);
  }
  return out;
}

int IndexOf(const std::vector<int>& sorted, int label) {
  const auto it = std::lower_bound(sorted.begin(), sorted.end(), label);
  return it != sorted.end() && *it == label ? static_cast<int>(it - sorted.begin()) : -1;
}

}  // namespace

Result<LabelPairCounts> CountLabelPairs(const LabelVolume& truth, const LabelVolume& predicted) {
  LabelPairCounts out;
  out.truth_labels = DistinctNonZero(truth);
  out.predicted_labels = DistinctNonZero(predicted);
  FRACRECON_ASSIGN_OR_RETURN(out.overlap,
                             CountLabelOverlap(truth, out.truth_labels, predicted, out.predicted_labels));
  return out;
}

int64_t LabelPairCounts::TruthVoxels(int truth_label) const {
  const int t = IndexOf(truth_labels, truth_label);
  return t < 0 ? 0 : overlap.truth_voxels[static_cast<size_t>(t)];
}

int64_t LabelPairCounts::PredictedVoxels(int predicted_label) const {
  const int p = IndexOf(predicted_labels, predicted_label);
  return p < 0 ? 0 : overlap.predicted_voxels[static_cast<size_t>(p)];
}

int64_t LabelPairCounts::Both(int truth_label, int predicted_label) const {
  const int t = IndexOf(truth_labels, truth_label), p = IndexOf(predicted_labels, predicted_label);
  return t < 0 || p < 0 ? 0 : overlap.counts(t, p);
}

double LabelPairCounts::Dice(int truth_label, int predicted_label) const {
  const int t = IndexOf(truth_labels, truth_label), p = IndexOf(predicted_labels, predicted_label);
  if (t < 0 || p < 0) return 0.0;
  const int64_t sum = overlap.truth_voxels[static_cast<size_t>(t)] + overlap.predicted_voxels[static_cast<size_t>(p)];
  return sum == 0 ? 0.0 : 2.0 * static_cast<double>(overlap.counts(t, p)) / static_cast<double>(sum);
}

std::pair<int, double> LabelPairCounts::BestMatch(int truth_label) const {
  std::pair<int, double> best{0, 0.0};
  for (const int p : predicted_labels) {
    const double d = Dice(truth_label, p);
    if (d > best.second) best = {p, d};
  }
  return best;
}

std::vector<int> MatchByOverlap(const LabelOverlap& overlap, double min_overlap_share) {
  const auto rows = overlap.counts.rows();
  const auto cols = overlap.counts.cols();
  Eigen::MatrixXd weight = Eigen::MatrixXd::Zero(rows, cols);
  for (Eigen::Index t = 0; t < rows; ++t) {
    const double truth_voxels = static_cast<double>(overlap.truth_voxels[t]);
    if (truth_voxels <= 0) continue;  // a true fragment absent from its own label volume
    for (Eigen::Index p = 0; p < cols; ++p) {
      const double o = static_cast<double>(overlap.counts(t, p));
      if (o > 0 && o >= min_overlap_share * truth_voxels) weight(t, p) = o;
    }
  }
  return MaxWeightAssignment(weight);
}

std::vector<int> MatchByCentroid(const std::vector<Eigen::Vector3d>& truth_centroids_mm,
                                 const std::vector<Eigen::Vector3d>& predicted_centroids_mm, double gate_mm) {
  const auto rows = static_cast<Eigen::Index>(truth_centroids_mm.size());
  const auto cols = static_cast<Eigen::Index>(predicted_centroids_mm.size());
  Eigen::MatrixXd weight = Eigen::MatrixXd::Zero(rows, cols);
  for (Eigen::Index t = 0; t < rows; ++t) {
    for (Eigen::Index p = 0; p < cols; ++p) {
      const double d = (truth_centroids_mm[t] - predicted_centroids_mm[p]).norm();
      if (d < gate_mm) weight(t, p) = gate_mm - d;
    }
  }
  return MaxWeightAssignment(weight);
}

}  // namespace fracrecon::evaluate
