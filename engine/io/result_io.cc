#include "engine/io/result_io.h"

#include <set>

#include "engine/io/json_fields.h"

namespace fracrecon::io {

using json_fields::FieldReader;
using json_fields::Index;
using json_fields::Join;
using json_fields::Range;
using json_fields::ToJson;
using nlohmann::json;

std::string_view ToString(FragmentBone bone) {
  switch (bone) {
    case FragmentBone::kTibia:
      return "tibia";
    case FragmentBone::kFibula:
      return "fibula";
    case FragmentBone::kTalus:
      return "talus";
    case FragmentBone::kOther:
      return "other";
  }
  return "other";
}

std::string_view ToString(FragmentStatus status) {
  switch (status) {
    case FragmentStatus::kBase:
      return "base";
    case FragmentStatus::kPlaced:
      return "placed";
    case FragmentStatus::kUnplaced:
      return "unplaced";
  }
  return "unplaced";
}

const ResultFragment* ReconstructionResult::Find(std::string_view id) const {
  for (const ResultFragment& f : fragments) {
    if (f.id == id) return &f;
  }
  return nullptr;
}

namespace {

// Tolerance for "is the identity" on the entries of a 4x4 transform.
constexpr double kIdentityTolerance = 1e-6;
const Range kNonNegative = Range::AtLeast(0);
const Range kAngle = Range::Between(0, 180);

// ---------------------------------------------------------------- writing

json SeriesToJson(const SeriesInfo& s) {
  json j = json::object();
  if (s.series_instance_uid) j["series_instance_uid"] = *s.series_instance_uid;
  if (s.dimensions) j["dimensions"] = {(*s.dimensions)[0], (*s.dimensions)[1], (*s.dimensions)[2]};
  if (s.spacing_mm) j["spacing_mm"] = ToJson(*s.spacing_mm);
  if (s.slices) j["slices"] = *s.slices;
  return j;
}

json FragmentToJson(const ResultFragment& f) {
  json j = json::object();
  j["id"] = f.id;
  j["label"] = f.label;
  if (f.bone) j["bone"] = ToString(*f.bone);
  j["status"] = ToString(f.status);
  j["transform"] = ToJson(f.transform.ToMatrix4());
  j["centroid_mm"] = ToJson(f.centroid_mm);
  j["volume_mm3"] = f.volume_mm3;
  j["area_mm2"] = {{"periosteal", f.area_mm2.periosteal},
                   {"fracture", f.area_mm2.fracture},
                   {"articular", f.area_mm2.articular},
                   {"total", f.area_mm2.total}};
  if (f.outer_to_total_pct) j["outer_to_total_pct"] = *f.outer_to_total_pct;
  j["displacement_mm"] = f.displacement_mm;
  if (f.displacement_vector_mm) j["displacement_vector_mm"] = ToJson(*f.displacement_vector_mm);
  j["angular_dislocation_deg"] = f.angular_dislocation_deg;
  if (f.rotation_angle_deg) j["rotation_angle_deg"] = *f.rotation_angle_deg;
  j["alignment_error_mm"] = f.alignment_error_mm;
  if (f.alignment_error_histogram) {
    json h = json::object();
    if (f.alignment_error_histogram->bin_edges_mm) {
      h["bin_edges_mm"] = *f.alignment_error_histogram->bin_edges_mm;
    }
    if (f.alignment_error_histogram->counts) h["counts"] = *f.alignment_error_histogram->counts;
    j["alignment_error_histogram"] = h;
  }
  if (f.points) {
    json p = json::object();
    if (f.points->sampled) p["sampled"] = *f.points->sampled;
    if (f.points->matched) p["matched"] = *f.points->matched;
    if (f.points->unmatched) p["unmatched"] = *f.points->unmatched;
    j["points"] = p;
  }
  j["surface"] = f.surface;
  j["reduced_surface"] = f.reduced_surface;
  return j;
}

json ResultToJson(const ReconstructionResult& r) {
  json j = json::object();
  j["schema"] = r.schema;
  if (r.engine_version) j["engine_version"] = *r.engine_version;
  if (r.inputs) {
    json in = json::object();
    if (r.inputs->fractured) in["fractured"] = SeriesToJson(*r.inputs->fractured);
    if (r.inputs->intact) in["intact"] = SeriesToJson(*r.inputs->intact);
    j["inputs"] = in;
  }
  j["base_fragment"] = r.base_fragment;
  j["global_alignment_error_mm"] = r.global_alignment_error_mm;
  json fragments = json::array();
  for (const ResultFragment& f : r.fragments) fragments.push_back(FragmentToJson(f));
  j["fragments"] = fragments;
  json sev = json::object();
  sev["fragment_count"] = r.severity.fragment_count;
  sev["total_fracture_area_mm2"] = r.severity.total_fracture_area_mm2;
  if (r.severity.articular_fragment_count) {
    sev["articular_fragment_count"] = *r.severity.articular_fragment_count;
  }
  if (r.severity.max_displacement_mm) sev["max_displacement_mm"] = *r.severity.max_displacement_mm;
  if (r.severity.max_angular_dislocation_deg) {
    sev["max_angular_dislocation_deg"] = *r.severity.max_angular_dislocation_deg;
  }
  j["severity"] = sev;
  json timings = json::object();
  for (const auto& [stage, seconds] : r.timings_s) timings[stage] = seconds;
  j["timings_s"] = timings;
  return j;
}

// ---------------------------------------------------------------- reading

std::optional<SeriesInfo> ReadSeries(FieldReader& r, const json& parent, const std::string& path,
                                     const char* key) {
  const json* o = r.Object(parent, path, key, false);
  if (o == nullptr) return std::nullopt;
  const std::string sp = Join(path, key);
  SeriesInfo s;
  s.series_instance_uid = r.String(*o, sp, "series_instance_uid", false);
  if (const json* dims = r.Array(*o, sp, "dimensions", false)) {
    const std::string field = Join(sp, "dimensions");
    if (dims->size() != 3) {
      r.Fail(field, "not a list of 3 integers");
    } else {
      std::array<int64_t, 3> d{};
      for (size_t i = 0; i < 3; ++i) d[i] = r.AsInteger((*dims)[i], Index(field, i)).value_or(0);
      s.dimensions = d;
    }
  }
  s.spacing_mm = r.Vec3(*o, sp, "spacing_mm", false);
  s.slices = r.Integer(*o, sp, "slices", false);
  return s;
}

template <typename T>
std::optional<std::vector<T>> ReadList(FieldReader& r, const json& parent, const std::string& path,
                                       const char* key, const Range& range) {
  const json* a = r.Array(parent, path, key, false);
  if (a == nullptr) return std::nullopt;
  const std::string field = Join(path, key);
  std::vector<T> out;
  for (size_t i = 0; i < a->size(); ++i) {
    if constexpr (std::is_same_v<T, double>) {
      out.push_back(r.AsNumber((*a)[i], Index(field, i), range).value_or(0.0));
    } else {
      out.push_back(r.AsInteger((*a)[i], Index(field, i), range).value_or(0));
    }
  }
  return out;
}

bool IsIdentity(const RigidTransform& t) {
  return (t.ToMatrix4() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() <= kIdentityTolerance;
}

void ReadFragment(FieldReader& r, const json& o, const std::string& path, ResultFragment& f) {
  if (auto v = r.String(o, path, "id", true)) {
    f.id = *v;
    if (!json_fields::IsFragmentId(f.id)) {
      r.Fail(Join(path, "id"), "\"" + f.id + "\" does not match ^F[0-9]+$");
    }
  }
  if (auto v = r.Integer(o, path, "label", true, Range::AtLeast(1))) f.label = *v;
  if (auto v = r.String(o, path, "bone", false)) {
    if (*v == "tibia")
      f.bone = FragmentBone::kTibia;
    else if (*v == "fibula")
      f.bone = FragmentBone::kFibula;
    else if (*v == "talus")
      f.bone = FragmentBone::kTalus;
    else if (*v == "other")
      f.bone = FragmentBone::kOther;
    else
      r.Fail(Join(path, "bone"), "\"" + *v + "\" is not one of tibia, fibula, talus, other");
  }
  if (auto v = r.String(o, path, "status", true)) {
    if (*v == "base")
      f.status = FragmentStatus::kBase;
    else if (*v == "placed")
      f.status = FragmentStatus::kPlaced;
    else if (*v == "unplaced")
      f.status = FragmentStatus::kUnplaced;
    else
      r.Fail(Join(path, "status"), "\"" + *v + "\" is not one of base, placed, unplaced");
  }
  if (auto m = r.Matrix4(o, path, "transform", true)) {
    auto t = RigidTransform::FromMatrix4(*m);
    if (t.ok()) {
      f.transform = *t;
    } else {
      r.Fail(Join(path, "transform"), t.error().message);
    }
  }
  if (auto v = r.Vec3(o, path, "centroid_mm", true)) f.centroid_mm = *v;
  if (auto v = r.Number(o, path, "volume_mm3", true, kNonNegative)) f.volume_mm3 = *v;
  if (const json* a = r.Object(o, path, "area_mm2", true)) {
    const std::string ap = Join(path, "area_mm2");
    f.area_mm2.periosteal = r.Number(*a, ap, "periosteal", true, kNonNegative).value_or(0.0);
    f.area_mm2.fracture = r.Number(*a, ap, "fracture", true, kNonNegative).value_or(0.0);
    f.area_mm2.articular = r.Number(*a, ap, "articular", true, kNonNegative).value_or(0.0);
    f.area_mm2.total = r.Number(*a, ap, "total", true, kNonNegative).value_or(0.0);
  }
  f.outer_to_total_pct = r.Number(o, path, "outer_to_total_pct", false, Range::Between(0, 100));
  if (auto v = r.Number(o, path, "displacement_mm", true, kNonNegative)) f.displacement_mm = *v;
  f.displacement_vector_mm = r.Vec3(o, path, "displacement_vector_mm", false);
  if (auto v = r.Number(o, path, "angular_dislocation_deg", true, kAngle)) {
    f.angular_dislocation_deg = *v;
  }
  f.rotation_angle_deg = r.Number(o, path, "rotation_angle_deg", false, kAngle);
  if (auto v = r.Number(o, path, "alignment_error_mm", true, kNonNegative)) {
    f.alignment_error_mm = *v;
  }
  if (const json* h = r.Object(o, path, "alignment_error_histogram", false)) {
    const std::string hp = Join(path, "alignment_error_histogram");
    AlignmentErrorHistogram hist;
    hist.bin_edges_mm = ReadList<double>(r, *h, hp, "bin_edges_mm", {});
    hist.counts = ReadList<int64_t>(r, *h, hp, "counts", kNonNegative);
    if (hist.bin_edges_mm) {
      const auto& e = *hist.bin_edges_mm;
      for (size_t i = 1; i < e.size(); ++i) {
        if (!(e[i] > e[i - 1])) {
          r.Fail(Index(Join(hp, "bin_edges_mm"), i), "bin edges must increase");
          break;
        }
      }
      if (hist.counts && !e.empty() && hist.counts->size() + 1 != e.size()) {
        r.Fail(Join(hp, "counts"), std::to_string(hist.counts->size()) + " counts for " +
                                       std::to_string(e.size()) + " bin edges (expected " +
                                       std::to_string(e.size() - 1) + ")");
      }
    }
    f.alignment_error_histogram = std::move(hist);
  }
  if (const json* p = r.Object(o, path, "points", false)) {
    const std::string pp = Join(path, "points");
    PointCounts points;
    points.sampled = r.Integer(*p, pp, "sampled", false);
    points.matched = r.Integer(*p, pp, "matched", false);
    points.unmatched = r.Integer(*p, pp, "unmatched", false);
    f.points = points;
  }
  for (const char* key : {"surface", "reduced_surface"}) {
    if (auto v = r.String(o, path, key, true)) {
      if (v->empty()) {
        r.Fail(Join(path, key), "empty path");
      } else if (std::filesystem::path(*v).is_absolute()) {
        r.Fail(Join(path, key), "\"" + *v + "\" must be relative to the result directory");
      }
      (std::string_view(key) == "surface" ? f.surface : f.reduced_surface) = *v;
    }
  }
}

// `result_dir` set: check that the surfaces exist there.
Result<ReconstructionResult> ResultFromJson(const json& doc, const std::string& source,
                                            const std::optional<std::filesystem::path>& result_dir) {
  FieldReader r(source);
  ReconstructionResult out;
  if (!r.CheckSchema(doc, kResultSchema, out.schema)) return r.error();
  out.engine_version = r.String(doc, "", "engine_version", false);
  if (const json* in = r.Object(doc, "", "inputs", false)) {
    ResultInputs inputs;
    inputs.fractured = ReadSeries(r, *in, "inputs", "fractured");
    inputs.intact = ReadSeries(r, *in, "inputs", "intact");
    out.inputs = inputs;
  }
  if (auto v = r.String(doc, "", "base_fragment", true)) out.base_fragment = *v;
  if (auto v = r.Number(doc, "", "global_alignment_error_mm", true, kNonNegative)) {
    out.global_alignment_error_mm = *v;
  }
  if (const json* fragments = r.Array(doc, "", "fragments", true)) {
    for (size_t i = 0; i < fragments->size() && r.ok(); ++i) {
      const std::string fp = Index("fragments", i);
      const json& o = (*fragments)[i];
      if (!o.is_object()) {
        r.Fail(fp, "expected an object, found " + std::string(o.type_name()));
        break;
      }
      ResultFragment f;
      ReadFragment(r, o, fp, f);
      out.fragments.push_back(std::move(f));
    }
  }
  if (const json* sev = r.Object(doc, "", "severity", true)) {
    out.severity.fragment_count =
        r.Integer(*sev, "severity", "fragment_count", true, Range::AtLeast(1)).value_or(1);
    out.severity.total_fracture_area_mm2 =
        r.Number(*sev, "severity", "total_fracture_area_mm2", true, kNonNegative).value_or(0.0);
    out.severity.articular_fragment_count =
        r.Integer(*sev, "severity", "articular_fragment_count", false, kNonNegative);
    out.severity.max_displacement_mm = r.Number(*sev, "severity", "max_displacement_mm", false, kNonNegative);
    out.severity.max_angular_dislocation_deg =
        r.Number(*sev, "severity", "max_angular_dislocation_deg", false, kNonNegative);
  }
  if (const json* timings = r.Object(doc, "", "timings_s", true)) {
    for (const auto& [stage, seconds] : timings->items()) {
      if (auto v = r.AsNumber(seconds, Join("timings_s", stage), kNonNegative)) {
        out.timings_s[stage] = *v;
      }
    }
  }
  if (!r.ok()) return r.error();

  // The contract's semantics beyond types and ranges.
  const ResultFragment* base = out.Find(out.base_fragment);
  if (base == nullptr) {
    r.Fail("base_fragment", "\"" + out.base_fragment + "\" is not the id of a fragment");
  } else if (base->status != FragmentStatus::kBase) {
    r.Fail("base_fragment", "fragment \"" + base->id + "\" has status \"" +
                                std::string(ToString(base->status)) + "\", not \"base\"");
  }
  std::set<std::string> ids;
  std::set<int64_t> labels;
  for (size_t i = 0; i < out.fragments.size(); ++i) {
    const ResultFragment& f = out.fragments[i];
    const std::string fp = Index("fragments", i);
    if (!ids.insert(f.id).second) r.Fail(Join(fp, "id"), "duplicate id \"" + f.id + "\"");
    if (!labels.insert(f.label).second) {
      r.Fail(Join(fp, "label"), "label " + std::to_string(f.label) + " is used twice");
    }
    if (f.status == FragmentStatus::kBase && f.id != out.base_fragment) {
      r.Fail(Join(fp, "status"), "\"base\" but base_fragment is \"" + out.base_fragment + "\"");
    }
    if (f.status != FragmentStatus::kPlaced && !IsIdentity(f.transform)) {
      r.Fail(Join(fp, "transform"), "a fragment with status \"" + std::string(ToString(f.status)) +
                                        "\" must have the identity transform");
    }
  }
  if (r.ok() && result_dir) {
    for (size_t i = 0; i < out.fragments.size() && r.ok(); ++i) {
      const ResultFragment& f = out.fragments[i];
      for (const auto& [key, rel] : {std::pair<const char*, const std::string&>{"surface", f.surface},
                                     {"reduced_surface", f.reduced_surface}}) {
        std::error_code ec;
        const std::filesystem::path file = *result_dir / rel;
        if (!std::filesystem::is_regular_file(file, ec)) {
          r.Fail(Join(Index("fragments", i), key),
                 "file \"" + rel + "\" not found in " + result_dir->string());
        }
      }
    }
  }
  if (!r.ok()) return r.error();
  return out;
}

}  // namespace

Result<ReconstructionResult> ParseResultJson(std::string_view json_text, std::string_view source) {
  json doc;
  try {
    doc = json::parse(json_text);
  } catch (const json::parse_error& e) {
    return MakeError(ErrorCode::kFormat, std::string(source) + ": not valid JSON: " + e.what());
  }
  return ResultFromJson(doc, std::string(source), std::nullopt);
}

Result<ReconstructionResult> ReadResult(const std::filesystem::path& result_json,
                                        const ReadResultOptions& options) {
  FRACRECON_ASSIGN_OR_RETURN(const json doc, json_fields::ReadJsonFile(result_json));
  std::optional<std::filesystem::path> dir;
  if (options.check_files) dir = result_json.parent_path().empty() ? "." : result_json.parent_path();
  return ResultFromJson(doc, result_json.string(), dir);
}

Result<std::string> FormatResultJson(const ReconstructionResult& result) {
  const json doc = ResultToJson(result);
  // Validate what is about to be written with the reader's rules.
  auto check = ResultFromJson(doc, "result", std::nullopt);
  if (!check.ok()) return MakeError(ErrorCode::kInvalidArgument, check.error().message);
  try {
    return doc.dump(2) + "\n";
  } catch (const json::exception& e) {  // invalid UTF-8 in a string
    return MakeError(ErrorCode::kInvalidArgument, std::string("result: ") + e.what());
  }
}

Status WriteResult(const ReconstructionResult& result, const std::filesystem::path& result_json) {
  auto text = FormatResultJson(result);
  if (!text.ok()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "not writing " + result_json.string() + ": " + text.error().message);
  }
  return json_fields::WriteTextFileAtomically(result_json, *text);
}

}  // namespace fracrecon::io
