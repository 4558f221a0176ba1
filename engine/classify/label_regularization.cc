#include "engine/classify/label_regularization.h"

#include <array>
#include <functional>
#include <limits>
#include <queue>
#include <utility>

namespace fracrecon::classify {

void SmoothFaceScores(const partition::FaceNeighbours& nb, int passes, Eigen::MatrixXd& scores) {
  const Eigen::Index nf = scores.rows();
  Eigen::MatrixXd next(nf, scores.cols());
  for (int pass = 0; pass < passes; ++pass) {
    for (Eigen::Index f = 0; f < nf; ++f) {
      Eigen::RowVectorXd sum = scores.row(f);
      int n = 1;
      for (int e = 0; e < 3; ++e) {
        const int g = nb(f, e);
        if (g < 0) continue;
        sum += scores.row(g);
        ++n;
      }
      next.row(f) = sum / n;
    }
    scores.swap(next);
  }
}

namespace {

// Connected regions of faces sharing their patch and their class (edge
// adjacency): region id per face and area per region.
struct SameClassRegions {
  std::vector<int> face_region;
  std::vector<double> area;
};

SameClassRegions FindSameClassRegions(const std::vector<int>& face_patch, const Eigen::VectorXd& areas,
                                      const std::vector<SurfaceClass>& face_class,
                                      const partition::FaceNeighbours& nb) {
  const size_t nf = face_patch.size();
  SameClassRegions out;
  out.face_region.assign(nf, -1);
  std::vector<int> stack;
  for (size_t seed = 0; seed < nf; ++seed) {
    if (out.face_region[seed] >= 0) continue;
    const int id = static_cast<int>(out.area.size());
    out.area.push_back(0.0);
    out.face_region[seed] = id;
    stack.assign(1, static_cast<int>(seed));
    while (!stack.empty()) {
      const int f = stack.back();
      stack.pop_back();
      out.area.back() += areas(f);
      for (int e = 0; e < 3; ++e) {
        const int g = nb(f, e);
        if (g < 0 || out.face_region[static_cast<size_t>(g)] >= 0) continue;
        if (face_patch[static_cast<size_t>(g)] != face_patch[static_cast<size_t>(f)] ||
            face_class[static_cast<size_t>(g)] != face_class[static_cast<size_t>(f)])
          continue;
        out.face_region[static_cast<size_t>(g)] = id;
        stack.push_back(g);
      }
    }
  }
  return out;
}

// Per region: whether it borders a face of another patch voted its own
// class (the region continues that patch's tissue across the patch border).
std::vector<uint8_t> ContinuesANeighbourPatch(const SameClassRegions& regions,
                                              const std::vector<int>& face_patch,
                                              const std::vector<SurfaceClass>& face_class,
                                              const std::vector<int>& winner,
                                              const partition::FaceNeighbours& nb) {
  std::vector<uint8_t> out(regions.area.size(), 0);
  for (size_t f = 0; f < face_patch.size(); ++f) {
    for (int e = 0; e < 3; ++e) {
      const int g = nb(static_cast<Eigen::Index>(f), e);
      if (g < 0 || face_patch[static_cast<size_t>(g)] == face_patch[f]) continue;
      if (winner[static_cast<size_t>(face_patch[static_cast<size_t>(g)])] ==
          static_cast<int>(face_class[f])) {
        out[static_cast<size_t>(regions.face_region[f])] = 1;
      }
    }
  }
  return out;
}

}  // namespace

int VotePatches(const std::vector<int>& face_patch, int patch_count, const Eigen::VectorXd& areas,
                std::vector<SurfaceClass>& face_class, const PatchVoteOptions& options,
                const partition::FaceNeighbours* neighbours) {
  std::vector<std::array<double, kSurfaceClassCount>> per(static_cast<size_t>(patch_count), {0.0, 0.0, 0.0});
  for (size_t f = 0; f < face_patch.size(); ++f) {
    per[static_cast<size_t>(face_patch[f])][static_cast<size_t>(face_class[f])] += areas(static_cast<Eigen::Index>(f));
  }
  std::vector<int> winner(static_cast<size_t>(patch_count), -1);
  int voted = 0;
  for (int p = 0; p < patch_count; ++p) {
    const auto& a = per[static_cast<size_t>(p)];
    const double total = a[0] + a[1] + a[2];
    int best = 0;
    for (int c = 1; c < kSurfaceClassCount; ++c) {
      if (a[static_cast<size_t>(c)] > a[static_cast<size_t>(best)]) best = c;
    }
    if (total > 0 && a[static_cast<size_t>(best)] >= options.min_purity * total) {
      winner[static_cast<size_t>(p)] = best;
      ++voted;
    }
  }
  // Minority regions that keep their class (PatchVoteOptions::min_region_mm2).
  std::vector<uint8_t> keep;
  SameClassRegions regions;
  if (options.min_region_mm2 > 0.0 && neighbours != nullptr) {
    regions = FindSameClassRegions(face_patch, areas, face_class, *neighbours);
    keep.assign(regions.area.size(), 0);
    const std::vector<uint8_t> continues =
        options.continuations_only
            ? ContinuesANeighbourPatch(regions, face_patch, face_class, winner, *neighbours)
            : std::vector<uint8_t>{};
    for (size_t r = 0; r < regions.area.size(); ++r) {
      keep[r] = regions.area[r] >= options.min_region_mm2 && (continues.empty() || continues[r]);
    }
  }
  for (size_t f = 0; f < face_patch.size(); ++f) {
    const int w = winner[static_cast<size_t>(face_patch[f])];
    if (w < 0) continue;
    if (!keep.empty() && keep[static_cast<size_t>(regions.face_region[f])]) continue;
    face_class[f] = static_cast<SurfaceClass>(w);
  }
  return voted;
}

double GrowFractureIntoRidges(const partition::FaceNeighbours& nb, const Vertices& centroids,
                              const Eigen::VectorXd& areas, const std::vector<uint8_t>& face_ridge,
                              double max_distance_mm, std::vector<SurfaceClass>& face_class,
                              double split_lead_mm) {
  if (!(max_distance_mm > 0.0)) return 0.0;
  const Eigen::Index nf = nb.rows();
  // Multi-source Dijkstra through the ridge band. Sources: every fracture
  // face (owner 1, at distance 0) and, when the band is split, every
  // periosteal face off the band (owner 0, at distance split_lead_mm). A
  // band face takes the owner of its nearest source.
  const bool split_band = split_lead_mm >= 0.0;
  std::vector<double> dist(static_cast<size_t>(nf), std::numeric_limits<double>::infinity());
  std::vector<uint8_t> owner(static_cast<size_t>(nf), 0);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (Eigen::Index f = 0; f < nf; ++f) {
    const SurfaceClass c = face_class[static_cast<size_t>(f)];
    const bool fracture_source = c == SurfaceClass::kFracture;
    const bool periosteal_source =
        split_band && c == SurfaceClass::kPeriosteal && face_ridge[static_cast<size_t>(f)] == 0;
    if (!fracture_source && !periosteal_source) continue;
    const double d0 = fracture_source ? 0.0 : split_lead_mm;
    dist[static_cast<size_t>(f)] = d0;
    owner[static_cast<size_t>(f)] = fracture_source ? 1 : 0;
    queue.emplace(d0, static_cast<int>(f));
  }
  while (!queue.empty()) {
    const auto [d, f] = queue.top();
    queue.pop();
    if (d > dist[static_cast<size_t>(f)]) continue;
    for (int e = 0; e < 3; ++e) {
      const int g = nb(f, e);
      if (g < 0 || face_ridge[static_cast<size_t>(g)] == 0) continue;
      if (face_class[static_cast<size_t>(g)] != SurfaceClass::kPeriosteal) continue;
      const double dg = d + (centroids.row(f) - centroids.row(g)).norm();
      if (dg > max_distance_mm || dg >= dist[static_cast<size_t>(g)]) continue;
      dist[static_cast<size_t>(g)] = dg;
      owner[static_cast<size_t>(g)] = owner[static_cast<size_t>(f)];
      queue.emplace(dg, g);
    }
  }
  double grown = 0.0;
  for (Eigen::Index f = 0; f < nf; ++f) {
    if (face_class[static_cast<size_t>(f)] == SurfaceClass::kPeriosteal &&
        owner[static_cast<size_t>(f)] == 1 && dist[static_cast<size_t>(f)] <= max_distance_mm) {
      face_class[static_cast<size_t>(f)] = SurfaceClass::kFracture;
      grown += areas(f);
    }
  }
  return grown;
}

}  // namespace fracrecon::classify
