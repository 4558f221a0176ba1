#include "engine/classify/gaussian_class_model.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

#include <Eigen/Cholesky>

namespace fracrecon::classify {
namespace {

// Hard k-means on rows of x (standardised by `scale`), k starts at the
// (j+0.5)/k quantiles of column 0. Returns the cluster of each row.
std::vector<int> KMeans(const Eigen::MatrixXd& x, int k, int iterations, const Eigen::VectorXd& scale) {
  const Eigen::Index n = x.rows();
  std::vector<int> assign(static_cast<size_t>(n), 0);
  if (k <= 1 || n == 0) return assign;
  std::vector<Eigen::Index> order(static_cast<size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) order[static_cast<size_t>(i)] = i;
  std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return x(a, 0) < x(b, 0); });
  Eigen::MatrixXd centres(k, x.cols());
  for (int j = 0; j < k; ++j) {
    centres.row(j) = x.row(order[static_cast<size_t>((j + 0.5) / k * (n - 1))]);
  }
  const Eigen::RowVectorXd inv = scale.cwiseInverse().transpose();
  for (int it = 0; it < iterations; ++it) {
    for (Eigen::Index i = 0; i < n; ++i) {
      int best = 0;
      double best_d = 1e300;
      for (int j = 0; j < k; ++j) {
        const double d = ((x.row(i) - centres.row(j)).cwiseProduct(inv)).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best = j;
        }
      }
      assign[static_cast<size_t>(i)] = best;
    }
    Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(k, x.cols());
    std::vector<int> count(static_cast<size_t>(k), 0);
    for (Eigen::Index i = 0; i < n; ++i) {
      sum.row(assign[static_cast<size_t>(i)]) += x.row(i);
      ++count[static_cast<size_t>(assign[static_cast<size_t>(i)])];
    }
    for (int j = 0; j < k; ++j) {
      if (count[static_cast<size_t>(j)] > 0) centres.row(j) = sum.row(j) / count[static_cast<size_t>(j)];
    }
  }
  return assign;
}

}  // namespace

Result<GaussianClassModel> TrainGaussianClassModel(const FeatureMatrix& features, const std::vector<int>& labels,
                                                   const GaussianModelOptions& options, int dims) {
  if (static_cast<Eigen::Index>(labels.size()) != features.rows()) {
    return MakeError(ErrorCode::kInvalidArgument, "classify model: labels and features differ in count");
  }
  const int d = dims > 0 ? std::min(dims, static_cast<int>(features.cols())) : static_cast<int>(features.cols());
  const Eigen::MatrixXd all = features.leftCols(d);
  GaussianClassModel model;
  model.dims = d;
  // Per-class sample matrices and the pooled within-class variance.
  std::array<Eigen::MatrixXd, kSurfaceClassCount> xs;
  Eigen::VectorXd pooled = Eigen::VectorXd::Zero(d);
  int pooled_n = 0;
  for (int c = 0; c < kSurfaceClassCount; ++c) {
    const auto total = std::count(labels.begin(), labels.end(), c);
    const int64_t cap = std::max(1, options.max_samples_per_class);
    const int64_t stride = (total + cap - 1) / cap;  // >= 1 when total > 0
    const auto n = total == 0 ? 0 : (total + stride - 1) / stride;
    xs[static_cast<size_t>(c)].resize(n, d);
    Eigen::Index r = 0;
    int64_t seen = 0;
    for (Eigen::Index i = 0; i < all.rows(); ++i) {
      if (labels[static_cast<size_t>(i)] != c) continue;
      if (seen++ % stride == 0) xs[static_cast<size_t>(c)].row(r++) = all.row(i);
    }
    if (n < 2) continue;
    const Eigen::RowVectorXd mean = xs[static_cast<size_t>(c)].colwise().mean();
    pooled += (xs[static_cast<size_t>(c)].rowwise() - mean).colwise().squaredNorm().transpose();
    pooled_n += static_cast<int>(n);
  }
  if (pooled_n == 0) return MakeError(ErrorCode::kInconsistent, "classify model: no training samples");
  pooled /= pooled_n;
  pooled = pooled.cwiseMax(1e-6 + 1e-6 * pooled.maxCoeff());
  const Eigen::VectorXd scale = pooled.cwiseSqrt();
  int present = 0;
  for (int c = 0; c < kSurfaceClassCount; ++c) {
    ClassMixture& mix = model.classes[static_cast<size_t>(c)];
    const Eigen::MatrixXd& x = xs[static_cast<size_t>(c)];
    mix.samples = static_cast<int>(x.rows());
    if (mix.samples < options.min_samples_per_class) continue;
    const int k = std::clamp(std::min(options.components_per_class,
                                      mix.samples / std::max(1, options.min_samples_per_component)),
                             1, 8);
    const std::vector<int> assign = KMeans(x, k, options.kmeans_iterations, scale);
    for (int j = 0; j < k; ++j) {
      const auto n = std::count(assign.begin(), assign.end(), j);
      if (n < options.min_samples_per_component && k > 1) continue;
      GaussianComponent g;
      g.mean = Eigen::VectorXd::Zero(d);
      for (Eigen::Index i = 0; i < x.rows(); ++i) {
        if (assign[static_cast<size_t>(i)] == j) g.mean += x.row(i).transpose();
      }
      g.mean /= static_cast<double>(n);
      g.cov = Eigen::MatrixXd::Zero(d, d);
      for (Eigen::Index i = 0; i < x.rows(); ++i) {
        if (assign[static_cast<size_t>(i)] != j) continue;
        const Eigen::VectorXd v = x.row(i).transpose() - g.mean;
        g.cov += v * v.transpose();
      }
      g.cov /= std::max<double>(1.0, static_cast<double>(n) - 1.0);
      g.cov *= 1.0 - options.shrinkage;
      g.cov.diagonal() += options.shrinkage * pooled;
      Eigen::LLT<Eigen::MatrixXd> llt(g.cov);
      if (llt.info() != Eigen::Success) continue;
      g.inverse = llt.solve(Eigen::MatrixXd::Identity(d, d));
      g.log_det = 2.0 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
      g.log_weight = std::log(static_cast<double>(n) / mix.samples);
      mix.components.push_back(std::move(g));
    }
    if (mix.components.empty()) continue;
    mix.present = true;
    ++present;
  }
  if (present < 2) {
    return MakeError(ErrorCode::kInconsistent,
                     "classify model: fewer than two surface classes have training samples");
  }
  return model;
}

Eigen::MatrixXd GaussianClassModel::LogDensities(const FeatureMatrix& features) const {
  const Eigen::MatrixXd x = features.leftCols(dims);
  Eigen::MatrixXd out = Eigen::MatrixXd::Constant(x.rows(), kSurfaceClassCount, -1e30);
  const double half_log2pi = 0.5 * dims * std::log(2.0 * std::numbers::pi);
  std::vector<double> terms;
  for (int c = 0; c < kSurfaceClassCount; ++c) {
    const ClassMixture& mix = classes[static_cast<size_t>(c)];
    if (!mix.present) continue;
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      terms.clear();
      for (const GaussianComponent& g : mix.components) {
        const Eigen::VectorXd v = x.row(r).transpose() - g.mean;
        terms.push_back(g.log_weight - 0.5 * (v.dot(g.inverse * v) + g.log_det) - half_log2pi);
      }
      const double m = *std::max_element(terms.begin(), terms.end());
      double s = 0;
      for (double t : terms) s += std::exp(t - m);
      out(r, c) = m + std::log(s);
    }
  }
  return out;
}

}  // namespace fracrecon::classify
