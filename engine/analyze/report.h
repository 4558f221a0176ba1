// report.html: a self-contained page (no network: inline CSS, inline SVG
// charts, PNG pictures as data: URIs) from which a person understands a case
// without reading result.json: case summary, warnings, the per-fragment
// table, pictures before and after reduction (fragments coloured) and of the
// surface classes (periosteal red, fracture green, articular blue) from three
// viewpoints (anterior, medial, inferior), alignment-error histograms, timings and inputs.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "engine/analyze/analyze.h"
#include "engine/core/mesh.h"
#include "engine/core/result.h"
#include "engine/core/surface_class.h"
#include "engine/io/result_io.h"

namespace fracrecon::analyze {

struct ReportMesh {
  std::string id;                        // a fragment id of the result
  const Mesh* mesh = nullptr;            // fractured position, LPS mm
  std::vector<SurfaceClass> face_class;  // #F, or empty (drawn grey in the class pictures)
};

struct ReportInput {
  const io::ReconstructionResult* result = nullptr;  // required
  // Surfaces by fragment id; fragments without one are left out of the
  // pictures (and the page says so).
  std::vector<ReportMesh> meshes;
  const Mesh* template_mesh = nullptr;  // mirrored intact tibia in the fractured frame, or null
  std::string title = "fracrecon reconstruction";
  std::vector<std::string> warnings;                // shown at the top, one item each
  std::map<std::string, std::string> why_unplaced;  // by fragment id
  // The poses (fractured -> reduced) an unplaced fragment was torn between
  // (FragmentSolveResult::candidate_transforms), by fragment id: each is
  // drawn among the placed pieces, so a person can tell which is right.
  std::map<std::string, std::vector<RigidTransform>> candidate_poses;
  std::optional<double> template_residual_mm;  // template registration residual (mean, base outer surface)
  std::optional<bool> template_passed;         // whether the template passed its staged test
  int image_size_px = 320;                     // each picture is square; 64..2048
};

// The report's inputs from what Analyze used and produced: meshes and
// classes, template, why-unplaced reasons, template residual, and warnings
// (unplaced fragments and why, bones outside the puzzle, unclassified
// fragments, a template that failed its staged test or whose pose is
// ambiguous, global alignment that did not run). Points into `input` and `result`, which must outlive it.
ReportInput MakeReportInput(const AnalyzeInput& input, const io::ReconstructionResult& result,
                            std::string title = "fracrecon reconstruction");

// The page as text. kInvalidArgument without a result, for a mesh whose id
// is not in the result or whose face_class has the wrong size.
Result<std::string> FormatReportHtml(const ReportInput& input);
// Writes FormatReportHtml to html_path (through a temporary file and a
// rename); kIo when it cannot be written.
Status WriteReport(const ReportInput& input, const std::filesystem::path& html_path);

}  // namespace fracrecon::analyze
