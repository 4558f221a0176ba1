#include "engine/analyze/result_directory.h"

#include <map>
#include <system_error>

#include "engine/analyze/report.h"
#include "engine/io/mesh_io.h"

namespace fracrecon::analyze {

Status WriteResultDirectory(const AnalyzeInput& input, const io::ReconstructionResult& result,
                            const std::filesystem::path& out_dir, const ResultDirectoryOptions& options) {
  std::map<std::string, const Mesh*> mesh_of;
  for (const AnalyzeFragment& f : input.fragments) mesh_of[f.id] = f.mesh;
  std::error_code ec;
  for (const char* sub : {"fragments", "reduced"}) {
    std::filesystem::create_directories(out_dir / sub, ec);
    if (ec) return MakeError(ErrorCode::kIo, (out_dir / sub).string() + ": cannot create: " + ec.message());
  }
  for (const io::ResultFragment& f : result.fragments) {
    const auto it = mesh_of.find(f.id);
    if (it == mesh_of.end() || it->second == nullptr) {
      return MakeError(ErrorCode::kInvalidArgument, "analyze: no mesh for result fragment " + f.id);
    }
    FRACRECON_RETURN_IF_ERROR(io::WriteStl(*it->second, out_dir / f.surface));
    FRACRECON_RETURN_IF_ERROR(
        io::WriteStl(Transformed(*it->second, f.transform), out_dir / f.reduced_surface));
  }
  if (input.solve != nullptr && input.solve->template_result.mesh.TriangleCount() > 0) {
    FRACRECON_RETURN_IF_ERROR(io::WriteStl(input.solve->template_result.mesh, out_dir / "template.stl"));
  }
  FRACRECON_RETURN_IF_ERROR(io::WriteResult(result, out_dir / "result.json"));
  if (options.write_report) {
    ReportInput report = MakeReportInput(input, result, options.title);
    report.warnings.insert(report.warnings.begin(), options.extra_warnings.begin(), options.extra_warnings.end());
    FRACRECON_RETURN_IF_ERROR(WriteReport(report, out_dir / "report.html"));
  }
  return {};
}

}  // namespace fracrecon::analyze
