#include "engine/core/fragment_motion.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace fracrecon {

FragmentMotionMeasures MeasureFragmentMotion(const Mesh& fractured,
                                             const RigidTransform& fractured_to_reduced) {
  constexpr double kDeg = 180.0 / std::numbers::pi;
  FragmentMotionMeasures m;
  const PrincipalAxes axes = SolidPrincipalAxes(fractured);
  m.centroid_mm = axes.centroid_mm;  // VolumeCentroid(fractured)
  m.displacement_vector_mm = m.centroid_mm - fractured_to_reduced.Apply(m.centroid_mm);
  m.displacement_mm = m.displacement_vector_mm.norm();
  m.principal_axis = axes.axes.col(0);
  const double cosine =
      std::clamp(std::abs(m.principal_axis.dot(fractured_to_reduced.rotation * m.principal_axis)), 0.0, 1.0);
  m.angular_dislocation_deg = std::acos(cosine) * kDeg;
  m.rotation_angle_deg = fractured_to_reduced.AngleRad() * kDeg;
  return m;
}

}  // namespace fracrecon
