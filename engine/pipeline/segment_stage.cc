#include "engine/pipeline/segment_stage.h"

#include <chrono>
#include <fstream>
#include <mutex>

#include <nlohmann/json.hpp>
#include <tbb/parallel_for.h>

#include "engine/io/mesh_io.h"
#include "engine/io/nifti_io.h"

namespace fracrecon::pipeline {
namespace {

using Clock = std::chrono::steady_clock;

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

Result<SegmentStageResult> RunSegmentStage(const Volume& ct, const SegmentStageOptions& options,
                                           const Progress& progress) {
  SegmentStageResult out;
  const auto t0 = Clock::now();
  FRACRECON_ASSIGN_OR_RETURN(out.segmentation, segment::Segment(ct, options.segment, progress.Sub(0.0, 0.6)));
  out.timings_s.emplace_back("segment", std::chrono::duration<double>(Clock::now() - t0).count());

  const auto t1 = Clock::now();
  const auto& regions = out.segmentation.regions;
  std::vector<Result<surface::LabelSurface>> surfaces(regions.size(), MakeError(ErrorCode::kInternal, "not run"));
  const Progress surface_progress = progress.Sub(0.6, 1.0);
  // The surfaces' edges follow the same boundary model as the labels'.
  const EdgeModel edges = segment::EdgeModelOf(
      out.segmentation.levels, options.segment.boundary_level_fraction, options.segment.boundary_thin_cortex);
  tbb::parallel_for(size_t{0}, regions.size(), [&](size_t r) {
    const auto label = static_cast<uint16_t>(regions[r].label);
    surfaces[r] = surface::ExtractLabelSurface(out.segmentation.labels, label, options.surface);
    if (!surfaces[r].ok() || !options.snap_to_edges) return;
    surface::LabelSurface& s = *surfaces[r];
    surface::SnapToEdges(s.mesh, ct, out.segmentation.labels, label, edges, options.snap);
    s.volume_mm3 = SignedVolume(s.mesh);
    s.area_mm2 = SurfaceArea(s.mesh);
  });
  for (size_t r = 0; r < regions.size(); ++r) {
    if (!surfaces[r].ok()) {
      return MakeError(surfaces[r].error().code, "surface of region " + std::to_string(regions[r].label) + ": " +
                                                     surfaces[r].error().message);
    }
    out.regions.push_back({"F" + std::to_string(regions[r].label), regions[r], std::move(surfaces[r]).value()});
  }
  surface_progress.Report(1.0, "surfaces done");
  out.timings_s.emplace_back("surface", std::chrono::duration<double>(Clock::now() - t1).count());
  return out;
}

Status WriteSegmentStage(const SegmentStageResult& result, const Volume& ct, const SegmentInputInfo& input,
                         const std::filesystem::path& out_dir) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir / "fragments", ec);
  if (ec) return MakeError(ErrorCode::kIo, (out_dir / "fragments").string() + ": " + ec.message());
  FRACRECON_RETURN_IF_ERROR(io::WriteLabelVolumeNifti(result.segmentation.labels, out_dir / "labels.nii.gz"));

  nlohmann::json regions = nlohmann::json::array();
  for (const RegionSurface& r : result.regions) {
    FRACRECON_RETURN_IF_ERROR(io::WriteStl(r.surface.mesh, out_dir / "fragments" / (r.id + ".stl")));
    const ImageGeometry& g = ct.geometry;
    const auto& lo = r.region.bbox_min;
    const auto& hi = r.region.bbox_max;
    regions.push_back({
        {"id", r.id},
        {"label", r.region.label},
        {"bone", std::string(segment::BoneName(r.region.bone))},
        {"base", r.region.base},
        {"voxels", r.region.voxels},
        {"volume_mm3", r.region.volume_mm3},
        {"mesh_volume_mm3", r.surface.volume_mm3},
        {"area_mm2", r.surface.area_mm2},
        {"centroid_mm", Vec(r.region.centroid_mm)},
        {"bbox_voxels", {{"min", {lo[0], lo[1], lo[2]}}, {"max", {hi[0], hi[1], hi[2]}}}},
        {"bbox_mm",
         {{"min", Vec(g.IndexToWorld(Eigen::Vector3d(lo[0], lo[1], lo[2])).cwiseMin(
                      g.IndexToWorld(Eigen::Vector3d(hi[0], hi[1], hi[2]))))},
          {"max", Vec(g.IndexToWorld(Eigen::Vector3d(lo[0], lo[1], lo[2])).cwiseMax(
                      g.IndexToWorld(Eigen::Vector3d(hi[0], hi[1], hi[2]))))}}},
        {"surface", "fragments/" + r.id + ".stl"},
        {"closed", r.surface.closed},
        {"surface_components", r.surface.components},
    });
  }
  // What the merge step judged (segment.h RegionContact): where two grown
  // regions met and why they were merged or kept apart.
  nlohmann::json contacts = nlohmann::json::array();
  for (const segment::RegionContact& c : result.segmentation.contacts) {
    contacts.push_back({
        {"volumes_mm3", {c.volume_mm3[0], c.volume_mm3[1]}},
        {"centre_mm", Vec(c.centre_mm)},
        {"faces", c.faces},
        {"ratio", c.ratio},
        {"mean_hu", c.mean_hu},
        {"density_bound_hu", c.dense_hu},
        {"gap_share", c.gap_share},
        {"depth_mm", c.depth_mm},
        {"shallower_depth_mm", c.shallower_depth_mm},
        {"outcome", std::string(segment::OutcomeName(c.outcome))},
    });
  }
  nlohmann::json timings = nlohmann::json::object();
  for (const auto& [name, s] : result.segmentation.timings_s) timings["segment." + name] = s;
  for (const auto& [name, s] : result.timings_s) timings[name] = s;
  const auto& levels = result.segmentation.levels;
  const nlohmann::json doc = {
      {"schema", "fracrecon.segment/v1"},
      {"input",
       {{"path", input.path},
        {"source", input.source},
        {"series_instance_uid", input.series_instance_uid},
        {"dimensions", {ct.geometry.size.x(), ct.geometry.size.y(), ct.geometry.size.z()}},
        {"spacing_mm", Vec(ct.geometry.spacing_mm)}}},
      {"levels_hu",
       {{"soft_tissue", levels.soft_tissue_hu},
        {"soft_tissue_sigma", levels.soft_tissue_sigma_hu},
        {"bone_threshold", levels.bone_threshold_hu},
        {"cortical_threshold", levels.cortical_threshold_hu},
        {"dense_cortex", levels.dense_cortex_hu},
        {"masked_background", levels.masked_background}}},
      {"seeds", result.segmentation.seeds},
      {"merges", result.segmentation.merges},
      {"contacts", contacts},
      {"neck_cuts", result.segmentation.neck_cuts},
      {"shaft_cuts", result.segmentation.shaft_cuts},
      {"dropped_specks", result.segmentation.dropped_specks},
      {"warnings", result.segmentation.warnings},
      {"fragments", regions},
      {"labels", "labels.nii.gz"},
      {"timings_s", timings},
  };
  std::ofstream out(out_dir / "segment.json");
  out << doc.dump(2) << "\n";
  if (!out) return MakeError(ErrorCode::kIo, (out_dir / "segment.json").string() + ": write failed");
  return {};
}

}  // namespace fracrecon::pipeline
