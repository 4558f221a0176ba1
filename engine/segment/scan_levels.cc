#include "engine/segment/scan_levels.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

namespace fracrecon::segment {
namespace {

constexpr double kLowHu = -1100.0;
constexpr double kHighHu = 3100.0;
constexpr double kBinHu = 5.0;
// Where the soft-tissue peak is looked for (and a mask's fill recognised).
constexpr double kSoftWindowLowHu = -250.0;
constexpr double kSoftWindowHighHu = 250.0;

int BinOf(double hu) {
  return static_cast<int>(std::clamp((hu - kLowHu) / kBinHu, 0.0, (kHighHu - kLowHu) / kBinHu - 1));
}
double HuOf(int bin) { return kLowHu + (bin + 0.5) * kBinHu; }

// Counted in parallel (TBB) as integers, so the sum is exact and the same
// whatever the split.
std::vector<double> Histogram(const FloatVolume& v) {
  const size_t bins = static_cast<size_t>((kHighHu - kLowHu) / kBinHu);
  tbb::combinable<std::vector<int64_t>> partial([bins] { return std::vector<int64_t>(bins, 0); });
  tbb::parallel_for(tbb::blocked_range<size_t>(0, v.voxels.size(), size_t{1} << 16),
                    [&](const tbb::blocked_range<size_t>& r) {
                      std::vector<int64_t>& counts = partial.local();
                      for (size_t i = r.begin(); i < r.end(); ++i) ++counts[static_cast<size_t>(BinOf(v.voxels[i]))];
                    });
  std::vector<int64_t> counts(bins, 0);
  partial.combine_each([&](const std::vector<int64_t>& c) {
    for (size_t b = 0; b < bins; ++b) counts[b] += c[b];
  });
  return std::vector<double>(counts.begin(), counts.end());
}

std::vector<double> BoxSmooth(const std::vector<double>& h, int half) {
  std::vector<double> out(h.size(), 0.0);
  for (int i = 0; i < static_cast<int>(h.size()); ++i) {
    double s = 0;
    int n = 0;
    for (int j = std::max(0, i - half); j <= std::min(static_cast<int>(h.size()) - 1, i + half); ++j, ++n) s += h[static_cast<size_t>(j)];
    out[static_cast<size_t>(i)] = s / n;
  }
  return out;
}

// Otsu threshold over bins [first, end).
int OtsuBin(const std::vector<double>& h, int first) {
  double total = 0, sum = 0;
  for (int i = first; i < static_cast<int>(h.size()); ++i) {
    total += h[static_cast<size_t>(i)];
    sum += i * h[static_cast<size_t>(i)];
  }
  double w0 = 0, sum0 = 0, best = -1;
  int best_bin = first;
  for (int t = first; t < static_cast<int>(h.size()) - 1; ++t) {
    w0 += h[static_cast<size_t>(t)];
    sum0 += t * h[static_cast<size_t>(t)];
    const double w1 = total - w0;
    if (w0 <= 0 || w1 <= 0) continue;
    const double m0 = sum0 / w0, m1 = (sum - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      best_bin = t;
    }
  }
  return best_bin;
}

}  // namespace

Result<ScanLevels> EstimateScanLevels(const FloatVolume& smoothed, const ScanLevelOptions& options) {
  if (smoothed.voxels.empty()) return MakeError(ErrorCode::kInvalidArgument, "empty volume");
  const std::vector<double> h = BoxSmooth(Histogram(smoothed), 2);
  // Soft tissue: the highest peak within [-250, 250] HU. Bone-masked data
  // (background exactly 0) puts its background here, which serves the same role.
  const int lo = BinOf(kSoftWindowLowHu), hi = BinOf(kSoftWindowHighHu);
  int peak = lo;
  for (int b = lo; b <= hi; ++b) {
    if (h[static_cast<size_t>(b)] > h[static_cast<size_t>(peak)]) peak = b;
  }
  if (h[static_cast<size_t>(peak)] <= 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "no soft-tissue peak between -250 and 250 HU: is this a CT in Hounsfield units?");
  }
  // Half width at half maximum; the narrower side is the one least mixed with
  // neighbouring tissues (fat below, bone above).
  const double half = h[static_cast<size_t>(peak)] / 2;
  int left = peak, right = peak;
  while (left > 0 && h[static_cast<size_t>(left)] > half) --left;
  while (right + 1 < static_cast<int>(h.size()) && h[static_cast<size_t>(right)] > half) ++right;
  const double hwhm = std::max(1.0, std::min(peak - left, right - peak) * kBinHu);

  ScanLevels levels;
  levels.soft_tissue_hu = HuOf(peak);
  levels.soft_tissue_sigma_hu = hwhm / 1.1774;
  levels.bone_threshold_hu = levels.soft_tissue_hu +
      std::max(options.bone_sigmas * levels.soft_tissue_sigma_hu, options.min_bone_contrast_hu);
  const int bone_bin = BinOf(levels.bone_threshold_hu);
  double above = 0;
  for (size_t b = static_cast<size_t>(bone_bin); b < h.size(); ++b) above += h[b];
  if (above <= 0) {
    std::ostringstream msg;
    msg << "no voxel above the bone threshold " << levels.bone_threshold_hu << " HU";
    return MakeError(ErrorCode::kInvalidArgument, msg.str());
  }
  const double otsu = HuOf(OtsuBin(h, bone_bin));
  levels.cortical_threshold_hu = std::clamp(otsu, levels.soft_tissue_hu + options.min_cortical_contrast_hu,
                                            levels.soft_tissue_hu + options.max_cortical_contrast_hu);
  // Dense cortex: the percentile over [cortical threshold, soft + max bone
  // contrast]. No voxel there (a scan without cortex): the threshold itself,
  // which leaves the boundary at the plain half maximum for any dense peak.
  const int cortical_bin = BinOf(levels.cortical_threshold_hu);
  const int metal_bin = BinOf(levels.soft_tissue_hu + options.max_bone_contrast_hu);
  double dense_total = 0;
  for (int b = cortical_bin; b <= metal_bin; ++b) dense_total += h[static_cast<size_t>(b)];
  levels.dense_cortex_hu = levels.cortical_threshold_hu;
  if (dense_total > 0) {
    const double wanted = std::clamp(options.dense_cortex_percentile, 0.0, 100.0) / 100.0 * dense_total;
    double running = 0;
    for (int b = cortical_bin; b <= metal_bin; ++b) {
      running += h[static_cast<size_t>(b)];
      if (running >= wanted) {
        levels.dense_cortex_hu = HuOf(b);
        break;
      }
    }
  }
  return levels;
}

bool MaskedBackground(const Volume& ct) {
  if (ct.voxels.empty()) return false;
  // The fill is wherever the bone is not, so the first voxel (a corner)
  // holds it.
  const int16_t fill = ct.voxels.front();
  if (fill < kSoftWindowLowHu || fill > kSoftWindowHighHu) return false;
  const auto count = std::count(ct.voxels.begin(), ct.voxels.end(), fill);
  return static_cast<double>(count) >= 0.25 * static_cast<double>(ct.voxels.size());
}

EdgeModel EdgeModelOf(const ScanLevels& levels, double fraction, bool thin_cortex) {
  const bool layer_model = thin_cortex && !levels.masked_background;
  return EdgeModel{levels.soft_tissue_hu, layer_model ? levels.dense_cortex_hu : 0.0, fraction};
}

}  // namespace fracrecon::segment
