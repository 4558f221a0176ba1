// Synthetic comminuted distal-tibia (pilon) fracture cases with known truth
// (ARCHITECTURE §5): a fractured right leg and an intact left leg as CT
// volumes, the fragments' true transforms, volumes, class areas and surfaces,
// and the fragment labels on the fractured grid.
//
//   anatomy (parametric or meshes) -> fracture partition -> placement ->
//   truth surfaces -> scan planning -> CT rendering (both legs) -> truth
//
// GeneratePhantom works in memory; WritePhantomCase (case_writer.h) writes the
// case directory. Deterministic for PhantomOptions: every random draw comes
// from std::mt19937_64 streams seeded from options.seed and the step name, and
// per-voxel noise is hashed from indices, so threads do not change results.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/core/mesh.h"
#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/core/volume.h"
#include "engine/io/truth_io.h"
#include "engine/phantom/anatomy.h"
#include "engine/phantom/ct_render.h"
#include "engine/phantom/fracture_partition.h"
#include "engine/phantom/fragment_placement.h"
#include "engine/phantom/scan_geometry.h"

namespace fracrecon::phantom {

enum class PhantomSize {
  kClinical,  // 512 x 512 x 250 at 0.4 x 0.4 x 0.8 mm (fractured), 0.4 mm anatomy
  kSmall,     // 256 x 256 x 120 at 0.8 x 0.8 x 1.0 mm (fractured), 0.6 mm anatomy: for CI
};

// Defaults of one size; the fields of PhantomOptions that are left unset.
struct SizePreset {
  double anatomy_spacing_mm;
  ScanOptions fractured_scan;
  ScanOptions intact_scan;
  double min_fragment_mm3;
};
SizePreset PresetFor(PhantomSize size);

struct PhantomOptions {
  uint64_t seed = 1;
  int fragments = 5;                  // K tibial fragments including the base, 3..kMaxPhantomFragments (15)
  int missing = 0;                    // the N smallest non-base fragments left out, 0..K-2
  std::filesystem::path anatomy_dir;  // real bone meshes (mesh_anatomy.h); empty = parametric
  // Extra contralateral shape difference (RMS mm, 0..5). Unset: 1.0 for the
  // parametric model, 0 for real meshes (which bring their own).
  std::optional<double> asymmetry_mm;
  PhantomSize size = PhantomSize::kClinical;
  double roughness_mm = 1.5;         // fracture surface roughness, 0..3
  // Width of the lucent line of every cut (mm, 0..2): blood and soft tissue
  // in the crack, before partial volume and the point-spread blur. A real
  // fracture shows one even when undisplaced; 0 renders undisplaced
  // fragments as intact bone (the phantom before decision 0006's update).
  double fracture_gap_mm = 0.5;
  double max_translation_mm = 40.0;  // 0..60
  double max_rotation_deg = 180.0;   // 0..180
  // Overrides of the size preset (0 / unset = preset).
  double anatomy_spacing_mm = 0.0;
  std::optional<ScanOptions> fractured_scan;
  std::optional<ScanOptions> intact_scan;
  double min_fragment_mm3 = 0.0;
  // Fractured scan slice count (0 = the scan's own): the slice spacing is
  // scaled so that the scan covers the same length of the leg, i.e. only the
  // volume's size changes, not what it holds (issue 7's pipeline-time sweep).
  // 16..1000.
  int fractured_slices = 0;
  // Intact scan voxel scale (1 = the scan's own): pixel and slice spacing
  // times this, matrix and slice count divided by it, so the same field of
  // view is sampled more finely (< 1) or coarsely. The intact tibia becomes
  // the template, so this sets the template's point count (issue 7's
  // template-size sweep). 0.4..2.
  double intact_voxel_scale = 1.0;
  CtAppearance appearance;  // noise_seed is derived from seed
};

struct StepTiming {
  std::string step;
  double seconds = 0.0;
};

// One tibial fragment's true surface.
struct TruthSurface {
  std::string id;               // "F1".."FK"
  Mesh fractured;               // fractured position (reduced position for a missing one), LPS mm
  Mesh reduced;                 // anatomic position
  std::vector<int> face_class;  // per face: 0 periosteal, 1 fracture, 2 articular
};

struct PhantomCase {
  io::CaseTruth truth;
  Volume fractured_ct;
  Volume intact_ct;
  LabelVolume fractured_labels;         // on the fractured grid; labels as in truth
  std::vector<TruthSurface> fragments;  // F-order
  Mesh fibula, talus;                   // fractured frame (unmoved)
  // What the case was cut from, for tests and inspection.
  std::shared_ptr<const Anatomy> anatomy;
  std::shared_ptr<const FracturePartition> partition;
  std::vector<int> partition_index;         // partition fragment of each F-order fragment
  std::vector<std::string> motion_class;    // F-order
  RigidTransform intact_pose;               // intact leg body frame -> intact scanner frame
  LimbOutline fractured_limb, intact_limb;  // soft-tissue outlines used for rendering
  std::vector<StepTiming> timings;
};

// Errors: kInvalidArgument for options out of range; kNotFound / kFormat from
// the anatomy directory; kInconsistent when the fracture cannot be drawn;
// kCancelled.
Result<PhantomCase> GeneratePhantom(const PhantomOptions& options, const Progress& progress = {});

// "F1".."FK".
std::string FragmentId(int index_from_zero);

// A deterministic DICOM UID under the 2.25 root for (seed, what), e.g. what =
// "study", "series-fractured", "frame-intact".
std::string PhantomUid(uint64_t seed, std::string_view what);

}  // namespace fracrecon::phantom
