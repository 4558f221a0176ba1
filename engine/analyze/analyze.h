// The analysis stage: per-fragment measures and case severity from the
// solved puzzle, as the result contract's model (io::ReconstructionResult,
// ../shared/design/result.schema.json). See docs/decisions/0040-analyze-*.md
// for the metric definitions and why they are these.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "engine/core/mesh.h"
#include "engine/core/result.h"
#include "engine/core/surface_class.h"
#include "engine/io/result_io.h"
#include "engine/solve/solve.h"

namespace fracrecon::analyze {

struct AnalyzeFragment {
  std::string id;  // "F1".. (F1 the base), ^F[0-9]+$
  int label = 0;   // value in labels.nii.gz, >= 1
  io::FragmentBone bone = io::FragmentBone::kTibia;
  const Mesh* mesh = nullptr;            // fractured position, LPS mm, closed; required
  std::vector<SurfaceClass> face_class;  // #F entries, or empty when unclassified
  // Null for bones outside the puzzle (fibula, talus): reported unplaced with
  // the identity transform (see UnplacedReason).
  const solve::FragmentSolveResult* solve = nullptr;
};

struct AnalyzeInput {
  std::vector<AnalyzeFragment> fragments;     // written in this order
  const solve::SolveResult* solve = nullptr;  // required (global error, template residual)
  std::optional<io::ResultInputs> inputs;
  // Wall seconds per stage; Analyze adds "analyze" (its own time) and "total"
  // (the sum of all stages) when absent. Each >= 0.
  std::map<std::string, double> timings_s;
  std::string engine_version;  // omitted from the result when empty
};

struct AnalyzeOptions {
  // Alignment-error histogram on |point-to-plane| of the outer vertices:
  // bins of histogram_bin_width_mm from 0 to histogram_max_mm, then one
  // overflow bin [histogram_max_mm, max(histogram_max_mm + width, max |d|)].
  // Bins are [a, b) except the last, which is closed. width > 0, max > 0.
  double histogram_bin_width_mm = 0.25;
  double histogram_max_mm = 3.0;
};

// The histogram's bin edges for `max_abs_mm` (the largest |distance|).
std::vector<double> HistogramEdges(const AnalyzeOptions& options, double max_abs_mm);
// Counts of |values| in the bins of `edges` (edges.size() - 1 counts).
std::vector<int64_t> HistogramCounts(const Eigen::VectorXd& values, const std::vector<double>& edges);

// Areas by class (total = sum over all faces; the classes stay 0 when
// face_class is empty). kInvalidArgument when face_class has the wrong size.
Result<io::FragmentAreas> ClassAreas(const Mesh& mesh, const std::vector<SurfaceClass>& face_class);

// Why a fragment is unplaced, for the report: the solver's reason, for a
// bone outside the puzzle a sentence naming the bone, for a tibial fragment
// without a solve result "not given to the solver". Empty when placed/base.
std::string UnplacedReason(const AnalyzeFragment& fragment);

// Builds the validated result model. kInvalidArgument for a missing mesh or
// solve result, a face_class of the wrong size, not exactly one base
// fragment, no tibial fragment, or anything io::FormatResultJson rejects.
Result<io::ReconstructionResult> Analyze(const AnalyzeInput& input, const AnalyzeOptions& options = {});

}  // namespace fracrecon::analyze
