// A Gaussian-mixture class-conditional model over profile features: per
// class a few Gaussian components (hard k-means clusters, each with its own
// mean and full covariance), trained on the scan being classified. Several
// components because one tissue class is several appearances: the
// periosteal cortex is 0.8 mm thin at the plafond and 4 mm thick on the
// shaft, over cancellous bone or fatty marrow. Small and closed-form, so it
// trains in well under a second per scan and needs no stored weights.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

#include "engine/classify/profile_features.h"
#include "engine/core/result.h"
#include "engine/core/surface_class.h"

namespace fracrecon::classify {

struct GaussianModelOptions {
  int components_per_class = 3;  // 1..8; fewer when a class has few samples
  int kmeans_iterations = 12;
  // Covariance shrinkage toward the pooled diagonal: cov = (1-s) cov +
  // s diag(pooled). Keeps a component with few or near-collinear samples
  // well-conditioned. Valid range [0, 1].
  double shrinkage = 0.1;
  int min_samples_per_class = 20;      // fewer: the class is absent from the model
  int min_samples_per_component = 20;  // smaller clusters are dropped
  // Training uses at most this many samples per class (an even stride over
  // them, deterministic): the fit's precision saturates long before the
  // ~10^5 faces a case offers, and time grows with the count.
  int max_samples_per_class = 200000;
};

struct GaussianComponent {
  double log_weight = 0.0;  // log share of the class's samples
  Eigen::VectorXd mean;     // D
  Eigen::MatrixXd cov;      // D by D
  Eigen::MatrixXd inverse;  // D by D
  double log_det = 0.0;
};

struct ClassMixture {
  bool present = false;
  int samples = 0;
  std::vector<GaussianComponent> components;
};

struct GaussianClassModel {
  std::array<ClassMixture, kSurfaceClassCount> classes;  // indexed by SurfaceClass value
  int dims = 0;                                          // leading feature columns used
  // #N by 3 log-densities; -1e30 for an absent class.
  Eigen::MatrixXd LogDensities(const FeatureMatrix& features) const;
};

// labels: #N class values 0..2, or -1 to skip the row. Only the first `dims`
// columns of `features` are used (all when <= 0). Deterministic (k-means
// starts from quantiles of the first feature). Errors when fewer than two
// classes have enough samples (kInconsistent: nothing to tell apart).
Result<GaussianClassModel> TrainGaussianClassModel(const FeatureMatrix& features, const std::vector<int>& labels,
                                                   const GaussianModelOptions& options = {}, int dims = 0);

}  // namespace fracrecon::classify
