#include "engine/classify/gaussian_class_model.h"

#include <random>

#include <gtest/gtest.h>

#include "engine/classify/scan_reference.h"

namespace fracrecon::classify {
namespace {

TEST(GaussianClassModel, SeparatesTwoClustersAndAMultiModalClass) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  const int n = 600;
  FeatureMatrix x(n, static_cast<int>(kProfileFeatureCount));
  std::vector<int> y(n);
  for (int i = 0; i < n; ++i) {
    // Class 0 has two modes (feature 0 at -10 or +10), class 1 sits at 0 between them.
    const int c = i % 3 == 2 ? 1 : 0;
    const double centre = c == 1 ? 0.0 : (i % 3 == 0 ? -10.0 : 10.0);
    for (int d = 0; d < x.cols(); ++d) x(i, d) = noise(rng) + (d == 0 ? centre : 0.0);
    y[static_cast<size_t>(i)] = c;
  }
  auto model = TrainGaussianClassModel(x, y);
  ASSERT_TRUE(model.ok()) << model.error().ToString();
  EXPECT_TRUE(model->classes[0].present);
  EXPECT_TRUE(model->classes[1].present);
  EXPECT_FALSE(model->classes[2].present);
  EXPECT_GE(model->classes[0].components.size(), 2u);
  const Eigen::MatrixXd ll = model->LogDensities(x);
  int correct = 0;
  for (int i = 0; i < n; ++i) {
    Eigen::Index best = 0;
    ll.row(i).maxCoeff(&best);
    correct += best == y[static_cast<size_t>(i)];
  }
  // A single Gaussian per class could not do this (class 1 sits at class 0's mean).
  EXPECT_GE(correct, n * 97 / 100);
}

TEST(GaussianClassModel, NeedsTwoClasses) {
  FeatureMatrix x = FeatureMatrix::Random(100, static_cast<int>(kProfileFeatureCount));
  std::vector<int> y(100, 0);
  const auto model = TrainGaussianClassModel(x, y);
  ASSERT_FALSE(model.ok());
  EXPECT_EQ(model.error().code, ErrorCode::kInconsistent);
}

TEST(ScanReference, QuantileAndOtsu) {
  EXPECT_DOUBLE_EQ(Quantile({5, 1, 3}, 0.5), 3.0);
  std::vector<double> v;
  for (int i = 0; i < 500; ++i) v.push_back(100.0 + (i % 7));
  for (int i = 0; i < 300; ++i) v.push_back(900.0 + (i % 11));
  const double t = OtsuThreshold(v);
  EXPECT_GT(t, 106.0);  // above the lower cluster's largest value
  EXPECT_LT(t, 900.0);  // below the upper cluster's smallest
}

}  // namespace
}  // namespace fracrecon::classify
