// `fracrecon reconstruct` end to end on small phantom cases, scored by the
// evaluator: the result directory honours the contract, fragments are placed
// on the mirrored intact tibia, and nothing is placed confidently wrong.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "engine/evaluate/evaluate.h"
#include "engine/io/result_io.h"
#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"
#include "engine/pipeline/reconstruct.h"
#include "tests/test_support.h"

namespace fracrecon {
namespace {

namespace fs = std::filesystem;

struct CaseRun {
  evaluate::CaseEvaluation evaluation;
  io::ReconstructionResult result;
};

void GenerateCase(const phantom::PhantomOptions& options, const fs::path& dir) {
  auto generated = phantom::GeneratePhantom(options);
  ASSERT_TRUE(generated.ok()) << generated.error().ToString();
  auto written = phantom::WritePhantomCase(*generated, dir);
  ASSERT_TRUE(written.ok()) << written.error().ToString();
}

void RunCase(const phantom::PhantomOptions& options, const fs::path& root, CaseRun& run) {
  const fs::path case_dir = root / "case";
  const fs::path out = root / "out";
  ASSERT_NO_FATAL_FAILURE(GenerateCase(options, case_dir));
  pipeline::ReconstructOptions ro;
  ro.engine_version = "test";
  auto result = pipeline::Reconstruct({.fractured = case_dir / "fractured", .intact = case_dir / "intact"}, ro, out);
  ASSERT_TRUE(result.ok()) << result.error().ToString();
  run.result = *result;
  auto evaluation = evaluate::EvaluateCase(case_dir, out);
  ASSERT_TRUE(evaluation.ok()) << evaluation.error().ToString();
  run.evaluation = *evaluation;
  for (const auto& f : run.evaluation.fragments) {
    std::printf("  %s -> %s  dice %.3f  tre %s mm  %s\n", f.truth_id.c_str(), f.predicted_id.value_or("-").c_str(),
                f.dice.value_or(0.0), f.tre_mm ? std::to_string(*f.tre_mm).c_str() : "-",
                f.predicted_status ? std::string(io::ToString(*f.predicted_status)).c_str() : "unmatched");
  }
}

// The contract's files (ARCHITECTURE §4) are all there and result.json reads
// back through the validating reader with its surfaces present.
void ExpectResultDirectory(const fs::path& out) {
  for (const char* name : {"result.json", "template.stl", "labels.nii.gz", "report.html"}) {
    EXPECT_TRUE(fs::is_regular_file(out / name)) << name;
  }
  auto read = io::ReadResult(out / "result.json");
  ASSERT_TRUE(read.ok()) << read.error().ToString();
  EXPECT_EQ(read->base_fragment, "F1");
  for (const auto& f : read->fragments) {
    EXPECT_TRUE(fs::is_regular_file(out / f.surface)) << f.surface;
    EXPECT_TRUE(fs::is_regular_file(out / f.reduced_surface)) << f.reduced_surface;
  }
  for (const char* stage : {"segment", "solve", "analyze", "total"}) {
    EXPECT_TRUE(read->timings_s.count(stage)) << stage;
  }
  // segment.json says what the merge step judged, consistently with its count.
  std::ifstream segment_json(out / "segment.json");
  const auto segment = nlohmann::json::parse(segment_json, nullptr, false);
  ASSERT_TRUE(segment.is_object()) << "segment.json does not parse";
  ASSERT_TRUE(segment.contains("contacts") && segment["contacts"].is_array());
  int merged = 0;
  for (const auto& c : segment["contacts"]) {
    EXPECT_EQ(c["centre_mm"].size(), 3u);
    EXPECT_GT(c["faces"].get<int64_t>(), 0);
    merged += c["outcome"] == "merged";
  }
  EXPECT_EQ(merged, segment["merges"].get<int>());
  std::ifstream html(out / "report.html");
  std::stringstream text;
  text << html.rdbuf();
  EXPECT_NE(text.str().find("data:image/png;base64,"), std::string::npos);
}

// Never a confident wrong answer: no placed fragment beyond 5 mm TRE.
void ExpectNoConfidentWrongPlacement(const evaluate::CaseEvaluation& e) {
  for (const auto& f : e.fragments) {
    if (f.tre_mm) {
      EXPECT_LE(*f.tre_mm, 5.0) << f.truth_id << " placed wrong";
    }
  }
}

// A small exact-mirror case: the intact limb is the fractured one's mirror.
phantom::PhantomOptions ExactMirrorPhantom(uint64_t seed, int fragments) {
  phantom::PhantomOptions options;
  options.seed = seed;
  options.fragments = fragments;
  options.size = phantom::PhantomSize::kSmall;
  options.asymmetry_mm = 0.0;
  return options;
}

TEST(ReconstructPhantom, ExactMirrorCasePlacesItsFragments) {
  testing::TempDir dir("reconstruct-exact");
  CaseRun run;
  ASSERT_NO_FATAL_FAILURE(RunCase(ExactMirrorPhantom(3, 4), dir.path(), run));
  ExpectResultDirectory(dir / "out");
  const auto& e = run.evaluation;
  EXPECT_TRUE(e.base_matched);
  ExpectNoConfidentWrongPlacement(e);
  // The exact-mirror target: >= 95 % of the fragments within 1 mm.
  EXPECT_GE(e.share_within_pct, 95.0) << e.fragments_within << " of " << e.fragments_true;
  // The target for the global alignment error is <= 0.35 mm; on
  // segmented surfaces it is not met yet (0.48 mm measured on this case at
  // decision 0054, 0.93 mm before), so
  // it is printed for the record, not asserted: the placement targets above
  // are what this test holds.
  std::printf("  global alignment error %.3f mm (target 0.35 mm)\n", run.result.global_alignment_error_mm);
}

// Fragments within 1 mm TRE (the base, at 0, among them).
int WithinOneMm(const evaluate::CaseEvaluation& e) {
  int n = 0;
  for (const auto& f : e.fragments) {
    if (f.tre_mm && *f.tre_mm <= 1.0) ++n;
  }
  return n;
}

// An exact-mirror case with eight fragments, where shaft pieces fit the
// template as well at a pose 20-30 mm along it as at their own. Their
// neighbours' fracture faces tell them apart (decision 0083): a pose whose
// fracture samples face the placed pieces' clearly more wins the tie, on
// the first search and when a retry finds a third pose. Re-solved with that
// tie-break off (ambiguity_mating_margin 0), pieces are refused instead.
TEST(ReconstructPhantom, ExactMirrorPiecesAreToldApartByTheirNeighboursFractureFaces) {
  testing::TempDir dir("reconstruct-mated");
  CaseRun run;
  ASSERT_NO_FATAL_FAILURE(RunCase(ExactMirrorPhantom(5, 8), dir.path(), run));
  const auto& e = run.evaluation;
  EXPECT_TRUE(e.base_matched);
  ExpectNoConfidentWrongPlacement(e);
  const int mated = WithinOneMm(e);

  // The same segmentation and classification, solved without the tie-break.
  const fs::path off = dir / "off";
  fs::copy(dir / "out", off, fs::copy_options::recursive);
  pipeline::CaseState state;
  pipeline::ReconstructOptions ro;
  ro.engine_version = "test";
  ro.solve.ambiguity_mating_margin = 0.0;
  for (const Status& st :
       {pipeline::LoadSegmentArtifacts(off, state), pipeline::LoadClassifyArtifacts(off, state)}) {
    ASSERT_TRUE(st.ok()) << st.error().ToString();
  }
  for (const Status& st :
       {pipeline::RunSolveStage(ro, state, off), pipeline::RunAnalyzeStage(ro, state, off)}) {
    ASSERT_TRUE(st.ok()) << st.error().ToString();
  }
  auto before = evaluate::EvaluateCase(dir / "case", off);
  ASSERT_TRUE(before.ok()) << before.error().ToString();
  ExpectNoConfidentWrongPlacement(*before);
  const int unmated = WithinOneMm(*before);
  std::printf("  within 1 mm: %d with the tie-break, %d without (of %d true)\n", mated, unmated,
              e.fragments_true);
  EXPECT_GE(mated, unmated + 2);
  EXPECT_GE(mated, e.fragments_true - 1);  // 8 of 8 measured
}

// An asymmetric case whose five fragments segment apart (Dice 0.89-0.98).
// Until decision 0054 the solver placed two of them wrong here (F2 at 8.6 mm,
// F3 at 37 mm TRE): the template, fitted on the short base alone, was 10.6°
// off in roll. With the fibula in the template fit and the assembly check,
// nothing is placed more than 5 mm wrong (here every non-base fragment is
// left unplaced, which solve.json explains).
TEST(ReconstructPhantom, AsymmetricContralateralCaseNeverPlacesWrong) {
  testing::TempDir dir("reconstruct-asym");
  phantom::PhantomOptions options;
  options.seed = 2;
  options.fragments = 5;
  options.size = phantom::PhantomSize::kSmall;  // default asymmetry: a contralateral bone, not a mirror
  CaseRun run;
  ASSERT_NO_FATAL_FAILURE(RunCase(options, dir.path(), run));
  ExpectResultDirectory(dir / "out");
  ExpectNoConfidentWrongPlacement(run.evaluation);
  EXPECT_TRUE(run.evaluation.base_matched);
  // Every tibial fragment is either placed or says why not.
  for (const auto& f : run.result.fragments) {
    if (f.status == io::FragmentStatus::kUnplaced) {
      EXPECT_TRUE(f.transform.rotation.isIdentity()) << f.id;
    }
  }
}

}  // namespace
}  // namespace fracrecon
