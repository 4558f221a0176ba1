// Renders a CT volume (int16 HU) and, optionally, its label volume from a
// scene of bones and fragments, each a signed distance field placed in the
// scanner frame by a rigid map.
//
// Per voxel: the soft-tissue limb (skin, a subcutaneous fat layer, muscle
// with texture) or air; for each bone body whose box holds the voxel, the
// share of the voxel inside it (from the signed distances to the outer
// surface and, for a fragment, to its cell boundary, each a box filter
// across the voxel's footprint along the surface normal) and the mean
// material over that share (a cortical shell whose thickness depends on the
// height above the plafond, a dense subchondral plate under the articular
// surface, textured cancellous bone or diaphyseal marrow inside). Then a
// Gaussian point-spread function and noise (white noise added before the
// blur and scaled to the requested sigma after it, so it is correlated like
// CT noise). Noise and textures are hashed from positions/indices, so the
// result does not depend on threads.
#pragma once

#include <vector>

#include <Eigen/Geometry>

#include "engine/core/image_geometry.h"
#include "engine/core/progress.h"
#include "engine/core/result.h"
#include "engine/core/rigid_transform.h"
#include "engine/core/volume.h"
#include "engine/phantom/anatomy.h"

namespace fracrecon::phantom {

struct CtAppearance {
  double air_hu = -1000.0;
  double skin_hu = 20.0;
  double fat_hu = -100.0;
  double muscle_hu = 50.0;
  double soft_texture_hu = 12.0;  // amplitude of the muscle/fat mottling
  double skin_mm = 1.5;
  double fat_layer_mm = 6.0;
  double cortex_hu = 1650.0;
  double subchondral_hu = 1250.0;
  double subchondral_mm = 1.5;
  double cancellous_hu = 260.0;
  double cancellous_texture_hu = 90.0;  // trabecular mottling amplitude
  double marrow_hu = 0.0;               // fatty diaphyseal marrow
  double psf_sigma_mm = 0.6;            // Gaussian point-spread function
  double noise_sigma_hu = 25.0;         // after the blur
  // Scanner calibration offset added to every voxel (HU), to test that
  // downstream stages need no fixed HU constants. 0 = none.
  double hu_offset_hu = 0.0;
  uint64_t noise_seed = 1;
};

// One bone or fragment in the scene.
struct RenderBody {
  const Leg* leg = nullptr;             // the body's leg (heights, articular distance)
  const Bone* bone = nullptr;           // outer surface and appearance
  const ScalarGrid* cell = nullptr;     // fragment cell function, or nullptr for a whole bone
  const ScalarGrid* partner = nullptr;  // joint partner's SDF (talus for tibia and back) for the plate
  RigidTransform scanner_to_body;       // scanner LPS -> the body's anatomic frame
  uint16_t label = 0;                   // value in the label volume (0: not labelled)
};

// The soft-tissue limb: an elliptic cylinder around the leg axis in a leg's
// body frame, widening slightly upward.
struct LimbOutline {
  RigidTransform scanner_to_body;
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();  // on the axis, at the plafond height
  Eigen::Vector3d superior = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d medial = Eigen::Vector3d::UnitX();
  Eigen::Vector3d anterior = -Eigen::Vector3d::UnitY();
  double half_width_mm = 40.0;      // medio-lateral, at the plafond
  double half_depth_mm = 45.0;      // antero-posterior
  double widening_per_mm = 0.0012;  // relative growth per mm above the plafond
};

struct CtScene {
  std::vector<RenderBody> bodies;
  LimbOutline limb;
};

struct RenderedCt {
  Volume ct;
  LabelVolume labels;  // empty unless asked for
};

// Depth of scanner point q below the limb's skin (mm; negative outside).
double LimbDepth(const LimbOutline& limb, const Eigen::Vector3d& q_scanner);

// Limb outline that holds every point of `points_body` (body frame of `leg`)
// with `margin_mm` of soft tissue.
LimbOutline FitLimb(const Leg& leg, const std::vector<Eigen::Vector3d>& points_body, double margin_mm);

Result<RenderedCt> RenderCt(const CtScene& scene, const ImageGeometry& geometry,
                            const CtAppearance& appearance, bool with_labels, const Progress& progress = {});

}  // namespace fracrecon::phantom
