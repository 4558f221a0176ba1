#include "engine/phantom/ct_render.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "engine/phantom/gaussian_blur.h"
#include "engine/phantom/random.h"
#include "engine/phantom/smooth_noise.h"

namespace fracrecon::phantom {
namespace {

double Ramp(double inside_mm, double width_mm) { return std::clamp(0.5 + inside_mm / width_mm, 0.0, 1.0); }

// Approximate signed distance to an ellipse (outside positive).
double EllipseDistance(double x, double y, double rx, double ry) {
  const double k0 = std::hypot(x / rx, y / ry);
  const double k1 = std::hypot(x / (rx * rx), y / (ry * ry));
  if (k1 < 1e-12) return -std::min(rx, ry);
  return k0 * (k0 - 1.0) / k1;
}

struct PreparedBody {
  const RenderBody* body;
  Eigen::AlignedBox3d world_box;  // scanner frame
  Eigen::Matrix3d rotation;       // scanner -> body
  const FractalNoise* texture;
};

}  // namespace

double LimbDepth(const LimbOutline& limb, const Eigen::Vector3d& q) {
  const Eigen::Vector3d pl = limb.scanner_to_body.Apply(q) - limb.center_mm;
  const double grow = 1.0 + limb.widening_per_mm * std::max(0.0, pl.dot(limb.superior));
  return -EllipseDistance(pl.dot(limb.medial), pl.dot(limb.anterior), limb.half_width_mm * grow,
                          limb.half_depth_mm * grow);
}

LimbOutline FitLimb(const Leg& leg, const std::vector<Eigen::Vector3d>& points, double margin_mm) {
  LimbOutline limb;
  limb.superior = leg.superior;
  limb.medial = leg.medial;
  limb.anterior = leg.anterior;
  double mlo = 1e9, mhi = -1e9, alo = 1e9, ahi = -1e9;
  for (const auto& p : points) {
    const Eigen::Vector3d r = p - leg.plafond_mm;
    mlo = std::min(mlo, r.dot(leg.medial));
    mhi = std::max(mhi, r.dot(leg.medial));
    alo = std::min(alo, r.dot(leg.anterior));
    ahi = std::max(ahi, r.dot(leg.anterior));
  }
  if (points.empty()) mlo = mhi = alo = ahi = 0.0;
  // An ellipse with the box's aspect, centred on it, scaled to hold every
  // point; the posterior side gets room for the tendons.
  const double hm = std::max(0.5 * (mhi - mlo), 5.0), ha = std::max(0.5 * (ahi - alo), 5.0) + 4.0;
  const Eigen::Vector3d center =
      leg.plafond_mm + 0.5 * (mlo + mhi) * leg.medial + (0.5 * (alo + ahi) - 4.0) * leg.anterior;
  double scale = 1.0;
  for (const auto& p : points) {
    const Eigen::Vector3d r = p - center;
    scale = std::max(scale, std::hypot(r.dot(leg.medial) / hm, r.dot(leg.anterior) / ha));
  }
  limb.center_mm = center;
  limb.half_width_mm = hm * scale + margin_mm;
  limb.half_depth_mm = ha * scale + margin_mm;
  return limb;
}

Result<RenderedCt> RenderCt(const CtScene& scene, const ImageGeometry& g, const CtAppearance& a,
                            bool with_labels, const Progress& progress) {
  if ((g.size.array() <= 0).any()) return MakeError(ErrorCode::kInvalidArgument, "render: empty CT grid");
  if (g.VoxelCount() > 400LL * 1000 * 1000) {
    return MakeError(ErrorCode::kResourceExhausted, "render: CT grid over 400 M voxels");
  }
  // Bodies' boxes in the scanner frame and one texture per leg.
  const FractalNoise tex_r(SubSeed(a.noise_seed, "texture-R"),
                           {.wavelength_mm = 3.0, .octaves = 2, .gain = 0.6});
  const FractalNoise tex_l(SubSeed(a.noise_seed, "texture-L"),
                           {.wavelength_mm = 3.0, .octaves = 2, .gain = 0.6});
  const FractalNoise soft(SubSeed(a.noise_seed, "soft"), {.wavelength_mm = 9.0, .octaves = 1});
  std::vector<PreparedBody> bodies;
  for (const RenderBody& b : scene.bodies) {
    const ScalarGrid& grid = b.cell != nullptr ? *b.cell : b.bone->sdf;
    const RigidTransform to_scanner = b.scanner_to_body.Inverse();
    Eigen::AlignedBox3d box;
    const Eigen::AlignedBox3d bounds = grid.Bounds();
    for (int c = 0; c < 8; ++c)
      box.extend(to_scanner.Apply(bounds.corner(static_cast<Eigen::AlignedBox3d::CornerType>(c))));
    bodies.push_back({&b, box, b.scanner_to_body.rotation, b.leg->side == "L" ? &tex_l : &tex_r});
  }
  const Eigen::Vector3d sp = g.spacing_mm;
  const double max_footprint = sp.sum();
  const double pixel = std::min(sp.x(), sp.y());

  std::vector<float> hu(static_cast<size_t>(g.VoxelCount()));
  RenderedCt out;
  if (with_labels) out.labels = LabelVolume(g, 0);
  const std::vector<double> kx = GaussianKernel(a.psf_sigma_mm / sp.x());
  const std::vector<double> ky = GaussianKernel(a.psf_sigma_mm / sp.y());
  const std::vector<double> kz = GaussianKernel(a.psf_sigma_mm / sp.z());
  auto sum2 = [](const std::vector<double>& k) {
    double s = 0;
    for (double v : k) s += v * v;
    return s;
  };
  // White noise of this sigma before the blur has noise_sigma_hu after it.
  const double noise_pre = a.noise_sigma_hu / std::sqrt(sum2(kx) * sum2(ky) * sum2(kz));
  const uint64_t noise_seed = SubSeed(a.noise_seed, "ct-noise");
  const LimbOutline& limb = scene.limb;
  const Eigen::Vector3d step_x = g.direction.col(0) * sp.x();

  tbb::parallel_for(tbb::blocked_range<int>(0, g.size.z(), 1), [&](const tbb::blocked_range<int>& r) {
    std::vector<const PreparedBody*> slice_bodies;
    for (int k = r.begin(); k != r.end(); ++k) {
      if (progress.cancelled()) return;  // reported after the loop
      // Bodies whose box meets this slice's box.
      Eigen::AlignedBox3d slice;
      for (int c = 0; c < 4; ++c) {
        slice.extend(
            g.IndexToWorld(Eigen::Vector3d((c & 1) ? g.size.x() - 1 : 0, (c & 2) ? g.size.y() - 1 : 0, k)));
      }
      slice.min().array() -= max_footprint;
      slice.max().array() += max_footprint;
      slice_bodies.clear();
      for (const auto& b : bodies) {
        if (b.world_box.intersects(slice)) slice_bodies.push_back(&b);
      }
      for (int j = 0; j < g.size.y(); ++j) {
        // World and limb-frame positions step linearly along a row.
        const Eigen::Vector3d row_start = g.IndexToWorld(Eigen::Vector3d(0, j, k));
        const Eigen::Vector3d limb_start = limb.scanner_to_body.Apply(row_start) - limb.center_mm;
        const double m0 = limb_start.dot(limb.medial), a0 = limb_start.dot(limb.anterior);
        const double s0 = limb_start.dot(limb.superior);
        const Eigen::Vector3d limb_step = limb.scanner_to_body.rotation * step_x;
        const double dm = limb_step.dot(limb.medial), da = limb_step.dot(limb.anterior);
        const double ds = limb_step.dot(limb.superior);
        for (int i = 0; i < g.size.x(); ++i) {
          const Eigen::Vector3d q = row_start + i * step_x;
          // Soft tissue or air.
          const double grow = 1.0 + limb.widening_per_mm * std::max(0.0, s0 + i * ds);
          const double skin_depth = -EllipseDistance(m0 + i * dm, a0 + i * da, limb.half_width_mm * grow,
                                                     limb.half_depth_mm * grow);
          double soft_hu = a.air_hu;
          if (skin_depth > -pixel) {
            double tissue;
            if (skin_depth < a.skin_mm)
              tissue = a.skin_hu;
            else if (skin_depth < a.skin_mm + a.fat_layer_mm)
              tissue = a.fat_hu;
            else
              tissue = a.muscle_hu + a.soft_texture_hu * soft(limb.scanner_to_body.Apply(q));
            const double cover = Ramp(skin_depth, pixel);
            soft_hu = cover * tissue + (1.0 - cover) * a.air_hu;
          }
          // Bones.
          double bone_cover = 0.0, bone_sum = 0.0;
          float best_inside = 0.0f;
          uint16_t label = 0;
          for (const PreparedBody* pb : slice_bodies) {
            if (!pb->world_box.contains(q)) continue;
            const RenderBody& b = *pb->body;
            const Eigen::Vector3d p = b.scanner_to_body.Apply(q);
            Eigen::Vector3d grad;
            const double t = b.bone->sdf.Sample(p, &grad);
            if (t > max_footprint) continue;
            double c = -1e9;
            Eigen::Vector3d cgrad = Eigen::Vector3d::Zero();
            if (b.cell != nullptr) {
              c = b.cell->Sample(p, &cgrad);
              if (c > max_footprint) continue;
            }
            if (with_labels && b.label != 0 && t < 0.0 && c < 0.0) {
              const float depth = static_cast<float>(std::max(t, c));
              if (depth < best_inside) {
                best_inside = depth;
                label = b.label;
              }
            }
            // Footprint of the voxel along a body-frame normal.
            auto footprint = [&](const Eigen::Vector3d& n_body) {
              const Eigen::Vector3d n = pb->rotation.transpose() * n_body;
              return std::abs(n.dot(g.direction.col(0))) * sp.x() +
                     std::abs(n.dot(g.direction.col(1))) * sp.y() +
                     std::abs(n.dot(g.direction.col(2))) * sp.z();
            };
            const double gn = std::max(grad.norm(), 1e-6);
            const double w = std::max(footprint(grad / gn), 0.25 * pixel);
            const double depth = -t / gn;  // from the outer surface, positive inside
            double cover = Ramp(depth, w);
            if (b.cell != nullptr) {
              const double cn = std::max(cgrad.norm(), 1e-6);
              const double wc = std::max(footprint(cgrad / cn), 0.25 * pixel);
              cover = std::min(cover, Ramp(-c / cn, wc));
            }
            if (cover <= 0.0) continue;
            // Mean material over the inside part of the footprint window.
            const double height = b.leg->HeightOf(p);
            const BoneAppearance& app = b.bone->appearance;
            double dense_mm = app.CortexThicknessAt(height);
            double dense_hu = a.cortex_hu;
            if (b.partner != nullptr && b.partner->Sample(p) < b.leg->articular_distance_mm) {
              dense_mm = std::max(dense_mm, a.subchondral_mm);
              dense_hu = a.subchondral_hu;
            }
            const double lo = std::max(depth - 0.5 * w, 0.0), hi = depth + 0.5 * w;
            const double inside_len = std::max(hi - lo, 1e-6);
            const double dense_frac = std::clamp((std::min(hi, dense_mm) - lo) / inside_len, 0.0, 1.0);
            double interior = a.marrow_hu;
            const double marrow = app.MarrowFractionAt(height);
            if (dense_frac < 1.0) {
              const double cancellous = a.cancellous_hu + a.cancellous_texture_hu * (*pb->texture)(p);
              interior = (1.0 - marrow) * cancellous + marrow * a.marrow_hu;
            }
            bone_cover += cover;
            bone_sum += cover * (dense_frac * dense_hu + (1.0 - dense_frac) * interior);
          }
          double value;
          if (bone_cover >= 1.0)
            value = bone_sum / bone_cover;
          else
            value = bone_sum + (1.0 - bone_cover) * soft_hu;
          const int64_t index = i + int64_t{g.size.x()} * (j + int64_t{g.size.y()} * k);
          value += noise_pre * HashApproxNormal(noise_seed, static_cast<uint64_t>(index));
          hu[static_cast<size_t>(index)] = static_cast<float>(value);
          if (with_labels) out.labels.voxels[static_cast<size_t>(index)] = label;
        }
      }
    }
  });
  progress.Report(0.7, "render: voxels");
  FRACRECON_RETURN_IF_ERROR(progress.CheckCancelled("CT rendering"));
  GaussianBlur(hu, g.size,
               Eigen::Vector3d(a.psf_sigma_mm / sp.x(), a.psf_sigma_mm / sp.y(), a.psf_sigma_mm / sp.z()));
  progress.Report(0.95, "render: point-spread function");
  out.ct = Volume(g, 0);
  for (size_t v = 0; v < hu.size(); ++v) {
    out.ct.voxels[v] = static_cast<int16_t>(std::clamp(std::lround(hu[v] + a.hu_offset_hu), -1024L, 3071L));
  }
  progress.Report(1.0, "render");
  return out;
}

}  // namespace fracrecon::phantom
