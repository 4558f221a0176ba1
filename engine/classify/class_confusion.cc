#include "engine/classify/class_confusion.h"

namespace fracrecon::classify {

void ClassConfusion::Add(const ClassConfusion& o) {
  for (int t = 0; t < kSurfaceClassCount; ++t) {
    for (int p = 0; p < kSurfaceClassCount; ++p) area_mm2[t][p] += o.area_mm2[t][p];
  }
}

double ClassConfusion::Total() const {
  double s = 0;
  for (const auto& row : area_mm2) {
    for (double v : row) s += v;
  }
  return s;
}

double ClassConfusion::Accuracy() const {
  const double total = Total();
  double diag = 0;
  for (int c = 0; c < kSurfaceClassCount; ++c) diag += area_mm2[c][c];
  return total > 0 ? diag / total : 0.0;
}

double ClassConfusion::TrueArea(SurfaceClass c) const {
  double s = 0;
  for (double v : area_mm2[static_cast<size_t>(c)]) s += v;
  return s;
}

double ClassConfusion::PredictedArea(SurfaceClass c) const {
  double s = 0;
  for (const auto& row : area_mm2) s += row[static_cast<size_t>(c)];
  return s;
}

double ClassConfusion::Recall(SurfaceClass c) const {
  const double t = TrueArea(c);
  return t > 0 ? area_mm2[static_cast<size_t>(c)][static_cast<size_t>(c)] / t : 1.0;
}

ClassConfusion ScoreFaceClasses(const Mesh& mesh, const std::vector<SurfaceClass>& predicted,
                                const std::vector<int>& truth) {
  ClassConfusion out;
  const Eigen::VectorXd areas = FaceAreas(mesh);
  for (int f = 0; f < mesh.TriangleCount(); ++f) {
    if (static_cast<size_t>(f) >= predicted.size() || static_cast<size_t>(f) >= truth.size()) break;
    const int t = truth[static_cast<size_t>(f)];
    if (t < 0 || t >= kSurfaceClassCount) continue;
    out.area_mm2[static_cast<size_t>(t)][static_cast<size_t>(predicted[static_cast<size_t>(f)])] += areas(f);
  }
  return out;
}

}  // namespace fracrecon::classify
