#include "server/api/proto_convert.h"

#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/time_util.h>
#include <nlohmann/json.hpp>

namespace fracrecon::server {
namespace {

google::protobuf::Timestamp Time(int64_t ms) { return google::protobuf::util::TimeUtil::MillisecondsToTimestamp(ms); }

v1::StageState ToProto(StageState state) {
  switch (state) {
    case StageState::kPending: return v1::STAGE_STATE_PENDING;
    case StageState::kRunning: return v1::STAGE_STATE_RUNNING;
    case StageState::kDone: return v1::STAGE_STATE_DONE;
    case StageState::kFailed: return v1::STAGE_STATE_FAILED;
    case StageState::kCancelled: return v1::STAGE_STATE_CANCELLED;
  }
  return v1::STAGE_STATE_UNSPECIFIED;
}

void Fill(const JobFailure& failure, v1::JobError* out) {
  out->set_code(failure.code);
  out->set_stage(failure.stage);
  out->set_message(failure.message);
}

}  // namespace

v1::JobState ToProto(JobState state) {
  switch (state) {
    case JobState::kCreated: return v1::JOB_STATE_CREATED;
    case JobState::kQueued: return v1::JOB_STATE_QUEUED;
    case JobState::kRunning: return v1::JOB_STATE_RUNNING;
    case JobState::kSucceeded: return v1::JOB_STATE_SUCCEEDED;
    case JobState::kFailed: return v1::JOB_STATE_FAILED;
    case JobState::kCancelled: return v1::JOB_STATE_CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

v1::SeriesRole ToProto(SeriesRole role) {
  return role == SeriesRole::kFractured ? v1::SERIES_ROLE_FRACTURED : v1::SERIES_ROLE_INTACT;
}

ApiResult<SeriesRole> FromProto(v1::SeriesRole role) {
  if (role == v1::SERIES_ROLE_FRACTURED) return SeriesRole::kFractured;
  if (role == v1::SERIES_ROLE_INTACT) return SeriesRole::kIntact;
  return MakeApiError(ApiCode::kInvalidArgument, "role: must be SERIES_ROLE_FRACTURED or SERIES_ROLE_INTACT");
}

ApiResult<JobState> FromProto(v1::JobState state) {
  switch (state) {
    case v1::JOB_STATE_CREATED: return JobState::kCreated;
    case v1::JOB_STATE_QUEUED: return JobState::kQueued;
    case v1::JOB_STATE_RUNNING: return JobState::kRunning;
    case v1::JOB_STATE_SUCCEEDED: return JobState::kSucceeded;
    case v1::JOB_STATE_FAILED: return JobState::kFailed;
    case v1::JOB_STATE_CANCELLED: return JobState::kCancelled;
    default: return MakeApiError(ApiCode::kInvalidArgument, "states: JOB_STATE_UNSPECIFIED is not a filter");
  }
}

v1::Series ToProto(const SeriesRecord& s) {
  v1::Series out;
  out.set_role(ToProto(s.role));
  out.set_committed(s.committed);
  out.set_files(s.files);
  out.set_bytes(s.bytes);
  out.set_series_instance_uid(s.series_instance_uid);
  for (int d : s.dimensions) out.add_dimensions(d);
  out.mutable_spacing_mm()->set_x(s.spacing_mm[0]);
  out.mutable_spacing_mm()->set_y(s.spacing_mm[1]);
  out.mutable_spacing_mm()->set_z(s.spacing_mm[2]);
  for (const std::string& w : s.warnings) out.add_warnings(w);
  return out;
}

v1::Job ToProto(const JobRecord& job) {
  v1::Job out;
  out.set_job_id(job.id);
  out.set_request_id(job.request_id);
  out.set_owner(job.owner);
  out.set_display_name(job.display_name);
  out.set_state(ToProto(job.state));
  out.set_current_stage(job.CurrentStage());
  for (const StageRecord& s : job.stages) {
    v1::Stage* stage = out.add_stages();
    stage->set_name(s.name);
    stage->set_state(ToProto(s.state));
    stage->set_progress(s.state == StageState::kDone ? 1.0 : s.progress);
    stage->set_message(s.message);
    if (s.start_ms > 0) *stage->mutable_start_time() = Time(s.start_ms);
    if (s.end_ms > 0) *stage->mutable_end_time() = Time(s.end_ms);
    if (s.start_ms > 0 && s.end_ms >= s.start_ms) stage->set_duration_s(static_cast<double>(s.end_ms - s.start_ms) / 1000.0);
    if (!s.error.empty()) Fill(s.error, stage->mutable_error());
  }
  for (const SeriesRecord& s : job.series) *out.add_series() = ToProto(s);
  v1::SegmentParameters* seg = out.mutable_parameters()->mutable_segment();
  const SegmentParameters& p = job.parameters.segment;
  if (p.smoothing_sigma_mm) seg->set_smoothing_sigma_mm(*p.smoothing_sigma_mm);
  if (p.sensitivity) seg->set_sensitivity(*p.sensitivity);
  if (p.min_seed_mm3) seg->set_min_seed_mm3(*p.min_seed_mm3);
  if (p.min_fragment_mm3) seg->set_min_fragment_mm3(*p.min_fragment_mm3);
  if (p.max_region_mm3) seg->set_max_region_mm3(*p.max_region_mm3);
  if (p.merge_density_fraction) seg->set_merge_density_fraction(*p.merge_density_fraction);
  if (p.merge_contact_ratio) seg->set_merge_contact_ratio(*p.merge_contact_ratio);
  if (p.boundary_passes) seg->set_boundary_passes(*p.boundary_passes);
  *out.mutable_create_time() = Time(job.create_ms);
  *out.mutable_update_time() = Time(job.update_ms);
  if (!job.error.empty()) Fill(job.error, out.mutable_error());
  out.set_cancel_requested(job.cancel_requested);
  out.set_progress(job.Progress());
  return out;
}

v1::JobEvent ToProto(const JobEvent& e) {
  v1::JobEvent out;
  out.set_job_id(e.job_id);
  out.set_sequence(e.sequence);
  *out.mutable_time() = Time(e.time_ms);
  out.set_state(ToProto(e.state));
  out.set_stage(e.stage);
  out.set_stage_state(ToProto(e.stage_state));
  out.set_stage_progress(e.stage_progress);
  out.set_progress(e.progress);
  out.set_message(e.message);
  if (!e.error.empty()) Fill(e.error, out.mutable_error());
  out.set_snapshot(e.snapshot);
  return out;
}

v1::JobResult ToProto(const JobResultInfo& r) {
  v1::JobResult out;
  out.set_job_id(r.job.id);
  out.set_revision(r.revision);
  out.set_latest_revision(r.latest_revision);
  out.set_state(ToProto(r.job.state));
  for (const ArtifactInfo& a : r.artifacts) {
    v1::Artifact* artifact = out.add_artifacts();
    artifact->set_path(a.path);
    artifact->set_size(a.size);
    artifact->set_stage(a.stage);
  }
  if (!r.result_json.empty()) {
    auto result = ResultFromJson(r.result_json);
    if (result.ok()) *out.mutable_result() = std::move(result).value();
  }
  return out;
}

v1::ListReceivedSeriesResponse ToProto(const std::vector<ReceivedSeries>& series) {
  v1::ListReceivedSeriesResponse out;
  for (const ReceivedSeries& s : series) {
    v1::ReceivedSeries* r = out.add_series();
    r->set_study_instance_uid(s.study_instance_uid);
    r->set_series_instance_uid(s.series_instance_uid);
    r->set_files(s.files);
    r->set_bytes(s.bytes);
    *r->mutable_last_received_time() = Time(s.last_received_ms);
    r->set_complete(s.complete);
  }
  return out;
}

CreateJobInput FromProto(const v1::CreateJobRequest& request) {
  return {.request_id = request.request_id(),
          .display_name = request.display_name(),
          .parameters = FromProto(request.parameters()),
          .fractured_series_instance_uid = request.fractured_series_instance_uid(),
          .intact_series_instance_uid = request.intact_series_instance_uid()};
}

AdjustFragmentInput FromProto(const v1::AdjustFragmentRequest& request) {
  return {.job_id = request.job_id(),
          .fragment_id = request.fragment_id(),
          .transform =
              std::vector<double>(request.transform().values().begin(), request.transform().values().end()),
          .fix_pose = request.fix_pose(),
          .candidate = request.candidate()};
}

JobParameters FromProto(const v1::JobParameters& parameters) {
  JobParameters out;
  const v1::SegmentParameters& s = parameters.segment();
  SegmentParameters& p = out.segment;
  if (s.has_smoothing_sigma_mm()) p.smoothing_sigma_mm = s.smoothing_sigma_mm();
  if (s.has_sensitivity()) p.sensitivity = s.sensitivity();
  if (s.has_min_seed_mm3()) p.min_seed_mm3 = s.min_seed_mm3();
  if (s.has_min_fragment_mm3()) p.min_fragment_mm3 = s.min_fragment_mm3();
  if (s.has_max_region_mm3()) p.max_region_mm3 = s.max_region_mm3();
  if (s.has_merge_density_fraction()) p.merge_density_fraction = s.merge_density_fraction();
  if (s.has_merge_contact_ratio()) p.merge_contact_ratio = s.merge_contact_ratio();
  if (s.has_boundary_passes()) p.boundary_passes = s.boundary_passes();
  return out;
}

ApiResult<v1::ReconstructionResult> ResultFromJson(const std::string& text) {
  // result.json writes vectors as [x, y, z] and matrices as nested lists; the
  // messages use Vec3 / Matrix4, so reshape before the JSON mapping.
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) return MakeApiError(ApiCode::kInternal, "result.json does not parse");
  auto vec3 = [](nlohmann::json& v) {
    if (v.is_array() && v.size() == 3) v = nlohmann::json{{"x", v[0]}, {"y", v[1]}, {"z", v[2]}};
  };
  auto series = [&](nlohmann::json& s) {
    if (s.is_object() && s.contains("spacing_mm")) vec3(s["spacing_mm"]);
  };
  if (j.contains("inputs")) {
    for (const char* role : {"fractured", "intact"}) {
      if (j["inputs"].contains(role)) series(j["inputs"][role]);
    }
  }
  if (j.contains("fragments") && j["fragments"].is_array()) {
    for (auto& f : j["fragments"]) {
      for (const char* key : {"centroid_mm", "displacement_vector_mm"}) {
        if (f.contains(key)) vec3(f[key]);
      }
      if (f.contains("transform") && f["transform"].is_array()) {
        nlohmann::json values = nlohmann::json::array();
        for (const auto& row : f["transform"]) {
          for (const auto& v : row) values.push_back(v);
        }
        f["transform"] = nlohmann::json{{"values", values}};
      }
    }
  }
  v1::ReconstructionResult result;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = true;
  const auto status = google::protobuf::util::JsonStringToMessage(j.dump(), &result, options);
  if (!status.ok()) return MakeApiError(ApiCode::kInternal, "result.json: " + std::string(status.message()));
  return result;
}

std::string ToJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(message, &out, options);
  return out;
}

ApiStatus FromJson(const std::string& json, google::protobuf::Message& message) {
  google::protobuf::util::JsonParseOptions options;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &message, options);
  if (!status.ok()) return MakeApiError(ApiCode::kInvalidArgument, "request body: " + std::string(status.message()));
  return {};
}

}  // namespace fracrecon::server
