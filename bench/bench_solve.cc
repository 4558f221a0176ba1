// Puzzle-solving benchmark on synthetic fractures: per-step times, points and
// accuracy over several seeds, for an exact-mirror template and for a
// deformed, noisy one. Usage:
//   bench_solve [subdivisions=5] [seeds=5] [pieces=5] [ambiguity_ratio=default] [validation=1]
// (ambiguity_ratio 0 disables the ambiguity refusal; validation 0 turns off the
// pose validation and the symmetry probe, docs/decisions/0011).
//
// Second mode, the solver alone on a reconstructed phantom case's segmented
// and classified surfaces (no segmentation re-run):
//   bench_solve --resolve CASE_DIR RESULT_DIR OUT_DIR [--no-validation]
// copies RESULT_DIR (a `fracrecon reconstruct` output) to OUT_DIR, re-runs the
// solve and analyze stages there from its artifacts, scores OUT_DIR against
// CASE_DIR's truth and prints one line per true fragment and a summary line
// ("summary ... le1 le2 wrong unplaced notfound").
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <numbers>
#include <string>

#include "engine/evaluate/evaluate.h"
#include "engine/pipeline/reconstruct.h"
#include "engine/solve/solve.h"
#include "tests/unit/solve/synthetic_fracture.h"

using namespace fracrecon;

namespace {

int Resolve(const std::filesystem::path& case_dir, const std::filesystem::path& source,
            const std::filesystem::path& out, bool validation) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::absolute(source) != fs::absolute(out)) {
    fs::remove_all(out, ec);
    fs::copy(source, out, fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
    if (ec) {
      std::fprintf(stderr, "copy %s -> %s: %s\n", source.c_str(), out.c_str(), ec.message().c_str());
      return 1;
    }
  }
  pipeline::CaseState state;
  pipeline::ReconstructOptions options;
  options.engine_version = "bench_solve";
  if (!validation) {
    options.solve.pose_validation = false;
    options.solve.symmetry_probe = false;
  }
  for (const Status& st : {pipeline::LoadSegmentArtifacts(out, state), pipeline::LoadClassifyArtifacts(out, state),
                           pipeline::RunSolveStage(options, state, out), pipeline::RunAnalyzeStage(options, state, out)}) {
    if (!st.ok()) {
      std::fprintf(stderr, "%s\n", st.error().ToString().c_str());
      return 1;
    }
  }
  const auto evaluation = evaluate::EvaluateCase(case_dir, out);
  if (!evaluation.ok()) {
    std::fprintf(stderr, "%s\n", evaluation.error().ToString().c_str());
    return 1;
  }
  std::map<std::string, const solve::FragmentSolveResult*> by_id;
  for (const auto& f : state.solution->fragments) by_id[f.id] = &f;
  int le1 = 0, le2 = 0, wrong = 0, unplaced = 0, notfound = 0, mid = 0;
  for (const auto& f : evaluation->fragments) {
    if (f.truth_is_base) continue;
    const solve::FragmentSolveResult* s = f.predicted_id && by_id.count(*f.predicted_id) ? by_id[*f.predicted_id] : nullptr;
    std::printf("  %-4s -> %-4s %-9s tre %8s rot %7s  %s%s\n", f.truth_id.c_str(), f.predicted_id.value_or("-").c_str(),
                f.predicted_status ? std::string(io::ToString(*f.predicted_status)).c_str() : "not-found",
                f.tre_mm ? std::to_string(*f.tre_mm).substr(0, 7).c_str() : "-",
                f.rotation_error_deg ? std::to_string(*f.rotation_error_deg).substr(0, 6).c_str() : "-",
                s != nullptr ? s->why_unplaced.c_str() : "", s != nullptr ? ("  [" + s->validation_note + "]").c_str() : "");
    if (!f.predicted_id) {
      ++notfound;
    } else if (!f.tre_mm) {
      ++unplaced;
    } else if (*f.tre_mm <= 1.0) {
      ++le1;
    } else if (*f.tre_mm <= 2.0) {
      ++le2;
    } else if (*f.tre_mm > 5.0) {
      ++wrong;
    } else {
      ++mid;
    }
  }
  std::printf("summary %s le1 %d le2 %d mid %d wrong %d unplaced %d notfound %d\n", case_dir.filename().c_str(), le1,
              le1 + le2, mid, wrong, unplaced, notfound);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 5 && std::strcmp(argv[1], "--resolve") == 0) {
    return Resolve(argv[2], argv[3], argv[4], !(argc > 5 && std::strcmp(argv[5], "--no-validation") == 0));
  }
  const int subdivisions = argc > 1 ? std::atoi(argv[1]) : 5;
  const int seeds = argc > 2 ? std::atoi(argv[2]) : 5;
  const int pieces = argc > 3 ? std::atoi(argv[3]) : 5;
  solve::SolveOptions options;
  if (argc > 4) {
    const double ratio = std::atof(argv[4]);
    if (ratio <= 0) options.ambiguity_distance_gamma = 0;
    else options.ambiguity_error_ratio = ratio;
  }
  if (argc > 5 && std::atoi(argv[5]) == 0) {
    options.pose_validation = false;
    options.symmetry_probe = false;
  }
  int ambiguous_all = 0;
  const Mesh bone = testing::MakeSyntheticBone(subdivisions);
  std::printf("template: %d vertices, γ = %.3f mm; %d pieces; %d seeds\n", bone.VertexCount(),
              solve::MeanEdgeLength(bone), pieces, seeds);
  for (const bool deformed : {false, true}) {
    std::printf("\n%s template\n", deformed ? "deformed (0.6 mm) + noisy (0.3 mm)" : "exact-mirror");
    std::printf("%4s %8s %8s %8s %8s %8s %8s | %6s %9s %9s %9s %9s\n", "seed", "templ_s", "frag_s", "align_s",
                "place_s", "global_s", "total_s", "placed", "TRE_mean", "TRE_max", "rot_max", "glob_err");
    int placed_all = 0, total_all = 0, wrong_all = 0, within1_all = 0, within2_all = 0, validated_all = 0;
    double matching_s = 0.0;
    int matching_n = 0, spin_images = 0;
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
        validated_all += r->fragments[k].rejected_by_validation > 0 ? 1 : 0;
        matching_s += r->fragments[k].matching_seconds;
        ++matching_n;
        if (r->fragments[k].status != solve::FragmentStatus::kPlaced) continue;
        ++placed;
        const double tre = testing::MeanTre(c.pieces[k].mesh, r->fragments[k].transform, c.pieces[k].truth);
        tre_sum += tre;
        tre_max = std::max(tre_max, tre);
        rot_max = std::max(rot_max, AngleBetween(r->fragments[k].transform, c.pieces[k].truth) * 180 / std::numbers::pi);
        if (tre > 5.0) ++wrong_all;
        if (tre <= 1.0) ++within1_all;
        if (tre <= 2.0) ++within2_all;
      }
      placed_all += placed;
      spin_images = r->template_result.spin_images;
      total_all += static_cast<int>(c.pieces.size());
      std::printf("%4d %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f | %3d/%-2zu %9.3f %9.3f %9.3f %9.3f\n", s,
                  step("template_descriptors"), step("fragment_descriptors"), step("template_alignment"),
                  step("placement"), step("global_alignment"), r->total_seconds, placed, c.pieces.size(),
                  placed > 0 ? tre_sum / placed : 0.0, tre_max, rot_max, r->global_alignment_error_mm);
    }
    std::printf("placed %d/%d (TRE <= 1 mm: %d, <= 2 mm: %d), placed with TRE > 5 mm: %d, refused as ambiguous: %d, "
                "fragments with a pose refused by validation: %d\n",
                placed_all, total_all, within1_all, within2_all, wrong_all, ambiguous_all, validated_all);
    std::printf("template spin images %d, spin-image matching %.3f s per fragment\n", spin_images,
                matching_n > 0 ? matching_s / matching_n : 0.0);
    ambiguous_all = 0;
  }
  return 0;
}
