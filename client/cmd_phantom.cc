// fracrecon phantom --out DIR --seed N [--fragments K] [--missing N]
//   [--anatomy DIR] [--asymmetry MM] [--size clinical|small] [--roughness MM] [--fracture-gap MM]
//   [--max-translation MM] [--max-rotation DEG] [--noise HU] [--psf MM] [--hu-offset HU]
// Generates a synthetic comminuted distal-tibia fracture case with known truth
// (engine/phantom/README.md) and prints a per-fragment summary. Exit 0 when
// written, 1 on a data error (message on stderr), 2 on a usage error.
#include <cstdio>
#include <iostream>
#include <map>
#include <string>

#include "client/commands.h"
#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"

namespace fracrecon::cli {

namespace {

struct PhantomArgs {
  std::string out;
  uint64_t seed = 1;
  int fragments = 5;
  int missing = 0;
  std::string anatomy;
  double asymmetry_mm = -1.0;  // < 0: the default for the anatomy
  std::string size = "clinical";
  double roughness_mm = 1.5;
  double fracture_gap_mm = 0.5;
  double max_translation_mm = 40.0;
  double max_rotation_deg = 180.0;
  double noise_hu = 25.0;
  double psf_mm = 0.6;
  double hu_offset = 0.0;
  int slices = 0;
  double intact_voxel_scale = 1.0;
};

}  // namespace

void AddPhantomCommand(CLI::App& app, CommandContext& context) {
  auto args = std::make_shared<PhantomArgs>();
  auto* cmd = app.add_subcommand("phantom", "generate a synthetic pilon-fracture case with ground truth");
  cmd->add_option("--out", args->out, "case directory to write")->required();
  cmd->add_option("--seed", args->seed, "random seed (same seed, same case)")->required();
  cmd->add_option("--fragments", args->fragments, "tibial fragments including the base (3..15)")
      ->capture_default_str()
      ->check(CLI::Range(3, phantom::kMaxPhantomFragments));
  cmd->add_option("--missing", args->missing, "smallest fragments left out of the fractured CT (0..K-2)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--anatomy", args->anatomy,
                  "directory of real bone meshes (Denver VHF_surfaces or BMF layout); default: parametric")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--asymmetry", args->asymmetry_mm,
                  "extra contralateral shape difference, RMS mm (0..5; default 1 parametric, 0 real meshes)");
  cmd->add_option("--size", args->size, "clinical (512x512x250, 0.4x0.4x0.8 mm) or small (256x256x120, CI)")
      ->capture_default_str()
      ->check(CLI::IsMember({"clinical", "small"}));
  cmd->add_option("--roughness", args->roughness_mm, "fracture surface roughness, mm (0..3)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 3.0));
  cmd->add_option("--fracture-gap", args->fracture_gap_mm,
                  "width of the lucent line of every cut, mm (0..2; 0 = undisplaced fragments look intact)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 2.0));
  cmd->add_option("--max-translation", args->max_translation_mm, "largest fragment translation, mm (0..60)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 60.0));
  cmd->add_option("--max-rotation", args->max_rotation_deg, "largest fragment rotation, degrees (0..180)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 180.0));
  cmd->add_option("--noise", args->noise_hu, "CT noise sigma after blur, HU")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 200.0));
  cmd->add_option("--psf", args->psf_mm, "Gaussian point-spread sigma, mm")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 3.0));
  cmd->add_option("--hu-offset", args->hu_offset, "scanner calibration offset added to every voxel, HU")
      ->capture_default_str()
      ->check(CLI::Range(-500.0, 500.0));
  cmd->add_option(
         "--slices", args->slices,
         "fractured CT slice count (16..1000; default: the size's); the slice spacing is scaled so the "
         "scan covers the same length of the leg")
      ->check(CLI::Range(16, 1000));
  cmd->add_option(
         "--intact-voxel-scale", args->intact_voxel_scale,
         "intact CT voxel size times this, same field of view (0.4..2; < 1 = finer, a denser template)")
      ->capture_default_str()
      ->check(CLI::Range(0.4, 2.0));
  cmd->callback([args, &context] {
    phantom::PhantomOptions options;
    options.seed = args->seed;
    options.fragments = args->fragments;
    options.missing = args->missing;
    options.anatomy_dir = args->anatomy;
    if (args->asymmetry_mm >= 0.0) options.asymmetry_mm = args->asymmetry_mm;
    options.size = args->size == "small" ? phantom::PhantomSize::kSmall : phantom::PhantomSize::kClinical;
    options.roughness_mm = args->roughness_mm;
    options.fracture_gap_mm = args->fracture_gap_mm;
    options.max_translation_mm = args->max_translation_mm;
    options.max_rotation_deg = args->max_rotation_deg;
    options.appearance.noise_sigma_hu = args->noise_hu;
    options.appearance.psf_sigma_mm = args->psf_mm;
    options.appearance.hu_offset_hu = args->hu_offset;
    options.fractured_slices = args->slices;
    options.intact_voxel_scale = args->intact_voxel_scale;
    auto generated = phantom::GeneratePhantom(options);
    if (!generated.ok()) {
      std::cerr << "fracrecon phantom: " << generated.error().ToString() << "\n";
      context.exit_code = generated.error().code == ErrorCode::kInvalidArgument ? 2 : 1;
      return;
    }
    const auto written = phantom::WritePhantomCase(*generated, args->out);
    if (!written.ok()) {
      std::cerr << "fracrecon phantom: " << written.error().ToString() << "\n";
      context.exit_code = 1;
      return;
    }
    const io::CaseTruth& truth = generated->truth;
    std::printf("phantom case %s (seed %llu, anatomy %s)\n", args->out.c_str(),
                static_cast<unsigned long long>(truth.seed), truth.anatomy.c_str());
    std::printf("  fractured: %d x %d x %d at %.3f x %.3f x %.3f mm, %d files\n",
                truth.fractured.dimensions[0], truth.fractured.dimensions[1], truth.fractured.dimensions[2],
                truth.fractured.spacing_mm.x(), truth.fractured.spacing_mm.y(),
                truth.fractured.spacing_mm.z(), written->fractured_files);
    std::printf("  intact:    %d x %d x %d at %.3f x %.3f x %.3f mm, %d files\n", truth.intact.dimensions[0],
                truth.intact.dimensions[1], truth.intact.dimensions[2], truth.intact.spacing_mm.x(),
                truth.intact.spacing_mm.y(), truth.intact.spacing_mm.z(), written->intact_files);
    std::printf("  %-4s %5s %-11s %10s %9s %9s %9s %8s %8s %s\n", "id", "label", "motion", "volume_mm3",
                "fract_mm2", "artic_mm2", "displ_mm", "rot_deg", "touching", "");
    for (size_t f = 0; f < truth.fragments.size(); ++f) {
      const io::TruthFragment& t = truth.fragments[f];
      std::printf("  %-4s %5d %-11s %10.0f %9.0f %9.0f %9.2f %8.1f %8s %s\n", t.id.c_str(), t.label,
                  generated->motion_class[f].c_str(), t.volume_mm3, t.area.fracture_mm2, t.area.articular_mm2,
                  t.displacement_mm, t.rotation_angle_deg, t.touching ? "yes" : "no",
                  t.missing ? "MISSING" : "");
    }
    double total = 0.0;
    for (const auto& s : generated->timings) total += s.seconds;
    for (const auto& s : written->timings) total += s.seconds;
    std::printf("  generated and written in %.1f s\n", total);
    context.exit_code = 0;
  });
}

}  // namespace fracrecon::cli
