// The intensity at which a blurred bone edge lies on a profile taken inward
// across it, shared by the segmentation's boundary refinement and the
// surface's edge snapping (decision 0074).
//
// A step from soft tissue up to a plateau, blurred by the scanner's point
// spread, crosses the true edge at half the way to the plateau: the
// half-maximum rule. A cortex thinner than about two blur sigmas has no
// plateau: the blur spreads it, its peak falls below the cortex's density,
// and half of that lowered peak lies outside the true edge (0.3-0.6 mm on
// the phantom's 0.8-1 mm distal cortex, 8-14 % of a fragment's volume).
//
// The model: soft tissue s, a layer of the scan's thick-cortex density C
// and thickness t, an interior of density b, all blurred by one Gaussian of
// sigma. In units of C - s the profile is p(x) = Phi(x) - (1 - beta)
// Phi(x - tau) (x and tau = t in sigmas, beta = (b - s) / (C - s)); its peak
// r and its value at the edge p(0) depend on tau and beta only, not on
// sigma. So the measured peak ratio r names tau, and tau names the level at
// the true edge, whatever the blur. A peak at C (thick cortex) or at the
// interior (a bare cancellous face, a step) gives back the half maximum.
//
// Only a dense layer is corrected: a peak below a quarter of the cortex's
// contrast is trabecular texture as often as a thin cortex, and it keeps the
// half maximum (the correction fades in between a quarter and 0.4).
#pragma once

#include <algorithm>

namespace fracrecon {

struct EdgeModel {
  double soft_tissue_hu = 0;
  // Plateau of thick cortex in this scan (HU); at or below soft tissue = no
  // model, every edge at the plain fraction below.
  double dense_cortex_hu = 0;
  // Where a step's edge lies between soft tissue and its plateau, (0, 1):
  // 0.5, the partial-volume midpoint.
  double fraction = 0.5;
};

// What EdgeLevel reads off a profile, accumulated sample by sample from the
// surface inward: the highest value, and the lowest value deeper than it.
struct ProfilePeak {
  explicit ProfilePeak(double first) : peak(first), interior(first) {}
  // A sample within the peak's reach.
  void Add(double hu) {
    if (hu > peak) peak = interior = hu;
    interior = std::min(interior, hu);
  }
  // A sample beyond the reach: it can only lower the interior.
  void AddDeeper(double hu) { interior = std::min(interior, hu); }
  double peak, interior;
};

// Level (HU) at the true edge of a profile whose highest value inward is
// peak_hu and whose lowest value beyond that peak (toward the bone's
// interior) is interior_hu. A profile with a thick plateau gives
// soft + fraction * (peak - soft).
double EdgeLevel(const EdgeModel& model, double peak_hu, double interior_hu);

// The layer model itself, in units of C - s (exposed for tests): the peak of
// p(x) for a layer tau sigmas thick over an interior beta, and its value at
// the edge, p(0).
double LayerPeak(double tau, double beta);
double LayerEdgeValue(double tau, double beta);

}  // namespace fracrecon
