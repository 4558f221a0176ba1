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
#include "engine/classify/scan_reference.h"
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

// Applied per surface (each fragment, the intact tibia) whose mean edge is
// at least min_mean_edge_mm, on top of the other options. On exact fine
// surfaces the same settings cost accuracy (0031: alignment broke seed 2's
// articular; 0035: rim growth cost periosteal area), hence the gate; it is a
// resolution gate and is stated as one.
struct CoarseSurfaceOptions {
  double min_mean_edge_mm = 1.0;  // valid (0, inf); a huge value turns every setting below off
  // Profiles sampled from the located bone edge (ProfileOptions::align_to_edge).
  bool align_to_edge = true;
  // Patch vote purity (PatchVoteOptions::min_purity), valid (0.5, 1]. 0.75
  // scored best on bench_classify's pipeline mode (accuracy 0.8833 vs 0.8792
  // at 0.65) but left the exact-mirror CI case's smallest fragment with a
  // smaller outer surface that two poses 31 mm apart fit equally well
  // (unplaced as ambiguous); 0.65 and 0.6 place it (decision 0035).
  double vote_min_purity = 0.65;
  // Rim growth after the vote (GrowFractureIntoRidges): geodesic reach (mm)
  // of fracture into periosteal-predicted ridge-band faces. Valid [0, 10];
  // 0 disables.
  double rim_growth_mm = 3.0;
  // The ridge band is split between fracture and the periosteum beside it
  // (GrowFractureIntoRidges' split_lead_mm): a band face turns fracture when
  // its nearest fracture face is nearer than its nearest off-band periosteal
  // face plus this lead. Predicted fracture stops short of the crest (its
  // last cortex-thick band reads cortical), so the lead moves the split
  // toward the crest. Decision 0036, bench_classify pipeline mode, 10 seeds:
  // lead 0 / 0.5 / 1 / 1.5 mm, accuracy 0.9180 / 0.9166 / 0.9146 / 0.9127, mean
  // |case fracture area error| 4.2 / 2.9 / 2.0 / 2.2 %; unsplit 3 mm reach
  // 0.9101 and 2.9 %. Negative: no split (the reach alone bounds growth).
  double rim_split_lead_mm = 1.0;
};

struct ClassifyOptions {
  // Curvature fit radius at least 2 mean edges (decision 0035): the
  // pipeline's decimated surfaces (edges ~1.2 mm) get ~2.5 mm, exact fine
  // surfaces keep 1.5 mm.
  partition::PartitionOptions partition{.curvature = {.radius_mm = 1.5, .max_normal_angle_deg = 80.0},
                                        .ridges = {},
                                        .growing = {},
                                        .merging = {},
                                        .ridge_corners_per_face = 2,
                                        .curvature_radius_edges = 2.0};
  ProfileOptions profile;
  IntactLabelOptions intact_labels;
  FieldOfViewOptions field_of_view;
  SelfTrainingOptions self_training;
  GaussianModelOptions model;
  // Features the class model reads (ProfileFeature values): the inside
  // profile's shape at 0.5..3 mm and the mean beneath. The outside features
  // are left out: a displaced articular fragment has no talus outside, unlike
  // the intact joint the model learns articular from, so they would tie
  // "articular" to "in place". They still drive the choice of training faces.
  // The sample at the edge itself (kAt0) is left out for the same reason: it
  // is half outside, and at the intact joint the partner's plate 1.5 mm away
  // lifts it (~630 HU against ~520 HU on displaced plates, phantom seed 10),
  // so a displaced plate read as periosteal (decision 0036: 10 seeds,
  // pipeline articular recall 0.596 -> 0.843 with the plate gate below).
  std::vector<int> model_features{kAt05, kAt10, kAt15, kAt20, kAt25, kAt30, kDeepMean};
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
  // A voted patch keeps a minority region of 150 mm2 or more that continues
  // a neighbour patch's class (decision 0073): bench_classify pipeline
  // accuracy 0.9263 -> 0.9310, articular recall 0.844 -> 0.900; under noise
  // x2 +150 HU 0.9149 -> 0.9249, articular 0.689 -> 0.856.
  PatchVoteOptions vote{.min_purity = 0.55, .min_region_mm2 = 150.0, .continuations_only = true};
  // The quantile of the dense-layer peak read as the cortex's level (the
  // scan references and the self-training split), valid (0, 1); see
  // kDenseLevelQuantile (decision 0078).
  double dense_quantile = kDenseLevelQuantile;
  // Rim growth on fine surfaces (those not coarse; decision 0078): where a
  // fracture surface meets the periosteum, its faces within about a cortex
  // thickness of the crest read cortical (the inward profile runs along the
  // cut cortex), and the vote leaves that band to the periosteal patch
  // beside it. GrowFractureIntoRidges gives the crest's ridge band to
  // whichever side is nearer (lead 0), as the truth does. bench_classify,
  // truth surfaces, 10 seeds: total fracture area -1.8 to -5.5 % per case
  // before decision 0078, -3.5 to +1.4 % after (--fine-rim-growth 0 with
  // the quartile: 8 of 10 cases within 5 %). Valid [0, 10]; 0 disables.
  double fine_rim_growth_mm = 2.0;
  double fine_rim_split_lead_mm = 0.0;  // as CoarseSurfaceOptions::rim_split_lead_mm
  // Settings for coarse surfaces (decision 0035): a surface extracted from
  // labels, smoothed and decimated (the pipeline's; mean edge ~1.2 mm on the
  // small phantom) has its edges rounded over 1-2 mm and lies a fraction of
  // a millimetre off the bone edge; an exact fine surface (~0.6 mm) does not.
  CoarseSurfaceOptions coarse;
};

struct FragmentClasses {
  std::vector<int> face_patch;           // #F: patch index per face
  std::vector<SurfaceClass> face_class;  // #F
  double periosteal_mm2 = 0, fracture_mm2 = 0, articular_mm2 = 0, total_mm2 = 0;
  int patch_count = 0;
  int patches_voted = 0;  // patches that took one class whole
  double rim_grown_mm2 = 0;
  double mean_edge_mm = 0;  // the surface's mean edge length
  bool coarse = false;      // CoarseSurfaceOptions applied  // periosteal area relabelled fracture by the rim growth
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
