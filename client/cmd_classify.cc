// fracrecon classify --fractured CT --out OUT [--intact CT] [--series UID]
//   [--intact-series UID] [--all-bones]
// Segments the fractured CT (and the intact one, for training), partitions
// every tibial fragment surface and labels its faces periosteal / fracture /
// articular from CT profiles (engine/classify). Writes the segment stage's
// artifacts plus OUT/classes/<id>.ply (face attribute "class": 0 periosteal,
// 1 fracture, 2 articular; face attribute "patch" in OUT/patches/<id>.ply)
// and OUT/classes.json (schema "fracrecon.classes/v1"). Exit 0 ok, 1 on a
// data error, 2 on a usage error.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "client/commands.h"
#include "engine/classify/classify.h"
#include "engine/io/mesh_io.h"
#include "engine/pipeline/ct_input.h"
#include "engine/pipeline/segment_stage.h"

namespace fracrecon::cli {
namespace {

struct ClassifyArgs {
  std::string fractured;
  std::string intact;
  std::string out;
  std::string series_uid;
  std::string intact_series_uid;
  bool all_bones = false;
};

int RunClassify(const ClassifyArgs& args) {
  auto ct = pipeline::LoadCt(args.fractured, {.series_instance_uid = args.series_uid});
  if (!ct.ok()) {
    std::cerr << "fracrecon classify: " << ct.error().ToString() << "\n";
    return 1;
  }
  const Progress progress([](double f, std::string_view m) {
    if (!m.empty()) spdlog::debug("classify {:3.0f}% {}", 100 * f, m);
  });
  auto seg = pipeline::RunSegmentStage(ct->volume, {}, progress);
  if (!seg.ok()) {
    std::cerr << "fracrecon classify: " << seg.error().ToString() << "\n";
    return 1;
  }
  if (const Status w = pipeline::WriteSegmentStage(
          *seg, ct->volume,
          {.path = args.fractured, .source = ct->source, .series_instance_uid = ct->series_instance_uid}, args.out);
      !w.ok()) {
    std::cerr << "fracrecon classify: " << w.error().ToString() << "\n";
    return 1;
  }
  classify::ClassifyInput input;
  input.fractured_ct = &ct->volume;
  std::vector<const pipeline::RegionSurface*> regions;
  for (const auto& r : seg->regions) {
    if (!args.all_bones && r.region.bone != segment::Bone::kTibia) continue;
    regions.push_back(&r);
    input.fragments.push_back(&r.surface.mesh);
  }
  if (regions.empty()) {
    std::cerr << "fracrecon classify: no tibial fragment was segmented\n";
    return 1;
  }
  // The intact scan, when given, trains the model: its tibia is the largest
  // tibial region of its segmentation.
  std::optional<pipeline::CtInput> intact_ct;
  std::optional<pipeline::SegmentStageResult> intact_seg;
  if (!args.intact.empty()) {
    auto ict = pipeline::LoadCt(args.intact, {.series_instance_uid = args.intact_series_uid});
    if (!ict.ok()) {
      std::cerr << "fracrecon classify: intact: " << ict.error().ToString() << "\n";
      return 1;
    }
    intact_ct = std::move(*ict);
    auto iseg = pipeline::RunSegmentStage(intact_ct->volume);
    if (!iseg.ok()) {
      std::cerr << "fracrecon classify: intact: " << iseg.error().ToString() << "\n";
      return 1;
    }
    intact_seg = std::move(*iseg);
    const pipeline::RegionSurface* tibia = nullptr;
    for (const auto& r : intact_seg->regions) {
      if (r.region.bone == segment::Bone::kTibia && (tibia == nullptr || r.region.voxels > tibia->region.voxels))
        tibia = &r;
    }
    if (tibia != nullptr) {
      input.intact_ct = &intact_ct->volume;
      input.intact_surface = &tibia->surface.mesh;
    } else {
      spdlog::warn("classify: no tibia in the intact scan; training from the fragments only");
    }
  }
  auto result = classify::ClassifyFragments(input, {}, progress);
  if (!result.ok()) {
    std::cerr << "fracrecon classify: " << result.error().ToString() << "\n";
    return 1;
  }
  const std::filesystem::path out(args.out);
  std::error_code ec;
  std::filesystem::create_directories(out / "classes", ec);
  std::filesystem::create_directories(out / "patches", ec);
  nlohmann::json doc;
  doc["schema"] = "fracrecon.classes/v1";
  doc["fractured"] = args.fractured;
  doc["intact"] = args.intact;
  const auto& m = result->model;
  doc["model"] = {
      {"fractured_soft_hu", m.fractured_reference.soft_hu},
      {"fractured_dense_hu", m.fractured_reference.dense_hu},
      {"intact_soft_hu", m.intact_reference.soft_hu},
      {"intact_dense_hu", m.intact_reference.dense_hu},
      {"training_intact", m.training_intact},
      {"training_fragments", m.training_fragments},
      {"training_boxes", m.training_boxes},
      {"notes", m.notes},
  };
  nlohmann::json frags = nlohmann::json::array();
  std::printf("id    patches  periosteal_mm2  fracture_mm2  articular_mm2  total_mm2\n");
  for (size_t i = 0; i < regions.size(); ++i) {
    const auto& fc = result->fragments[i];
    const std::string& id = regions[i]->id;
    std::vector<int> classes(fc.face_class.size());
    for (size_t f = 0; f < classes.size(); ++f) classes[f] = static_cast<int>(fc.face_class[f]);
    if (const Status s = io::WritePly(*input.fragments[i], classes, out / "classes" / (id + ".ply")); !s.ok()) {
      std::cerr << "fracrecon classify: " << s.error().ToString() << "\n";
      return 1;
    }
    io::PlyWriteOptions patch_options;
    patch_options.face_attribute_name = "patch";
    if (const Status s = io::WritePly(*input.fragments[i], fc.face_patch, out / "patches" / (id + ".ply"), patch_options);
        !s.ok()) {
      std::cerr << "fracrecon classify: " << s.error().ToString() << "\n";
      return 1;
    }
    frags.push_back({{"id", id},
                     {"bone", std::string(segment::BoneName(regions[i]->region.bone))},
                     {"patches", fc.patch_count},
                     {"periosteal_mm2", fc.periosteal_mm2},
                     {"fracture_mm2", fc.fracture_mm2},
                     {"articular_mm2", fc.articular_mm2},
                     {"total_mm2", fc.total_mm2},
                     {"classes", "classes/" + id + ".ply"}});
    std::printf("%-5s %7d  %14.0f  %12.0f  %13.0f  %9.0f\n", id.c_str(), fc.patch_count, fc.periosteal_mm2,
                fc.fracture_mm2, fc.articular_mm2, fc.total_mm2);
  }
  doc["fragments"] = frags;
  nlohmann::json timings = nlohmann::json::object();
  for (const auto& [name, s] : result->timings_s) timings[name] = s;
  doc["timings_s"] = timings;
  std::ofstream file(out / "classes.json");
  file << doc.dump(2) << "\n";
  if (!file) {
    std::cerr << "fracrecon classify: cannot write " << (out / "classes.json").string() << "\n";
    return 1;
  }
  std::cout << "wrote " << args.out << "/classes/*.ply, patches/*.ply, classes.json\n";
  return 0;
}

}  // namespace

void AddClassifyCommand(CLI::App& app, CommandContext& context) {
  auto args = std::make_shared<ClassifyArgs>();
  auto* cmd = app.add_subcommand("classify", "segment a fractured CT and label fragment surfaces "
                                             "periosteal / fracture / articular");
  cmd->add_option("--fractured", args->fractured, "fractured-limb CT: DICOM directory or NIfTI file")->required();
  cmd->add_option("--out", args->out, "output directory")->required();
  cmd->add_option("--intact", args->intact, "intact (contralateral) CT for training: DICOM directory or NIfTI");
  cmd->add_option("--series", args->series_uid, "SeriesInstanceUID of the fractured series");
  cmd->add_option("--intact-series", args->intact_series_uid, "SeriesInstanceUID of the intact series");
  cmd->add_flag("--all-bones", args->all_bones, "also classify fibula and talus surfaces");
  cmd->callback([args, &context] { context.exit_code = RunClassify(*args); });
}

}  // namespace fracrecon::cli
