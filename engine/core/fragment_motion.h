// How a rigid reduction moves a fragment: the displacement and angle measures
// of the result contract (../shared/design/result.schema.json). One definition
// shared by the analysis (what we report) and the phantom (the truth it is
// scored against), so that the two cannot drift apart.
#pragma once

#include <Eigen/Core>

#include "engine/core/mesh.h"
#include "engine/core/rigid_transform.h"

namespace fracrecon {

struct FragmentMotionMeasures {
  // VolumeCentroid of the fragment in its fractured position.
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();
  // centroid − T(centroid): how far, and where, the fracture moved the
  // centroid away from its reduced (anatomic) position.
  Eigen::Vector3d displacement_vector_mm = Eigen::Vector3d::Zero();
  double displacement_mm = 0.0;  // |displacement_vector_mm|
  // SolidPrincipalAxes(fractured).axes.col(0): the longest solid axis.
  Eigen::Vector3d principal_axis = Eigen::Vector3d::UnitX();
  // Angle between the principal axis before (a) and after (R a), as lines:
  // acos |a · R a|, in [0, 90] degrees.
  double angular_dislocation_deg = 0.0;
  // T.AngleRad() in degrees, in [0, 180].
  double rotation_angle_deg = 0.0;
};

// `fractured`: the closed fragment mesh in its fractured position (LPS mm).
// `fractured_to_reduced`: the fragment's transform (result contract's
// `transform`), mapping it from its fractured to its reduced position.
FragmentMotionMeasures MeasureFragmentMotion(const Mesh& fractured,
                                             const RigidTransform& fractured_to_reduced);

}  // namespace fracrecon
