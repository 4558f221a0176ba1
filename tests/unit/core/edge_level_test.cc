#include "engine/core/edge_level.h"

#include <cmath>

#include <gtest/gtest.h>

namespace fracrecon {
namespace {

constexpr double kSoft = 40, kCortex = 1640, kCancellous = 250;

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// A profile across a bone surface at x = 0 (x inward, mm): soft tissue
// outside, a cortex of kCortex HU and thickness t_mm, then cancellous bone,
// blurred by a Gaussian of sigma_mm. Written here from the blur itself (sums
// of error functions), independently of the model's own parametrisation.
double Blurred(double x, double t_mm, double sigma_mm) {
  return kSoft + (kCortex - kSoft) * (Phi(x / sigma_mm) - Phi((x - t_mm) / sigma_mm)) +
         (kCancellous - kSoft) * Phi((x - t_mm) / sigma_mm);
}

struct Measured {
  double peak, interior;
};

// What a boundary voxel sees: the highest value within 1.6 mm inward and the
// lowest beyond it.
Measured Measure(double t_mm, double sigma_mm) {
  Measured m{-1e9, 1e9};
  for (double x = 0; x <= 1.6; x += 0.05) {
    const double hu = Blurred(x, t_mm, sigma_mm);
    if (hu > m.peak) m.peak = m.interior = hu;
    m.interior = std::min(m.interior, hu);
  }
  return m;
}

TEST(EdgeLevel, AThickCortexKeepsTheHalfMaximum) {
  const EdgeModel model{kSoft, kCortex, 0.5};
  const Measured m = Measure(4.0, 0.8);
  EXPECT_NEAR(EdgeLevel(model, m.peak, m.interior), 0.5 * (kSoft + m.peak), 5.0);
  // And the true edge of a thick cortex is at its half maximum.
  EXPECT_NEAR(Blurred(0, 4.0, 0.8), 0.5 * (kSoft + kCortex), 5.0);
}

// The level the model gives is the blurred profile's value at the true edge,
// for thin cortices under different blurs (the model does not know sigma);
// half of the blurred peak is far below it.
TEST(EdgeLevel, AThinCortexEdgeIsWhereTheBlurredProfileCrossesTheTrueEdge) {
  const EdgeModel model{kSoft, kCortex, 0.5};
  for (const double sigma : {0.5, 0.8, 1.1}) {
    for (const double t : {0.6, 0.8, 1.0, 1.5}) {
      SCOPED_TRACE(testing::Message() << "cortex " << t << " mm, blur sigma " << sigma << " mm");
      const Measured m = Measure(t, sigma);
      if ((m.peak - kSoft) / (kCortex - kSoft) < 0.4) continue;  // faded-in range, checked below
      const double at_edge = Blurred(0, t, sigma);
      const double level = EdgeLevel(model, m.peak, m.interior);
      // Within 7 % of the peak's contrast: the interior is read within 1.6
      // mm, where the cortex's blur still lifts it above the cancellous
      // level (most at the broadest blur: 6.7 % for 1.5 mm under 1.1 mm).
      EXPECT_NEAR(level, at_edge, 0.07 * (m.peak - kSoft));
      // Where the cortex is thinner than two sigmas, half of the blurred peak
      // is far below the true edge's level: what the model is for.
      if (t < 2 * sigma) {
        EXPECT_GT(at_edge - 0.5 * (kSoft + m.peak), 0.15 * (m.peak - kSoft));
      }
    }
  }
}

TEST(EdgeLevel, TextureAndStepsKeepThePlainFraction) {
  const EdgeModel model{kSoft, kCortex, 0.5};
  // A cancellous peak (a fifth of the cortex's contrast) over a lower interior: texture.
  EXPECT_DOUBLE_EQ(EdgeLevel(model, 360, 200), kSoft + 0.5 * 320);
  // A dense peak with no lower interior: a plateau.
  EXPECT_DOUBLE_EQ(EdgeLevel(model, 900, 900), kSoft + 0.5 * 860);
  // No dense-cortex level (a masked scan, or none estimated).
  EXPECT_DOUBLE_EQ(EdgeLevel(EdgeModel{kSoft, 0, 0.5}, 700, 250), kSoft + 0.5 * 660);
  // The fraction is honoured.
  EXPECT_DOUBLE_EQ(EdgeLevel(EdgeModel{kSoft, kCortex, 0.4}, 900, 900), kSoft + 0.4 * 860);
}

TEST(EdgeLevel, TheCorrectionFadesInWithThePeak) {
  const EdgeModel model{kSoft, kCortex, 0.5};
  double previous = 0.5;
  // Rising while it fades in (peak ratio 0.25 to 0.40); beyond, a thicker
  // layer needs less correction.
  for (double r = 0.2; r <= 0.401; r += 0.05) {
    const double peak = kSoft + r * (kCortex - kSoft);
    const double fraction = (EdgeLevel(model, peak, kCancellous) - kSoft) / (peak - kSoft);
    EXPECT_GE(fraction, previous - 1e-9) << "peak ratio " << r;
    EXPECT_LT(fraction, 0.98);
    previous = fraction;
  }
  EXPECT_GT(previous, 0.7);
}

TEST(EdgeLevel, LayerModelLimits) {
  EXPECT_NEAR(LayerPeak(10, 0.1), 1.0, 1e-6);  // thick: the plateau
  EXPECT_NEAR(LayerPeak(0, 0.2), 0.2, 1e-12);  // no layer: the interior
  EXPECT_NEAR(LayerEdgeValue(10, 0.1), 0.5, 1e-6);
  for (double tau = 0.25; tau < 6; tau += 0.25) EXPECT_LT(LayerPeak(tau, 0.1), LayerPeak(tau + 0.25, 0.1));
}

}  // namespace
}  // namespace fracrecon
