// Google Benchmark micro-benchmarks of the hot kernels: spin-image generation
// and comparison, k-d tree neighbour queries, one point-to-plane ICP
// iteration, label surfaces (flying edges + smoothing + decimation, and VTK's
// own discrete marching cubes / flying edges on the same labels for
// comparison) and the segmentation flood on a small synthetic CT.
//
//   build-bench/bin/micro_benchmarks [--benchmark_filter=Spin] [--benchmark_min_time=0.2]
//
// Inputs are synthetic and deterministic (the solver's test bone, a sphere
// label volume, a two-block CT), so figures compare across commits on one
// machine. Thread-parallel kernels (spin images, matching, segmentation) use
// TBB's default arena: pin with `taskset` or compare at equal load.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <vtkDiscreteFlyingEdges3D.h>
#include <vtkDiscreteMarchingCubes.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPolyData.h>
#include <vtkUnsignedShortArray.h>
#include <vtkPointData.h>

#include "engine/core/volume.h"
#include "engine/segment/segment.h"
#include "engine/solve/icp.h"
#include "engine/solve/kd_tree.h"
#include "engine/solve/matching.h"
#include "engine/solve/spin_image.h"
#include "engine/solve/surface_points.h"
#include "engine/surface/label_surface.h"
#include "tests/unit/solve/synthetic_fracture.h"

namespace fracrecon {
namespace {

// The solver's synthetic bone with plane-scale normals (radius 2γ), as the
// solve stage prepares a template. Built once per subdivision level.
struct BoneFixture {
  Mesh mesh;
  double gamma = 0;
  solve::OrientedPoints points;
  solve::KdTree tree;
};

const BoneFixture& Bone(int subdivisions) {
  static BoneFixture cache[8];
  BoneFixture& b = cache[subdivisions];
  if (b.mesh.VertexCount() == 0) {
    b.mesh = testing::MakeSyntheticBone(subdivisions);
    b.gamma = solve::MeanEdgeLength(b.mesh);
    b.points = solve::MeshOrientedPoints(b.mesh, 2.0 * b.gamma);
    b.tree = solve::KdTree(b.points.points);
  }
  return b;
}

// Every `stride`-th point (a stand-in for the Poisson-disk descriptor samples).
solve::OrientedPoints Every(const solve::OrientedPoints& p, int stride, int offset = 0) {
  std::vector<int> idx;
  for (int i = offset; i < p.size(); i += stride) idx.push_back(i);
  return solve::SelectPoints(p, idx);
}

solve::SpinImageOptions SpinOptions(double gamma) {
  return {.bin_size_mm = gamma, .image_width_bins = 10, .support_angle_deg = 60.0};
}

// ---------------------------------------------------------------- spin images

// Spin images of every 4th vertex over the whole surface (args: subdivisions).
void BM_SpinImageGeneration(benchmark::State& state) {
  const BoneFixture& b = Bone(static_cast<int>(state.range(0)));
  const solve::OrientedPoints basis = Every(b.points, 4);
  for (auto _ : state) {
    auto images = solve::ComputeSpinImages(b.points, b.tree, basis, SpinOptions(b.gamma));
    benchmark::DoNotOptimize(images);
  }
  state.counters["surface_points"] = b.points.size();
  state.counters["images"] = basis.size();
  state.counters["images_per_s"] = benchmark::Counter(static_cast<double>(basis.size()) * state.iterations(),
                                                      benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SpinImageGeneration)->Arg(4)->Arg(5)->Arg(6)->Unit(benchmark::kMillisecond)->UseRealTime();

// Comparison of 400 fragment images (the per-fragment descriptor cap) against
// the template's images (every 2nd vertex), all pairs (no curvature gate), and
// with the curvature-pair gate at 20 % of the curvature range.
void SpinCompare(benchmark::State& state, bool curvature_gate) {
  const BoneFixture& b = Bone(static_cast<int>(state.range(0)));
  const solve::OrientedPoints target_basis = Every(b.points, 2);
  const solve::OrientedPoints fragment_basis = Every(b.points, std::max(1, b.points.size() / 400), 1);
  const auto target = solve::ComputeSpinImages(b.points, b.tree, target_basis, SpinOptions(b.gamma));
  const auto fragment = solve::ComputeSpinImages(b.points, b.tree, fragment_basis, SpinOptions(b.gamma));
  if (!target.ok() || !fragment.ok()) {
    state.SkipWithError("spin images failed");
    return;
  }
  // A stand-in "curvature": a smooth function of position with a range of 1,
  // so the gate keeps a known share of pairs (about 1 - 0.8^2 of them).
  auto pseudo_curvature = [&](const solve::OrientedPoints& p) {
    Eigen::VectorXd c(p.size());
    for (int i = 0; i < p.size(); ++i) c[i] = 0.5 + 0.5 * std::sin(0.2 * p.points(i, 2) + 0.1 * p.points(i, 0));
    return c;
  };
  const Eigen::VectorXd fc = pseudo_curvature(fragment_basis), tc = pseudo_curvature(target_basis);
  solve::MatchOptions options;
  options.lambda = solve::SimilarityLambda(*fragment);
  if (curvature_gate) options.max_curvature_difference_per_mm = 0.2;
  for (auto _ : state) {
    auto matches = solve::MatchSpinImages(*fragment, fc, *target, tc, {}, options);
    benchmark::DoNotOptimize(matches);
  }
  state.counters["fragment_images"] = fragment->rows();
  state.counters["template_images"] = target->rows();
  state.counters["pairs_per_s"] = benchmark::Counter(
      static_cast<double>(fragment->rows()) * target->rows() * state.iterations(), benchmark::Counter::kIsRate);
}
void BM_SpinImageCompareAllPairs(benchmark::State& state) { SpinCompare(state, false); }
void BM_SpinImageCompareCurvatureGate(benchmark::State& state) { SpinCompare(state, true); }
BENCHMARK(BM_SpinImageCompareAllPairs)->Arg(4)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SpinImageCompareCurvatureGate)->Arg(4)->Arg(5)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------- k-d tree

std::vector<Eigen::Vector3d> Queries(const BoneFixture& b, int n, double jitter_mm) {
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> pick(0, b.points.size() - 1);
  std::normal_distribution<double> noise(0.0, jitter_mm);
  std::vector<Eigen::Vector3d> q(n);
  for (auto& p : q) p = b.points.points.row(pick(rng)).transpose() + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  return q;
}

void BM_KdTreeBuild(benchmark::State& state) {
  const BoneFixture& b = Bone(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    solve::KdTree tree(b.points.points);
    benchmark::DoNotOptimize(tree);
  }
  state.counters["points"] = b.points.size();
}
BENCHMARK(BM_KdTreeBuild)->Arg(5)->Arg(6)->Unit(benchmark::kMillisecond);

void BM_KdTreeNearest(benchmark::State& state) {
  const BoneFixture& b = Bone(static_cast<int>(state.range(0)));
  const auto queries = Queries(b, 10000, b.gamma);
  for (auto _ : state) {
    double sum = 0;
    for (const auto& q : queries) sum += b.tree.Nearest(q).second;
    benchmark::DoNotOptimize(sum);
  }
  state.counters["points"] = b.points.size();
  state.counters["queries_per_s"] = benchmark::Counter(10000.0 * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_KdTreeNearest)->Arg(5)->Arg(6)->Unit(benchmark::kMicrosecond);

// Radius queries at the spin-image support radius (W·bin/√2·... ≈ 10γ).
void BM_KdTreeRadius(benchmark::State& state) {
  const BoneFixture& b = Bone(static_cast<int>(state.range(0)));
  const auto queries = Queries(b, 2000, 0.0);
  std::vector<std::pair<uint32_t, double>> hits;
  int64_t found = 0;
  for (auto _ : state) {
    for (const auto& q : queries) {
      b.tree.Radius(q, 10.0 * b.gamma, hits);
      found += static_cast<int64_t>(hits.size());
    }
  }
  state.counters["points"] = b.points.size();
  state.counters["hits_per_query"] = static_cast<double>(found) / (2000.0 * state.iterations());
  state.counters["queries_per_s"] = benchmark::Counter(2000.0 * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_KdTreeRadius)->Arg(5)->Arg(6)->Unit(benchmark::kMicrosecond);

// ---------------------------------------------------------------- ICP

// One point-to-plane ICP iteration of a third of the surface (a large
// fragment) from 5 degrees / 2 mm off (args: subdivisions).
void BM_IcpOneIteration(benchmark::State& state) {
  const BoneFixture& b = Bone(static_cast<int>(state.range(0)));
  const solve::IcpTarget target(b.points.points, b.points.normals);
  std::vector<int> part;
  for (int v = 0; v < b.points.size(); ++v) {
    if (b.points.points(v, 2) < -15) part.push_back(v);
  }
  const solve::OrientedPoints source = solve::SelectPoints(b.points, part);
  const Eigen::Vector3d c = source.points.colwise().mean().transpose();
  RigidTransform offset = RigidTransform::RotationAbout(c, Eigen::Vector3d(1, 2, 0.5).normalized(), 5 * std::numbers::pi / 180);
  offset.translation += Eigen::Vector3d(1.2, -1.6, 0);
  const solve::IcpOptions options{.max_iterations = 1, .max_correspondence_distance_mm = 8.0 * b.gamma};
  for (auto _ : state) {
    auto r = solve::PointToPlaneIcp(source, target, offset, options);
    benchmark::DoNotOptimize(r);
  }
  state.counters["source_points"] = source.size();
  state.counters["target_points"] = target.size();
}
BENCHMARK(BM_IcpOneIteration)->Arg(5)->Arg(6)->Unit(benchmark::kMicrosecond);

// ---------------------------------------------------------------- surfaces

// A sphere of radius 0.4·n·spacing in an n³ grid of 0.5 mm voxels, label 3.
LabelVolume SphereLabels(int n) {
  ImageGeometry g;
  g.size = {n, n, n};
  g.spacing_mm = {0.5, 0.5, 0.5};
  g.origin_mm = {0, 0, 0};
  LabelVolume labels(g, 0);
  const double c = 0.5 * (n - 1), r = 0.4 * n;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        if ((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c) <= r * r) labels.at(i, j, k) = 3;
  return labels;
}

// fracrecon's surface stage on one label: flying edges, windowed sinc, decimation.
void BM_LabelSurfaceFull(benchmark::State& state) {
  const LabelVolume labels = SphereLabels(static_cast<int>(state.range(0)));
  int faces = 0;
  for (auto _ : state) {
    auto s = surface::ExtractLabelSurface(labels, 3);
    if (!s.ok()) {
      state.SkipWithError("surface failed");
      return;
    }
    faces = s->mesh.TriangleCount();
  }
  state.counters["faces"] = faces;
}
BENCHMARK(BM_LabelSurfaceFull)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same stage without smoothing and decimation: the marching-cubes part.
void BM_LabelSurfaceMarchingOnly(benchmark::State& state) {
  const LabelVolume labels = SphereLabels(static_cast<int>(state.range(0)));
  surface::LabelSurfaceOptions options;
  options.smoothing_iterations = 0;
  options.target_edge_voxels = 0;
  int faces = 0;
  for (auto _ : state) {
    auto s = surface::ExtractLabelSurface(labels, 3, options);
    if (!s.ok()) {
      state.SkipWithError("surface failed");
      return;
    }
    faces = s->mesh.TriangleCount();
  }
  state.counters["faces"] = faces;
}
BENCHMARK(BM_LabelSurfaceMarchingOnly)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

// VTK on the same labels, called as a user would (whole volume, no bounding
// box crop, no smoothing): vtkDiscreteMarchingCubes and vtkDiscreteFlyingEdges3D.
vtkNew<vtkImageData> ToVtk(const LabelVolume& labels) {
  vtkNew<vtkImageData> image;
  const auto& g = labels.geometry;
  image->SetDimensions(g.size.x(), g.size.y(), g.size.z());
  image->SetSpacing(g.spacing_mm.x(), g.spacing_mm.y(), g.spacing_mm.z());
  image->SetOrigin(g.origin_mm.x(), g.origin_mm.y(), g.origin_mm.z());
  vtkNew<vtkUnsignedShortArray> values;
  values->SetNumberOfValues(static_cast<vtkIdType>(labels.voxels.size()));
  for (size_t i = 0; i < labels.voxels.size(); ++i) values->SetValue(static_cast<vtkIdType>(i), labels.voxels[i]);
  image->GetPointData()->SetScalars(values);
  return image;
}

template <typename Filter>
void VtkDiscrete(benchmark::State& state) {
  const LabelVolume labels = SphereLabels(static_cast<int>(state.range(0)));
  vtkNew<vtkImageData> image = ToVtk(labels);
  vtkIdType faces = 0;
  for (auto _ : state) {
    vtkNew<Filter> filter;
    filter->SetInputData(image);
    filter->SetValue(0, 3);
    filter->Update();
    faces = filter->GetOutput()->GetNumberOfPolys();
  }
  state.counters["faces"] = static_cast<double>(faces);
}
void BM_VtkDiscreteMarchingCubes(benchmark::State& state) { VtkDiscrete<vtkDiscreteMarchingCubes>(state); }
void BM_VtkDiscreteFlyingEdges3D(benchmark::State& state) { VtkDiscrete<vtkDiscreteFlyingEdges3D>(state); }
BENCHMARK(BM_VtkDiscreteMarchingCubes)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_VtkDiscreteFlyingEdges3D)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------- segmentation

// A small CT: a tubular shaft at the top of the field of view and two
// thin-cortex blocks below it meeting across a 1 mm low-density fracture line,
// soft tissue around, Gaussian noise. Size n × n × (9n/8), 0.5 × 0.5 × 0.6 mm.
Volume SyntheticCt(int n) {
  ImageGeometry g;
  g.size = {n, n, n * 9 / 8};
  g.spacing_mm = {0.5, 0.5, 0.6};
  const double half = 0.25 * n;  // mm
  g.origin_mm = {-half, -half, -0.6 * g.size.z() * 0.55};
  Volume ct(g, 0);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 30.0);
  const double s = n / 80.0;  // scene scale
  for (int k = 0; k < g.size.z(); ++k)
    for (int j = 0; j < g.size.y(); ++j)
      for (int i = 0; i < g.size.x(); ++i) {
        const Eigen::Vector3d p = g.IndexToWorld(Eigen::Vector3d(i, j, k)) / s;
        double hu = std::hypot(p.x(), p.y()) < 19 ? 40.0 : -1000.0;
        const double r = std::hypot(p.x() + 2, p.y());
        if (p.z() > 5 && r < 9) hu = r > 6 ? 1500.0 : -60.0;
        const bool in_y = std::abs(p.y()) < 8, in_z = p.z() > -20 && p.z() < 2;
        if (in_y && in_z && p.x() > -12 && p.x() < 12 && std::abs(p.x()) > 0.5) {
          const double depth = std::min({8 - std::abs(p.y()), p.z() + 20, 2 - p.z(), 12 - std::abs(p.x())});
          hu = (depth < 1.0 && std::abs(p.x()) >= 1.25) ? 1300.0 : 250.0;
        }
        ct.at(i, j, k) = static_cast<int16_t>(std::lround(hu + noise(rng)));
      }
  return ct;
}

void BM_SegmentWatershed(benchmark::State& state) {
  const Volume ct = SyntheticCt(static_cast<int>(state.range(0)));
  size_t regions = 0;
  for (auto _ : state) {
    auto r = segment::Segment(ct);
    if (!r.ok()) {
      state.SkipWithError("segment failed");
      return;
    }
    regions = r->regions.size();
  }
  state.counters["voxels"] = static_cast<double>(ct.geometry.VoxelCount());
  state.counters["regions"] = static_cast<double>(regions);
  state.counters["voxels_per_s"] = benchmark::Counter(static_cast<double>(ct.geometry.VoxelCount()) * state.iterations(),
                                                      benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SegmentWatershed)->Arg(80)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace fracrecon

BENCHMARK_MAIN();
