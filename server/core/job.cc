#include "server/core/job.h"

#include <chrono>

#include <nlohmann/json.hpp>

namespace fracrecon::server {
namespace {

using nlohmann::json;

constexpr std::array<std::string_view, 6> kJobStateNames{"created", "queued", "running",
                                                          "succeeded", "failed", "cancelled"};
constexpr std::array<std::string_view, 5> kStageStateNames{"pending", "running", "done", "failed",
                                                            "cancelled"};

template <typename T>
void PutOptional(json& j, const char* key, const std::optional<T>& value) {
  if (value) j[key] = *value;
}
template <typename T>
void GetOptional(const json& j, const char* key, std::optional<T>& value) {
  if (j.contains(key) && !j[key].is_null()) value = j[key].get<T>();
}

json FailureToJson(const JobFailure& f) { return json{{"code", f.code}, {"stage", f.stage}, {"message", f.message}}; }
JobFailure FailureFromJson(const json& j) {
  return JobFailure{j.value("code", ""), j.value("stage", ""), j.value("message", "")};
}

}  // namespace

std::string_view JobStateName(JobState state) { return kJobStateNames[static_cast<size_t>(state)]; }
std::string_view StageStateName(StageState state) { return kStageStateNames[static_cast<size_t>(state)]; }
std::string_view SeriesRoleName(SeriesRole role) { return role == SeriesRole::kFractured ? "fractured" : "intact"; }

std::optional<JobState> JobStateFromName(std::string_view name) {
  for (size_t i = 0; i < kJobStateNames.size(); ++i) {
    if (kJobStateNames[i] == name) return static_cast<JobState>(i);
  }
  return std::nullopt;
}

std::optional<SeriesRole> SeriesRoleFromName(std::string_view name) {
  if (name == "fractured") return SeriesRole::kFractured;
  if (name == "intact") return SeriesRole::kIntact;
  return std::nullopt;
}

bool IsTerminal(JobState state) {
  return state == JobState::kSucceeded || state == JobState::kFailed || state == JobState::kCancelled;
}

ApiStatus ValidateParameters(const JobParameters& parameters) {
  const SegmentParameters& s = parameters.segment;
  auto bad = [](const std::string& what) {
    return MakeApiError(ApiCode::kInvalidArgument, "parameters.segment." + what);
  };
  if (s.sensitivity && !(*s.sensitivity > 0.0 && *s.sensitivity <= 1.0)) return bad("sensitivity: must be in (0, 1]");
  if (s.smoothing_sigma_mm && !(*s.smoothing_sigma_mm >= 0.0 && *s.smoothing_sigma_mm <= 10.0))
    return bad("smoothing_sigma_mm: must be in [0, 10]");
  for (const auto& [name, value] : {std::pair{"min_seed_mm3", s.min_seed_mm3},
                                    std::pair{"min_fragment_mm3", s.min_fragment_mm3},
                                    std::pair{"max_region_mm3", s.max_region_mm3}}) {
    if (value && !(*value >= 0.0)) return bad(std::string(name) + ": must be >= 0");
  }
  if (s.merge_density_fraction && !(*s.merge_density_fraction >= 0.0 && *s.merge_density_fraction <= 1.0))
    return bad("merge_density_fraction: must be in [0, 1]");
  if (s.merge_contact_ratio && !(*s.merge_contact_ratio >= 0.0)) return bad("merge_contact_ratio: must be >= 0");
  if (s.boundary_passes && !(*s.boundary_passes >= 0 && *s.boundary_passes <= 20))
    return bad("boundary_passes: must be in [0, 20]");
  return {};
}

const SeriesRecord* JobRecord::FindSeries(SeriesRole role) const {
  for (const SeriesRecord& s : series) {
    if (s.role == role) return &s;
  }
  return nullptr;
}

SeriesRecord& JobRecord::SeriesFor(SeriesRole role) {
  for (SeriesRecord& s : series) {
    if (s.role == role) return s;
  }
  series.push_back(SeriesRecord{.role = role});
  return series.back();
}

std::string JobRecord::CurrentStage() const {
  for (const StageRecord& s : stages) {
    if (s.state == StageState::kRunning) return s.name;
  }
  for (const StageRecord& s : stages) {
    if (s.state != StageState::kDone) return s.name;
  }
  return "";
}

double JobRecord::Progress() const {
  if (stages.empty()) return 0.0;
  double sum = 0.0;
  for (const StageRecord& s : stages) sum += s.state == StageState::kDone ? 1.0 : s.progress;
  return sum / static_cast<double>(stages.size());
}

std::string JobToJson(const JobRecord& job) {
  json seg = json::object();
  const SegmentParameters& p = job.parameters.segment;
  PutOptional(seg, "smoothing_sigma_mm", p.smoothing_sigma_mm);
  PutOptional(seg, "sensitivity", p.sensitivity);
  PutOptional(seg, "min_seed_mm3", p.min_seed_mm3);
  PutOptional(seg, "min_fragment_mm3", p.min_fragment_mm3);
  PutOptional(seg, "max_region_mm3", p.max_region_mm3);
  PutOptional(seg, "merge_density_fraction", p.merge_density_fraction);
  PutOptional(seg, "merge_contact_ratio", p.merge_contact_ratio);
  PutOptional(seg, "boundary_passes", p.boundary_passes);
  json stages = json::array();
  for (const StageRecord& s : job.stages) {
    stages.push_back({{"name", s.name}, {"state", StageStateName(s.state)}, {"progress", s.progress},
                      {"message", s.message}, {"start_ms", s.start_ms}, {"end_ms", s.end_ms},
                      {"error", FailureToJson(s.error)}});
  }
  json series = json::array();
  for (const SeriesRecord& s : job.series) {
    series.push_back({{"role", SeriesRoleName(s.role)}, {"committed", s.committed}, {"files", s.files},
                      {"bytes", s.bytes}, {"series_instance_uid", s.series_instance_uid},
                      {"dimensions", s.dimensions}, {"spacing_mm", s.spacing_mm}, {"warnings", s.warnings}});
  }
  json j{{"record_version", 1},
         {"id", job.id},
         {"owner", job.owner},
         {"request_id", job.request_id},
         {"display_name", job.display_name},
         {"state", JobStateName(job.state)},
         {"parameters", {{"segment", seg}}},
         {"stages", stages},
         {"series", series},
         {"create_ms", job.create_ms},
         {"update_ms", job.update_ms},
         {"error", FailureToJson(job.error)},
         {"cancel_requested", job.cancel_requested}};
  return j.dump();
}

ApiResult<JobRecord> JobFromJson(std::string_view text) {
  try {
    const json j = json::parse(text);
    JobRecord job;
    job.id = j.at("id").get<std::string>();
    job.owner = j.value("owner", "");
    job.request_id = j.value("request_id", "");
    job.display_name = j.value("display_name", "");
    const auto state = JobStateFromName(j.at("state").get<std::string>());
    if (!state) return MakeApiError(ApiCode::kDataLoss, "job record " + job.id + ": unknown state");
    job.state = *state;
    const json& seg = j.at("parameters").at("segment");
    SegmentParameters& p = job.parameters.segment;
    GetOptional(seg, "smoothing_sigma_mm", p.smoothing_sigma_mm);
    GetOptional(seg, "sensitivity", p.sensitivity);
    GetOptional(seg, "min_seed_mm3", p.min_seed_mm3);
    GetOptional(seg, "min_fragment_mm3", p.min_fragment_mm3);
    GetOptional(seg, "max_region_mm3", p.max_region_mm3);
    GetOptional(seg, "merge_density_fraction", p.merge_density_fraction);
    GetOptional(seg, "merge_contact_ratio", p.merge_contact_ratio);
    GetOptional(seg, "boundary_passes", p.boundary_passes);
    for (const json& s : j.at("stages")) {
      StageRecord stage;
      stage.name = s.at("name").get<std::string>();
      const std::string name = s.at("state").get<std::string>();
      bool known = false;
      for (size_t i = 0; i < kStageStateNames.size(); ++i) {
        if (kStageStateNames[i] == name) {
          stage.state = static_cast<StageState>(i);
          known = true;
        }
      }
      if (!known) return MakeApiError(ApiCode::kDataLoss, "job record " + job.id + ": unknown stage state");
      stage.progress = s.value("progress", 0.0);
      stage.message = s.value("message", "");
      stage.start_ms = s.value("start_ms", int64_t{0});
      stage.end_ms = s.value("end_ms", int64_t{0});
      stage.error = FailureFromJson(s.at("error"));
      job.stages.push_back(std::move(stage));
    }
    for (const json& s : j.at("series")) {
      SeriesRecord series;
      const auto role = SeriesRoleFromName(s.at("role").get<std::string>());
      if (!role) return MakeApiError(ApiCode::kDataLoss, "job record " + job.id + ": unknown series role");
      series.role = *role;
      series.committed = s.value("committed", false);
      series.files = s.value("files", 0);
      series.bytes = s.value("bytes", int64_t{0});
      series.series_instance_uid = s.value("series_instance_uid", "");
      series.dimensions = s.at("dimensions").get<std::array<int, 3>>();
      series.spacing_mm = s.at("spacing_mm").get<std::array<double, 3>>();
      series.warnings = s.value("warnings", std::vector<std::string>{});
      job.series.push_back(std::move(series));
    }
    job.create_ms = j.value("create_ms", int64_t{0});
    job.update_ms = j.value("update_ms", int64_t{0});
    job.error = FailureFromJson(j.at("error"));
    job.cancel_requested = j.value("cancel_requested", false);
    return job;
  } catch (const nlohmann::json::exception& e) {
    return MakeApiError(ApiCode::kDataLoss, std::string("job record does not parse: ") + e.what());
  }
}

int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace fracrecon::server
