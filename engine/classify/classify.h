// Periosteal / fracture / articular classification of fragment surfaces from
// CT intensity profiles along inward normals (Thomas et al. 2011), with a
// model trained on the scan itself:
//
//   per fragment: partition (ridge walking) -> profiles -> features
//   training: intact tibia (periosteal, distal joint face articular) +
//             fragments' obviously cortical / cancellous faces + user boxes
//   Gaussian class model -> per-face log-posteriors -> neighbour smoothing ->
//   patch vote -> user patch overrides -> areas
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "engine/classify/field_of_view.h"
#include "engine/classify/gaussian_class_model.h"
#include "engine/classify/intensity_profile.h"
#include "engine/classify/label_regularization.h"
#include "engine/classify/training_labels.h"
#include "engine/core/mesh.h"
#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/core/surface_class.h"
#include "engine/core/volume.h"
#include "engine/partition/partition.h"

namespace fracrecon::classify {

// A user's correction: fragment `fragment` (index into ClassifyInput::fragments),
// patch `patch` (index into FragmentClasses::face_patch values) is `label`.
struct PatchOverride {
  int fragment = 0;
  int patch = 0;
  SurfaceClass label = SurfaceClass::kPeriosteal;
};

struct ClassifyInput {
  const Volume* fractured_ct = nullptr;  // required: the CT the fragment surfaces came from
  std::vector<const Mesh*> fragments;    // fragment surfaces, LPS mm, closed, outward normals
  const Volume* intact_ct = nullptr;     // optional training source (the contralateral scan)
  const Mesh* intact_surface = nullptr;  // intact tibia surface in intact_ct's frame
  std::vector<TrainingBox> training_boxes;  // optional user-marked training regions
  std::vector<PatchOverride> overrides;     // optional per-patch classes, applied last
};

struct ClassifyOptions {
  partition::PartitionOptions partition;
  ProfileOptions profile;
  IntactLabelOptions intact_labels;
  FieldOfViewOptions field_of_view;
  SelfTrainingOptions self_training;
  GaussianModelOptions model;
  // Features the class model reads (ProfileFeature values): the inside
  // profile's shape at 0..3 mm and the mean beneath. The outside features are
  // left out: a displaced articular fragment has no talus outside, unlike
  // the intact joint the model learns articular from, so they would tie
  // "articular" to "in place". They still drive the choice of training faces.
  std::vector<int> model_features{kAt0, kAt05, kAt10, kAt15, kAt20, kAt25, kAt30, kDeepMean};
  bool train_from_intact = true;     // use intact_ct / intact_surface when given
  bool train_from_fragments = true;  // obviously cortical / cancellous fragment faces
  // Log prior per class (periosteal, fracture, articular), added to the
  // log-densities. Fracture is favoured: where a fracture surface meets the
  // periosteum its inward profile runs along the cut cortex and looks
  // cortical (a band about one cortex thick), which no training face
  // represents; the bias recovers most of that band (measured on phantom
  // seeds 1-2: total fracture area -6 % unbiased, -5 % at +3). Raised to +6
  // (decision 0033): 10 seeds, truth surfaces accuracy 0.9650 -> 0.9663,
  // segmented surfaces 0.8189 -> 0.8218; the clipping at max_log_ratio keeps
  // it from overriding a clearly cortical profile.
  std::array<double, kSurfaceClassCount> log_prior{0.0, 6.0, 0.0};
  // Per-face log-posteriors are clipped to this many nats below the face's
  // best class before smoothing, so one outlier profile cannot outvote its
  // neighbours. Valid range (0, inf).
  double max_log_ratio = 8.0;
  int smoothing_passes = 4;  // neighbour averaging passes, 0..50
  PatchVoteOptions vote{.min_purity = 0.55};
};

struct FragmentClasses {
  std::vector<int> face_patch;           // #F: patch index per face
  std::vector<SurfaceClass> face_class;  // #F
  double periosteal_mm2 = 0, fracture_mm2 = 0, articular_mm2 = 0, total_mm2 = 0;
  int patch_count = 0;
  int patches_voted = 0;  // patches that took one class whole
  double field_of_view_cut_mm2 = 0;  // area at the scan's edge, labelled periosteal by rule
  std::vector<uint8_t> OuterFaces() const;  // #F: 1 where IsOuterSurface(face_class)
};

// What the model was trained on and with, for reports and debugging.
struct ModelSummary {
  ScanReference fractured_reference;
  ScanReference intact_reference;  // zeros when no intact scan was used
  SelfTrainingThresholds self_training;
  std::array<int, kSurfaceClassCount> training_intact{0, 0, 0};     // samples per class from the intact tibia
  std::array<int, kSurfaceClassCount> training_fragments{0, 0, 0};  // from fragments' obvious faces
  std::array<int, kSurfaceClassCount> training_boxes{0, 0, 0};      // from user boxes
  std::array<bool, kSurfaceClassCount> class_present{false, false, false};
  std::vector<std::string> notes;  // e.g. "no articular training: articular not predicted"
};

struct ClassifyResult {
  std::vector<FragmentClasses> fragments;  // ClassifyInput::fragments order
  ModelSummary model;
  std::vector<std::pair<std::string, double>> timings_s;  // partition, profiles, train, classify
};

// Errors: kInvalidArgument (no CT, a null or empty fragment, intact_ct
// without intact_surface or the reverse, an override out of range);
// kInconsistent when the training sets hold fewer than two classes;
// kCancelled.
Result<ClassifyResult> ClassifyFragments(const ClassifyInput& input, const ClassifyOptions& options = {},
                                         const Progress& progress = {});

// Area per class of a mesh for given face classes.
void SumClassAreas(const Mesh& mesh, FragmentClasses& classes);

}  // namespace fracrecon::classify
