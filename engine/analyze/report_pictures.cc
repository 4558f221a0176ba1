#include "engine/analyze/report_pictures.h"

#include <array>
#include <limits>
#include <map>

namespace fracrecon::analyze {
namespace {

constexpr Rgb kBackground = {255, 255, 255};
constexpr Rgb kPlacedPale = {215, 215, 215};  // pieces in place, behind a candidate pose

struct Item {
  const io::ResultFragment* fragment = nullptr;
  const ReportMesh* mesh = nullptr;
  Rgb colour{};
  bool tibial = false;
};

struct View {
  std::string name;
  Eigen::Vector3d toward_viewer;
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();  // superior
  bool show_other_bones = true;
};

void Grow(const Mesh& mesh, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  if (mesh.VertexCount() == 0) return;
  const auto [a, b] = BoundingBox(mesh);
  lo = lo.cwiseMin(a);
  hi = hi.cwiseMax(b);
}

// The key light of every picture: from the viewer, a little above and to the right.
Eigen::Vector3d LightFor(const Camera& cam) {
  return (cam.toward_viewer + 0.35 * cam.up + 0.25 * cam.right).normalized();
}

std::vector<Rgb> ClassColours(const ReportMesh& m) {
  std::vector<Rgb> c(static_cast<size_t>(m.mesh->TriangleCount()), kUnclassifiedColour);
  for (size_t f = 0; f < m.face_class.size() && f < c.size(); ++f) c[f] = ClassColour(m.face_class[f]);
  return c;
}

}  // namespace

Rgb ClassColour(SurfaceClass c) {
  switch (c) {
    case SurfaceClass::kPeriosteal:
      return {214, 48, 39};
    case SurfaceClass::kFracture:
      return {40, 170, 60};
    case SurfaceClass::kArticular:
      return {40, 90, 220};
  }
  return kUnclassifiedColour;
}

Rgb FragmentColour(int index) {
  // Distinguishable hues (after the Tableau/Okabe–Ito families), cycled.
  static constexpr std::array<Rgb, 12> kPalette = {{
      {230, 159, 0},
      {86, 180, 233},
      {0, 158, 115},
      {204, 121, 167},
      {240, 228, 66},
      {213, 94, 0},
      {148, 103, 189},
      {140, 86, 75},
      {23, 190, 207},
      {188, 189, 34},
      {255, 152, 150},
      {127, 127, 127},
  }};
  return kPalette[static_cast<size_t>(index) % kPalette.size()];
}

std::vector<Rgb> FragmentColours(const io::ReconstructionResult& result) {
  std::vector<Rgb> out;
  int tibial = 0;
  for (const io::ResultFragment& f : result.fragments) {
    out.push_back(f.BoneOrTibia() == io::FragmentBone::kTibia ? FragmentColour(tibial++) : kOtherBoneColour);
  }
  return out;
}

Result<Pictures> RenderPictures(const ReportInput& input) {
  if (input.result == nullptr) return MakeError(ErrorCode::kInvalidArgument, "report: no result");
  const io::ReconstructionResult& result = *input.result;
  const std::vector<Rgb> colours = FragmentColours(result);
  std::map<std::string, const ReportMesh*> by_id;
  for (const ReportMesh& m : input.meshes) {
    if (m.mesh != nullptr) by_id[m.id] = &m;
  }
  Pictures out;
  std::vector<Item> items;
  for (size_t i = 0; i < result.fragments.size(); ++i) {
    const io::ResultFragment& f = result.fragments[i];
    auto it = by_id.find(f.id);
    if (it == by_id.end()) {
      out.notes.push_back(f.id + " is not shown: no surface was given to the report");
      continue;
    }
    items.push_back({&f, it->second, colours[i], f.BoneOrTibia() == io::FragmentBone::kTibia});
  }
  for (const Item& it : items) {
    if (it.tibial && it.fragment->status == io::FragmentStatus::kUnplaced) {
      out.notes.push_back(it.fragment->id +
                          " is unplaced: shown where it lies before reduction, left out after");
    }
  }

  // Reduced surfaces, once.
  std::vector<Mesh> reduced(items.size());
  for (size_t i = 0; i < items.size(); ++i)
    reduced[i] = Transformed(*items[i].mesh->mesh, items[i].fragment->transform);
  // An ambiguous fragment's candidate poses (ReportInput::candidate_poses).
  struct Candidate {
    size_t item = 0;
    int number = 0, of = 0;  // 1-based, as solve.json lists them
    Mesh mesh;
  };
  std::vector<Candidate> candidates;
  for (size_t i = 0; i < items.size(); ++i) {
    const auto c = input.candidate_poses.find(items[i].fragment->id);
    if (!items[i].tibial || c == input.candidate_poses.end()) continue;
    const int of = static_cast<int>(c->second.size());
    for (int k = 0; k < of; ++k) {
      candidates.push_back(
          {i, k + 1, of, Transformed(*items[i].mesh->mesh, c->second[static_cast<size_t>(k)])});
    }
  }

  // Frame: the tibial fragments in both positions (other bones may be cut off).
  const double inf = std::numeric_limits<double>::infinity();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(inf), hi = Eigen::Vector3d::Constant(-inf);
  Eigen::Vector3d tibia_sum = Eigen::Vector3d::Zero(), fibula_sum = Eigen::Vector3d::Zero();
  int tibia_n = 0, fibula_n = 0;
  for (size_t i = 0; i < items.size(); ++i) {
    if (!items[i].tibial) {
      if (items[i].fragment->bone == io::FragmentBone::kFibula) {
        fibula_sum += items[i].fragment->centroid_mm;
        ++fibula_n;
      }
      continue;
    }
    Grow(*items[i].mesh->mesh, lo, hi);
    Grow(reduced[i], lo, hi);
    tibia_sum += items[i].fragment->centroid_mm;
    ++tibia_n;
  }
  for (const Candidate& c : candidates) Grow(c.mesh, lo, hi);
  if (!(lo.array() <= hi.array()).all()) {  // no tibial surface: frame everything
    for (const Item& it : items) Grow(*it.mesh->mesh, lo, hi);
  }
  if (!(lo.array() <= hi.array()).all()) {
    lo = Eigen::Vector3d::Constant(-1);
    hi = Eigen::Vector3d::Constant(1);
  }

  // Views in LPS: anterior looks from -y (the patient's right on the image's
  // left, superior up); the side view looks from the medial side, which is
  // away from the fibula, or from +x when there is no fibula to tell; the
  // inferior view looks up at the plafond (the articular surface), anterior up.
  std::vector<View> views = {{"anterior", Eigen::Vector3d(0, -1, 0)}};
  if (tibia_n > 0 && fibula_n > 0) {
    const double dx = tibia_sum.x() / tibia_n - fibula_sum.x() / fibula_n;
    views.push_back({"medial", Eigen::Vector3d(dx >= 0 ? 1 : -1, 0, 0)});
  } else {
    views.push_back({"from the patient's left (+x)", Eigen::Vector3d(1, 0, 0)});
  }
  views.push_back({"inferior", Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(0, -1, 0), false});
  const int size = std::clamp(input.image_size_px, 64, 2048);

  enum class Colouring { kFragment, kClass, kTemplate };
  enum class Position { kFractured, kReduced };
  auto render = [&](Position position, Colouring colouring) {
    PictureRow row;
    for (const View& v : views) {
      const Camera cam = FitCamera(lo, hi, v.toward_viewer, v.up, size, size);
      const Eigen::Vector3d light = LightFor(cam);
      Canvas canvas(size, size, kBackground);
      if (colouring == Colouring::kTemplate) {
        if (input.template_mesh != nullptr) {
          canvas.Draw(
              *input.template_mesh,
              std::vector<Rgb>(static_cast<size_t>(input.template_mesh->TriangleCount()), Rgb{225, 215, 190}),
              cam, light);
        }
      } else {
        for (size_t i = 0; i < items.size(); ++i) {
          const Item& it = items[i];
          const bool moved = it.fragment->status != io::FragmentStatus::kUnplaced;
          if (position == Position::kReduced && it.tibial && !moved) continue;
          // Fibula and talus are context in the fragment pictures; they would
          // hide the plafond from below and have no classes.
          if (!it.tibial && (colouring == Colouring::kClass || !v.show_other_bones)) continue;
          const Mesh& mesh = position == Position::kReduced ? reduced[i] : *it.mesh->mesh;
          std::vector<Rgb> face;
          if (colouring == Colouring::kClass && it.tibial) {
            face = ClassColours(*it.mesh);
          } else {
            face.assign(static_cast<size_t>(mesh.TriangleCount()), it.colour);
          }
          canvas.Draw(mesh, face, cam, light);
        }
      }
      row.images.push_back(canvas.image());
    }
    return row;
  };
  for (const View& v : views) out.views.push_back(v.name);
  PictureRow before = render(Position::kFractured, Colouring::kFragment);
  before.caption = "Before reduction (as scanned), fragments coloured";
  PictureRow after = render(Position::kReduced, Colouring::kFragment);
  after.caption = "After reduction (each fragment moved by its transform)";
  PictureRow classes_before = render(Position::kFractured, Colouring::kClass);
  classes_before.caption = "Surface classes before reduction";
  PictureRow classes_after = render(Position::kReduced, Colouring::kClass);
  classes_after.caption = "Surface classes after reduction";
  out.rows = {std::move(before), std::move(after), std::move(classes_before), std::move(classes_after)};
  if (input.template_mesh != nullptr) {
    PictureRow t = render(Position::kFractured, Colouring::kTemplate);
    t.caption = "Template: the mirrored intact tibia registered into the fractured frame (same framing)";
    out.rows.push_back(std::move(t));
  }
  // One row per candidate pose: the pieces in place (base and placed, pale)
  // and the refused fragment at that pose in its own colour, so that a
  // person can see which pose continues its neighbours.
  for (const Candidate& c : candidates) {
    PictureRow row;
    for (const View& v : views) {
      const Camera cam = FitCamera(lo, hi, v.toward_viewer, v.up, size, size);
      const Eigen::Vector3d light = LightFor(cam);
      Canvas canvas(size, size, kBackground);
      for (size_t i = 0; i < items.size(); ++i) {
        if (!items[i].tibial || items[i].fragment->status == io::FragmentStatus::kUnplaced) continue;
        canvas.Draw(reduced[i],
                    std::vector<Rgb>(static_cast<size_t>(reduced[i].TriangleCount()), kPlacedPale), cam,
                    light);
      }
      canvas.Draw(c.mesh, std::vector<Rgb>(static_cast<size_t>(c.mesh.TriangleCount()), items[c.item].colour),
                  cam, light);
      row.images.push_back(canvas.image());
    }
    row.caption = items[c.item].fragment->id + ", candidate pose " + std::to_string(c.number) + " of " +
                  std::to_string(c.of) + " (unplaced: ambiguous), among the pieces in place (pale)";
    out.rows.push_back(std::move(row));
  }
  return out;
}

}  // namespace fracrecon::analyze
