// The segmentation + surface stages as one step with its artifacts:
// labels on the CT grid and one closed surface per region, named by the
// fragment ids of the result contract (ARCHITECTURE §4): F1 the base, the
// other tibial fragments by decreasing volume, then fibula and talus.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "engine/core/mesh.h"
#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/segment/segment.h"
#include "engine/surface/edge_snap.h"
#include "engine/surface/label_surface.h"

namespace fracrecon::pipeline {

struct SegmentStageOptions {
  segment::SegmentOptions segment;
  surface::LabelSurfaceOptions surface;
  // Move each surface onto the CT's half-level edge (sub-voxel; surface/edge_snap.h).
  bool snap_to_edges = true;
  surface::EdgeSnapOptions snap;
};

struct RegionSurface {
  std::string id;  // "F1".."FN"
  segment::SegmentedRegion region;
  surface::LabelSurface surface;
};

struct SegmentStageResult {
  segment::SegmentResult segmentation;
  std::vector<RegionSurface> regions;  // label order
  std::vector<std::pair<std::string, double>> timings_s;
};

Result<SegmentStageResult> RunSegmentStage(const Volume& ct, const SegmentStageOptions& options = {},
                                           const Progress& progress = {});

// Writes OUT/labels.nii.gz, OUT/fragments/<id>.stl and OUT/segment.json
// (schema "fracrecon.segment/v1": per region id, label, bone, base, voxels,
// volume from voxels and from the mesh, area, bounding box in voxels and mm,
// closedness; the scan levels; timings). `input` describes the source.
struct SegmentInputInfo {
  std::string path;
  std::string source;
  std::string series_instance_uid;
};
Status WriteSegmentStage(const SegmentStageResult& result, const Volume& ct, const SegmentInputInfo& input,
                         const std::filesystem::path& out_dir);

}  // namespace fracrecon::pipeline
