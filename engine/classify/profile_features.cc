#include "engine/classify/profile_features.h"

#include <algorithm>
#include <cmath>

namespace fracrecon::classify {
namespace {

// Sample index range [lo, hi] covering depths [a, b] (mm), clamped.
std::pair<int, int> Range(const ProfileOptions& o, double a, double b) {
  const int n = o.SampleCount();
  const int lo = std::clamp(static_cast<int>(std::ceil((a - o.begin_mm) / o.step_mm - 1e-6)), 0, n - 1);
  const int hi = std::clamp(static_cast<int>(std::floor((b - o.begin_mm) / o.step_mm + 1e-6)), lo, n - 1);
  return {lo, hi};
}

}  // namespace

FeatureMatrix ComputeProfileFeatures(const Eigen::MatrixXf& hu, const ProfileOptions& o) {
  const auto peak = Range(o, 0.0, 2.0), layer = Range(o, 0.0, 2.5), deep = Range(o, 3.0, 6.0),
             near = Range(o, -1.5, -0.5), far = Range(o, -5.0, -2.0);
  FeatureMatrix out(hu.rows(), static_cast<int>(kProfileFeatureCount));
  for (Eigen::Index r = 0; r < hu.rows(); ++r) {
    auto mean = [&](std::pair<int, int> range) {
      double s = 0;
      for (int i = range.first; i <= range.second; ++i) s += hu(r, i);
      return s / (range.second - range.first + 1);
    };
    int arg = peak.first;
    for (int i = peak.first; i <= peak.second; ++i) {
      if (hu(r, i) > hu(r, arg)) arg = i;
    }
    double out_max = hu(r, far.first);
    for (int i = far.first; i <= far.second; ++i) out_max = std::max(out_max, static_cast<double>(hu(r, i)));
    out(r, kPeakIn) = hu(r, arg);
    out(r, kLayerMean) = mean(layer);
    out(r, kDeepMean) = mean(deep);
    out(r, kOutsideNear) = mean(near);
    out(r, kOutsideMax) = out_max;
    out(r, kPeakDepth) = o.DepthAt(arg);
    for (int j = 0; j < 7; ++j) {
      const double t = 0.5 * j;
      const double u = std::clamp((t - o.begin_mm) / o.step_mm, 0.0, static_cast<double>(hu.cols() - 1));
      const int i0 = std::min(static_cast<int>(u), static_cast<int>(hu.cols()) - 2);
      const double w = u - i0;
      out(r, kAt0 + j) = (1 - w) * hu(r, i0) + w * hu(r, i0 + 1);
    }
  }
  return out;
}

}  // namespace fracrecon::classify
