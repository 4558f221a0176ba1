// truth.json reading and writing. Layout (all geometry LPS mm, matrices as
// row-major nested lists, like result.schema.json):
//
// {
//   "schema": "fracrecon.truth/v1",            required, exactly this
//   "generator": str, "seed": uint, "anatomy": str, "asymmetry_mm": num >= 0,
//   "base_fragment": "F1",                     required, an id in "fragments"
//   "labels": "truth_labels.nii.gz",           relative to the case directory
//   "total_fracture_area_mm2": num >= 0,
//   "fractured": series, "intact": series,
//   "intact_to_fractured": 4x4 affine (last row 0 0 0 1),
//   "fragments": [                             required, at least one
//     { "id": "F<n>", "label": int 0..65535 (>= 1 unless missing), "bone": str,
//       "missing": bool, "transform": 4x4 rigid, "centroid_mm": [x,y,z],
//       "volume_mm3": num >= 0,
//       "area_mm2": {"periosteal", "fracture", "articular", "total"} nums >= 0,
//       "displacement_mm": num >= 0, "displacement_vector_mm": [x,y,z],
//       "angular_dislocation_deg": 0..180, "rotation_angle_deg": 0..180,
//       "surface": str (required), "classes": str, "touching": bool } ],
//   "other_bones": [ {"name": str, "label": int 1..65535, "volume_mm3": num, "surface": str} ]
// }
// series = {"series_instance_uid": str, "directory": str, "dimensions": [3 ints],
//           "spacing_mm": [3 nums > 0], "origin_mm": [x,y,z],
//           "direction": 3x3 (columns = voxel axes, as ImageGeometry), "laterality": str}
// Fields not marked required may be absent and then keep CaseTruth's defaults.
#include "engine/io/truth_io.h"

#include <set>

#include "engine/io/json_fields.h"

namespace fracrecon::io {

using json_fields::FieldReader;
using json_fields::Index;
using json_fields::Join;
using json_fields::Range;
using json_fields::ToJson;
using nlohmann::json;

const TruthFragment* CaseTruth::Find(const std::string& id) const {
  for (const TruthFragment& f : fragments) {
    if (f.id == id) return &f;
  }
  return nullptr;
}

namespace {

constexpr double kLabelMax = 65535.0;

json SeriesToJson(const TruthSeries& s) {
  return json{{"series_instance_uid", s.series_instance_uid},
              {"directory", s.directory},
              {"dimensions", {s.dimensions[0], s.dimensions[1], s.dimensions[2]}},
              {"spacing_mm", ToJson(s.spacing_mm)},
              {"origin_mm", ToJson(s.origin_mm)},
              {"direction", ToJson(s.direction)},
              {"laterality", s.laterality}};
}

json FragmentToJson(const TruthFragment& f) {
  json j{{"id", f.id},
         {"label", f.label},
         {"bone", f.bone},
         {"missing", f.missing},
         {"transform", ToJson(f.transform.ToMatrix4())},
         {"centroid_mm", ToJson(f.centroid_mm)},
         {"volume_mm3", f.volume_mm3},
         {"area_mm2",
          {{"periosteal", f.area.periosteal_mm2},
           {"fracture", f.area.fracture_mm2},
           {"articular", f.area.articular_mm2},
           {"total", f.area.total_mm2}}},
         {"displacement_mm", f.displacement_mm},
         {"displacement_vector_mm", ToJson(f.displacement_vector_mm)},
         {"angular_dislocation_deg", f.angular_dislocation_deg},
         {"rotation_angle_deg", f.rotation_angle_deg},
         {"surface", f.surface},
         {"touching", f.touching}};
  if (!f.classes.empty()) j["classes"] = f.classes;
  return j;
}

void ReadSeries(FieldReader& r, const json& parent, const char* key, TruthSeries& s) {
  const json* o = r.Object(parent, "", key, false);
  if (o == nullptr) return;
  const std::string path = key;
  if (auto v = r.String(*o, path, "series_instance_uid", false)) s.series_instance_uid = *v;
  if (auto v = r.String(*o, path, "directory", false)) s.directory = *v;
  if (const json* dims = r.Array(*o, path, "dimensions", false)) {
    const std::string field = Join(path, "dimensions");
    if (dims->size() != 3) {
      r.Fail(field, "not a list of 3 integers");
    } else {
      for (size_t i = 0; i < 3; ++i) {
        if (auto d = r.AsInteger((*dims)[i], Index(field, i), Range::Between(0, 1e9))) {
          s.dimensions[i] = static_cast<int>(*d);
        }
      }
    }
  }
  if (auto v = r.Vec3(*o, path, "spacing_mm", false)) {
    if ((v->array() <= 0.0).any()) r.Fail(Join(path, "spacing_mm"), "spacing must be > 0");
    s.spacing_mm = *v;
  }
  if (auto v = r.Vec3(*o, path, "origin_mm", false)) s.origin_mm = *v;
  if (auto v = r.Matrix3(*o, path, "direction", false)) {
    const double orthonormality = (v->transpose() * *v - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (orthonormality > 1e-4) {
      r.Fail(Join(path, "direction"), "direction cosines are not orthonormal");
    }
    s.direction = *v;
  }
  if (auto v = r.String(*o, path, "laterality", false)) s.laterality = *v;
}

std::optional<RigidTransform> ReadRigid(FieldReader& r, const json& object, const std::string& path,
                                        const char* key) {
  const auto m = r.Matrix4(object, path, key, true);
  if (!m) return std::nullopt;
  auto t = RigidTransform::FromMatrix4(*m);
  if (!t.ok()) {
    r.Fail(Join(path, key), t.error().message);
    return std::nullopt;
  }
  return *t;
}

void ReadFragment(FieldReader& r, const json& o, const std::string& path, TruthFragment& f) {
  if (auto v = r.String(o, path, "id", true)) {
    f.id = *v;
    if (!json_fields::IsFragmentId(f.id)) {
      r.Fail(Join(path, "id"), "\"" + f.id + "\" does not match ^F[0-9]+$");
    }
  }
  if (auto v = r.Bool(o, path, "missing", false)) f.missing = *v;
  if (auto v = r.Integer(o, path, "label", true, Range::Between(0, kLabelMax))) {
    f.label = static_cast<int>(*v);
    if (!f.missing && f.label == 0) {
      r.Fail(Join(path, "label"), "0 is the background; a fragment present in the CT needs a label >= 1");
    }
  }
  if (auto v = r.String(o, path, "bone", false)) f.bone = *v;
  if (auto t = ReadRigid(r, o, path, "transform")) f.transform = *t;
  if (auto v = r.Vec3(o, path, "centroid_mm", true)) f.centroid_mm = *v;
  if (auto v = r.Number(o, path, "volume_mm3", true, Range::AtLeast(0))) f.volume_mm3 = *v;
  if (const json* a = r.Object(o, path, "area_mm2", false)) {
    const std::string ap = Join(path, "area_mm2");
    const Range nonnegative = Range::AtLeast(0);
    if (auto v = r.Number(*a, ap, "periosteal", true, nonnegative)) f.area.periosteal_mm2 = *v;
    if (auto v = r.Number(*a, ap, "fracture", true, nonnegative)) f.area.fracture_mm2 = *v;
    if (auto v = r.Number(*a, ap, "articular", true, nonnegative)) f.area.articular_mm2 = *v;
    if (auto v = r.Number(*a, ap, "total", true, nonnegative)) f.area.total_mm2 = *v;
  }
  if (auto v = r.Number(o, path, "displacement_mm", false, Range::AtLeast(0))) f.displacement_mm = *v;
  if (auto v = r.Vec3(o, path, "displacement_vector_mm", false)) f.displacement_vector_mm = *v;
  const Range angle = Range::Between(0, 180);
  if (auto v = r.Number(o, path, "angular_dislocation_deg", false, angle)) {
    f.angular_dislocation_deg = *v;
  }
  if (auto v = r.Number(o, path, "rotation_angle_deg", false, angle)) f.rotation_angle_deg = *v;
  if (auto v = r.String(o, path, "surface", true)) {
    f.surface = *v;
    if (f.surface.empty()) r.Fail(Join(path, "surface"), "empty path");
  }
  if (auto v = r.String(o, path, "classes", false)) f.classes = *v;
  if (auto v = r.Bool(o, path, "touching", false)) f.touching = *v;
}

}  // namespace

Status WriteTruth(const CaseTruth& truth, const std::filesystem::path& path) {
  json fragments = json::array();
  for (const TruthFragment& f : truth.fragments) fragments.push_back(FragmentToJson(f));
  json bones = json::array();
  for (const TruthBone& b : truth.other_bones) {
    bones.push_back(
        {{"name", b.name}, {"label", b.label}, {"volume_mm3", b.volume_mm3}, {"surface", b.surface}});
  }
  const json doc{{"schema", truth.schema},
                 {"generator", truth.generator},
                 {"seed", truth.seed},
                 {"anatomy", truth.anatomy},
                 {"asymmetry_mm", truth.asymmetry_mm},
                 {"base_fragment", truth.base_fragment},
                 {"labels", truth.labels},
                 {"total_fracture_area_mm2", truth.total_fracture_area_mm2},
                 {"fractured", SeriesToJson(truth.fractured)},
                 {"intact", SeriesToJson(truth.intact)},
                 {"intact_to_fractured", ToJson(truth.intact_to_fractured)},
                 {"fragments", fragments},
                 {"other_bones", bones}};
  std::string text;
  try {
    text = doc.dump(2) + "\n";
  } catch (const json::exception& e) {  // invalid UTF-8 in a string
    return MakeError(ErrorCode::kInvalidArgument, path.string() + ": " + e.what());
  }
  return json_fields::WriteTextFileAtomically(path, text);
}

Result<CaseTruth> ReadTruth(const std::filesystem::path& path) {
  FRACRECON_ASSIGN_OR_RETURN(const json doc, json_fields::ReadJsonFile(path));
  FieldReader r(path.string());
  CaseTruth truth;
  if (!r.CheckSchema(doc, kTruthSchema, truth.schema)) return r.error();
  if (auto v = r.String(doc, "", "generator", false)) truth.generator = *v;
  if (const json* seed = r.Member(doc, "", "seed", false)) {
    if (seed->is_number_unsigned()) {
      truth.seed = seed->get<uint64_t>();
    } else {
      r.Fail("seed", "expected a non-negative integer");
    }
  }
  if (auto v = r.String(doc, "", "anatomy", false)) truth.anatomy = *v;
  if (auto v = r.Number(doc, "", "asymmetry_mm", false, Range::AtLeast(0))) truth.asymmetry_mm = *v;
  if (auto v = r.String(doc, "", "base_fragment", true)) truth.base_fragment = *v;
  if (auto v = r.String(doc, "", "labels", false)) truth.labels = *v;
  if (auto v = r.Number(doc, "", "total_fracture_area_mm2", false, Range::AtLeast(0))) {
    truth.total_fracture_area_mm2 = *v;
  }
  ReadSeries(r, doc, "fractured", truth.fractured);
  ReadSeries(r, doc, "intact", truth.intact);
  if (auto m = r.Matrix4(doc, "", "intact_to_fractured", false)) {
    if ((m->row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
      r.Fail("intact_to_fractured", "not an affine 4x4 matrix (last row must be 0 0 0 1)");
    }
    truth.intact_to_fractured = *m;
  }

  if (const json* fragments = r.Array(doc, "", "fragments", true)) {
    if (fragments->empty()) r.Fail("fragments", "no fragments");
    for (size_t i = 0; i < fragments->size() && r.ok(); ++i) {
      const std::string fp = Index("fragments", i);
      const json& o = (*fragments)[i];
      if (!o.is_object()) {
        r.Fail(fp, "expected an object");
        break;
      }
      TruthFragment f;
      ReadFragment(r, o, fp, f);
      truth.fragments.push_back(std::move(f));
    }
  }
  if (const json* bones = r.Array(doc, "", "other_bones", false)) {
    for (size_t i = 0; i < bones->size() && r.ok(); ++i) {
      const std::string bp = Index("other_bones", i);
      const json& o = (*bones)[i];
      TruthBone b;
      if (auto v = r.String(o, bp, "name", true)) b.name = *v;
      if (auto v = r.Integer(o, bp, "label", true, Range::Between(1, kLabelMax))) {
        b.label = static_cast<int>(*v);
      }
      if (auto v = r.Number(o, bp, "volume_mm3", false, Range::AtLeast(0))) b.volume_mm3 = *v;
      if (auto v = r.String(o, bp, "surface", false)) b.surface = *v;
      truth.other_bones.push_back(std::move(b));
    }
  }
  if (!r.ok()) return r.error();

  // Cross-field consistency.
  std::set<std::string> ids;
  std::set<int> labels;
  for (size_t i = 0; i < truth.fragments.size(); ++i) {
    const TruthFragment& f = truth.fragments[i];
    const std::string fp = Index("fragments", i);
    if (!ids.insert(f.id).second) r.Fail(Join(fp, "id"), "duplicate id \"" + f.id + "\"");
    if (!f.missing && !labels.insert(f.label).second) {
      r.Fail(Join(fp, "label"), "label " + std::to_string(f.label) + " is used twice");
    }
  }
  for (size_t i = 0; i < truth.other_bones.size(); ++i) {
    if (!labels.insert(truth.other_bones[i].label).second) {
      r.Fail(Join(Index("other_bones", i), "label"),
             "label " + std::to_string(truth.other_bones[i].label) + " is used twice");
    }
  }
  const TruthFragment* base = truth.Find(truth.base_fragment);
  if (base == nullptr) {
    r.Fail("base_fragment", "\"" + truth.base_fragment + "\" is not the id of a fragment");
  } else if (base->missing) {
    r.Fail("base_fragment", "the base fragment \"" + base->id + "\" is marked missing");
  } else if ((base->transform.ToMatrix4() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() > 1e-6) {
    r.Fail("base_fragment", "the base fragment's transform is not the identity");
  }
  if (!r.ok()) return r.error();
  return truth;
}

}  // namespace fracrecon::io
