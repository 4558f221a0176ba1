// Puzzle-solving benchmark on synthetic fractures: per-step times, points and
// accuracy over several seeds, for an exact-mirror template and for a
// deformed, noisy one. Usage: bench_solve [subdivisions=5] [seeds=5] [pieces=5] [ambiguity_ratio=default]
// (ambiguity_ratio 0 disables the ambiguity refusal).
#include <cstdio>
#include <cstdlib>
#include <numbers>

#include "engine/solve/solve.h"
#include "tests/unit/solve/synthetic_fracture.h"

using namespace fracrecon;

int main(int argc, char** argv) {
  const int subdivisions = argc > 1 ? std::atoi(argv[1]) : 5;
  const int seeds = argc > 2 ? std::atoi(argv[2]) : 5;
  const int pieces = argc > 3 ? std::atoi(argv[3]) : 5;
  solve::SolveOptions options;
  if (argc > 4) {
    const double ratio = std::atof(argv[4]);
    if (ratio <= 0) options.ambiguity_distance_gamma = 0;
    else options.ambiguity_error_ratio = ratio;
  }
  int ambiguous_all = 0;
  const Mesh bone = testing::MakeSyntheticBone(subdivisions);
  std::printf("template: %d vertices, γ = %.3f mm; %d pieces; %d seeds\n", bone.VertexCount(),
              solve::MeanEdgeLength(bone), pieces, seeds);
  for (const bool deformed : {false, true}) {
    std::printf("\n%s template\n", deformed ? "deformed (0.6 mm) + noisy (0.3 mm)" : "exact-mirror");
    std::printf("%4s %8s %8s %8s %8s %8s %8s | %6s %9s %9s %9s %9s\n", "seed", "templ_s", "frag_s", "align_s",
                "place_s", "global_s", "total_s", "placed", "TRE_mean", "TRE_max", "rot_max", "glob_err");
    int placed_all = 0, total_all = 0, wrong_all = 0;
    for (int s = 1; s <= seeds; ++s) {
      const auto c = testing::CutSyntheticBone(bone, pieces, 100 + s);
      const Mesh intact = deformed ? testing::MakeIntact(bone, 200 + s, 0.6, 0.3) : testing::MakeIntact(bone, 200 + s);
      const auto r = solve::Solve(testing::MakeSolveInput(c, intact, s), options);
      if (!r.ok()) {
        std::printf("%4d error: %s\n", s, r.error().ToString().c_str());
        continue;
      }
      auto step = [&](const char* name) {
        for (const auto& t : r->timings) {
          if (t.step == name) return t.seconds;
        }
        return 0.0;
      };
      int placed = 0;
      double tre_sum = 0, tre_max = 0, rot_max = 0;
      for (size_t k = 0; k < c.pieces.size(); ++k) {
        if (r->fragments[k].why_unplaced.rfind("ambiguous", 0) == 0) ++ambiguous_all;
        if (r->fragments[k].status != solve::FragmentStatus::kPlaced) continue;
        ++placed;
        const double tre = testing::MeanTre(c.pieces[k].mesh, r->fragments[k].transform, c.pieces[k].truth);
        tre_sum += tre;
        tre_max = std::max(tre_max, tre);
        rot_max = std::max(rot_max, AngleBetween(r->fragments[k].transform, c.pieces[k].truth) * 180 / std::numbers::pi);
        if (tre > 5.0) ++wrong_all;
      }
      placed_all += placed;
      total_all += static_cast<int>(c.pieces.size());
      std::printf("%4d %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f | %3d/%-2zu %9.3f %9.3f %9.3f %9.3f\n", s,
                  step("template_descriptors"), step("fragment_descriptors"), step("template_alignment"),
                  step("placement"), step("global_alignment"), r->total_seconds, placed, c.pieces.size(),
                  placed > 0 ? tre_sum / placed : 0.0, tre_max, rot_max, r->global_alignment_error_mm);
    }
    std::printf("placed %d/%d, placed with TRE > 5 mm: %d, refused as ambiguous: %d\n", placed_all, total_all,
                wrong_all, ambiguous_all);
    ambiguous_all = 0;
  }
  return 0;
}
