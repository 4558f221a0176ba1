// Writes the analysis part of the result directory (ARCHITECTURE §4):
// OUT/result.json, OUT/fragments/<id>.stl, OUT/reduced/<id>.stl,
// OUT/template.stl and OUT/report.html. labels.nii.gz comes from the
// segmentation and is the pipeline's to write.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "engine/analyze/analyze.h"
#include "engine/core/result.h"
#include "engine/io/result_io.h"

namespace fracrecon::analyze {

struct ResultDirectoryOptions {
  std::string title = "fracrecon reconstruction";  // report.html's title
  bool write_report = true;
  // Shown first among the report's warnings (e.g. from ingest and segmentation).
  std::vector<std::string> extra_warnings = {};
};

// `result` is Analyze(input); every fragment of it needs its mesh in
// `input` (matched by id). Surfaces go to the paths the result names; the
// reduced one is the mesh moved by the fragment's transform. template.stl is
// written when input.solve has a template mesh. Creates out_dir and its
// subfolders; kInvalidArgument for a fragment without a mesh, kIo for files
// that cannot be written.
Status WriteResultDirectory(const AnalyzeInput& input, const io::ReconstructionResult& result,
                            const std::filesystem::path& out_dir, const ResultDirectoryOptions& options = {});

}  // namespace fracrecon::analyze
