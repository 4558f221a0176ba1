// Area-weighted confusion of predicted against true face classes: the
// figures the targets are stated in (accuracy, per-class recall,
// fracture area error). For tests and benchmarks against phantom truth.
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/core/surface_class.h"

namespace fracrecon::classify {

struct ClassConfusion {
  // area_mm2[truth][predicted]
  std::array<std::array<double, kSurfaceClassCount>, kSurfaceClassCount> area_mm2{};

  void Add(const ClassConfusion& other);
  double Total() const;
  double Accuracy() const;                   // diagonal / total; 0 when empty
  double Recall(SurfaceClass c) const;       // 1 when the class is absent from truth
  double TrueArea(SurfaceClass c) const;     // row sum
  double PredictedArea(SurfaceClass c) const;  // column sum
};

// truth: #F class values 0..2 (others are skipped).
ClassConfusion ScoreFaceClasses(const Mesh& mesh, const std::vector<SurfaceClass>& predicted,
                                const std::vector<int>& truth);

}  // namespace fracrecon::classify
