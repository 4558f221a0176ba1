#include "engine/classify/scan_reference.h"

#include <algorithm>
#include <cmath>

namespace fracrecon::classify {

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::clamp(q, 0.0, 1.0) * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

ScanReference EstimateScanReference(const FaceProfiles& profiles, const FeatureMatrix& features,
                                    const ProfileOptions& o, const std::vector<uint8_t>& mask,
                                    double dense_quantile) {
  std::vector<double> soft, dense;
  int lo = std::max(0, static_cast<int>(std::ceil((-4.0 - o.begin_mm) / o.step_mm)));
  int hi = std::max(lo, static_cast<int>(std::floor((-2.5 - o.begin_mm) / o.step_mm)));
  hi = std::min(hi, static_cast<int>(profiles.hu.cols()) - 1);
  for (Eigen::Index f = 0; f < features.rows(); ++f) {
    if (!mask.empty() && mask[static_cast<size_t>(f)] == 0) continue;
    double s = 0;
    for (int i = lo; i <= hi; ++i) s += profiles.hu(f, i);
    soft.push_back(s / (hi - lo + 1));
    dense.push_back(features(f, kPeakIn));
  }
  return {.soft_hu = Quantile(soft, 0.5), .dense_hu = Quantile(dense, dense_quantile)};
}

double OtsuThreshold(std::vector<double> v) {
  if (v.size() < 2) return v.empty() ? 0.0 : v[0];
  const double lo = Quantile(v, 0.01), hi = Quantile(v, 0.99);
  if (!(hi > lo)) return Quantile(v, 0.5);
  constexpr int kBins = 256;
  std::vector<double> hist(kBins, 0.0);
  for (double x : v) {
    const int b = std::clamp(static_cast<int>((x - lo) / (hi - lo) * kBins), 0, kBins - 1);
    hist[static_cast<size_t>(b)] += 1.0;
  }
  const double total = static_cast<double>(v.size());
  double sum_all = 0;
  for (int b = 0; b < kBins; ++b) sum_all += b * hist[static_cast<size_t>(b)];
  double w0 = 0, sum0 = 0, best = -1, best_b = kBins / 2;
  for (int b = 0; b < kBins - 1; ++b) {
    w0 += hist[static_cast<size_t>(b)];
    sum0 += b * hist[static_cast<size_t>(b)];
    const double w1 = total - w0;
    if (w0 <= 0 || w1 <= 0) continue;
    const double m0 = sum0 / w0, m1 = (sum_all - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      best_b = b + 1;
    }
  }
  return lo + (hi - lo) * best_b / kBins;
}

}  // namespace fracrecon::classify
