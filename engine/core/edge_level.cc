#include "engine/core/edge_level.h"

#include <algorithm>
#include <cmath>

namespace fracrecon {
namespace {

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

double LayerProfile(double x, double tau, double beta) { return Phi(x) - (1.0 - beta) * Phi(x - tau); }

// Peak ratios between which the thin-layer correction fades in (see the
// header): below a quarter of the cortex's contrast a peak is as likely
// trabecular texture as a thin cortex.
constexpr double kLayerFrom = 0.25;
constexpr double kLayerFull = 0.40;
// Thicker than this many sigmas a layer has its plateau (peak within 1e-4
// of C); the bisection searches [0, kThickTau].
constexpr double kThickTau = 8.0;

}  // namespace

double LayerPeak(double tau, double beta) {
  if (!(tau > 0) || beta >= 1) return std::max(beta, 0.0);
  // dp/dx = 0: phi(x) = (1 - beta) phi(x - tau), i.e. x = tau / 2 - ln(1 - beta) / tau.
  const double x = 0.5 * tau - std::log(1.0 - beta) / tau;
  return std::max(LayerProfile(x, tau, beta), beta);
}

double LayerEdgeValue(double tau, double beta) { return LayerProfile(0.0, tau, beta); }

double EdgeLevel(const EdgeModel& model, double peak_hu, double interior_hu) {
  const double s = model.soft_tissue_hu;
  const double plain = s + model.fraction * (peak_hu - s);
  const double contrast = model.dense_cortex_hu - s;
  if (!(contrast > 0) || !(peak_hu > s)) return plain;
  const double r = (peak_hu - s) / contrast;
  const double weight = std::clamp((r - kLayerFrom) / (kLayerFull - kLayerFrom), 0.0, 1.0);
  if (weight <= 0 || r >= LayerPeak(kThickTau, 0.0)) return plain;
  const double beta = std::clamp((interior_hu - s) / contrast, 0.0, r);
  if (r - beta < 1e-3) return plain;  // no layer above the interior: a step
  // LayerPeak rises with tau (more dense material, higher peak): bisect.
  double lo = 0, hi = kThickTau;
  for (int it = 0; it < 40; ++it) {
    const double mid = 0.5 * (lo + hi);
    (LayerPeak(mid, beta) < r ? lo : hi) = mid;
  }
  const double tau = 0.5 * (lo + hi);
  const double thin_fraction = LayerEdgeValue(tau, beta) / r;  // >= 0.5; 0.5 for a plateau
  const double fraction = std::clamp(model.fraction + weight * (thin_fraction - 0.5), 0.0, 0.98);
  return s + fraction * (peak_hu - s);
}

}  // namespace fracrecon
