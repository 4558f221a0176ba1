#include "server/api/rest_ingest.h"

#include <algorithm>
#include <cctype>

#include <nlohmann/json.hpp>

#include "server/api/proto_convert.h"
#include "server/core/status_table.h"
#include "server/dicom/instance_ingest.h"

namespace fracrecon::server {
namespace {

using nlohmann::json;

ApiResult<std::vector<MultipartPart>> ParseBody(std::string_view content_type, std::string_view body,
                                                const std::string& expected_type, const MultipartLimits& limits,
                                                HeaderValue* media = nullptr) {
  FRACRECON_API_ASSIGN_OR_RETURN(HeaderValue type, ParseHeaderValue(content_type));
  if (type.value != expected_type) {
    return MakeApiError(ApiCode::kInvalidArgument,
                        "Content-Type is '" + type.value.substr(0, 80) + "', expected " + expected_type);
  }
  FRACRECON_API_ASSIGN_OR_RETURN(std::vector<MultipartPart> parts,
                                 ParseMultipart(body, type.Parameter("boundary"), limits));
  if (media != nullptr) *media = std::move(type);
  return parts;
}

// DICOM JSON (PS3.18 F.2) attribute helpers; an absent value is an empty attribute.
json Attribute(const char* vr, const std::string& value) {
  json a{{"vr", vr}};
  if (!value.empty()) a["Value"] = json::array({value});
  return a;
}

json Problem415(const std::string& detail) {
  const StatusRow& row = StatusFor(ApiCode::kInvalidArgument);
  return json{{"type", "https://fracrecon.example/problems/" + std::string(row.name)},
              {"title", "Unsupported media type"},
              {"status", 415},
              {"detail", detail},
              {"code", row.name}};
}

}  // namespace

ApiResult<IngestAnswer> UploadMultipartFiles(ReconstructionService& core, const Caller& caller,
                                             const std::string& job_id, SeriesRole role,
                                             std::string_view content_type, std::string_view body,
                                             const MultipartLimits& limits) {
  FRACRECON_API_ASSIGN_OR_RETURN(std::vector<MultipartPart> parts,
                                 ParseBody(content_type, body, "multipart/form-data", limits));
  // `file` parts carry the files, `sha256` fields their digests, paired in order
  // (what a browser's FormData gives: append(file) then append(sha256)).
  struct File {
    std::string name;
    std::string_view data;
  };
  std::vector<File> files;
  std::vector<std::string> digests;
  for (size_t i = 0; i < parts.size(); ++i) {
    const std::string where = "form part " + std::to_string(i + 1);
    FRACRECON_API_ASSIGN_OR_RETURN(HeaderValue disposition,
                                   ParseHeaderValue(parts[i].Header("content-disposition")));
    if (disposition.value != "form-data")
      return MakeApiError(ApiCode::kInvalidArgument, where + ": Content-Disposition must be form-data");
    const std::string name = disposition.Parameter("name");
    if (name == "file") {
      const std::string filename = disposition.Parameter("filename");
      if (filename.empty())
        return MakeApiError(ApiCode::kInvalidArgument, where + ": a file part needs a filename");
      files.push_back({filename, parts[i].body});
    } else if (name == "sha256") {
      digests.emplace_back(parts[i].body);
    } else {
      return MakeApiError(ApiCode::kInvalidArgument,
                          where + ": unknown field '" + name.substr(0, 64) + "' (expected file or sha256)");
    }
  }
  if (files.empty()) return MakeApiError(ApiCode::kInvalidArgument, "no file parts in the form");
  if (digests.size() != files.size()) {
    return MakeApiError(ApiCode::kInvalidArgument, std::to_string(files.size()) + " file parts but " +
                                                       std::to_string(digests.size()) +
                                                       " sha256 fields: give one SHA-256 per file");
  }
  // One session, as one gRPC UploadSeries stream: files before a failing one stay stored.
  auto session = core.BeginUpload(caller);
  for (size_t i = 0; i < files.size(); ++i) {
    FRACRECON_API_RETURN_IF_ERROR(session->Write({.job_id = job_id,
                                                  .role = role,
                                                  .file_name = files[i].name,
                                                  .offset = 0,
                                                  .data = files[i].data,
                                                  .finish_file = true,
                                                  .sha256 = digests[i]}));
  }
  v1::UploadSeriesResponse out;
  for (const UploadFileState& f : session->completed()) {
    v1::UploadedFile* file = out.add_files();
    file->set_role(ToProto(role));
    file->set_file_name(f.name);
    file->set_size(f.size);
    file->set_sha256(f.sha256);
  }
  out.set_bytes_received(session->bytes_received());
  return IngestAnswer{.http_status = 201, .content_type = "application/json", .body = ToJson(out)};
}

ApiResult<IngestAnswer> StoreInstancesStowRs(ReceivedSeriesStore* store, Metrics& metrics,
                                             std::string_view content_type, std::string_view body,
                                             std::string_view study_uid, const MultipartLimits& limits) {
  if (store == nullptr) {
    return MakeApiError(ApiCode::kFailedPrecondition,
                        "STOW-RS is not configured on this server (no received-series store)");
  }
  if (!study_uid.empty() && !IsDicomUid(study_uid))
    return MakeApiError(ApiCode::kInvalidArgument, "the study in the URI is not a DICOM UID");
  auto media = ParseHeaderValue(content_type);
  if (!media.ok()) return media.error();
  if (media->value != "multipart/related") {
    return IngestAnswer{.http_status = 415, .content_type = "application/problem+json",
                        .body = Problem415("STOW-RS takes multipart/related; type=\"application/dicom\", not '" +
                                           media->value.substr(0, 80) + "'")
                                    .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)};
  }
  std::string root_type = media->Parameter("type");
  std::transform(root_type.begin(), root_type.end(), root_type.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (root_type != "application/dicom") {
    // Metadata + bulk data (application/dicom+json / +xml) is not supported.
    return IngestAnswer{.http_status = 415, .content_type = "application/problem+json",
                        .body = Problem415("STOW-RS here takes Part-10 instances only: type=\"application/dicom\"")
                                    .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)};
  }
  FRACRECON_API_ASSIGN_OR_RETURN(std::vector<MultipartPart> parts,
                                 ParseMultipart(body, media->Parameter("boundary"), limits));
  json referenced = json::array(), failed = json::array();
  for (const MultipartPart& part : parts) {
    IngestedInstance instance;
    // RFC 2387: a part without Content-Type has the root type.
    const std::string part_type = part.Header("content-type");
    auto parsed = ParseHeaderValue(part_type.empty() ? "application/dicom" : part_type);
    if (!parsed.ok() || parsed->value != "application/dicom") {
      instance.failure_reason = kStowCannotUnderstand;
    } else {
      instance = IngestDicomInstance(*store, part.body, study_uid);
    }
    json item{{"00081150", Attribute("UI", instance.sop_class_uid)},
              {"00081155", Attribute("UI", instance.sop_instance_uid)}};
    if (instance.stored()) {
      item["00081190"] = json{{"vr", "UR"}};  // no WADO-RS retrieve here: empty (type 2)
      referenced.push_back(std::move(item));
    } else {
      item["00081197"] = json{{"vr", "US"}, {"Value", json::array({instance.failure_reason})}};
      failed.push_back(std::move(item));
    }
  }
  metrics.Add("fracrecon_stow_instances_total", static_cast<double>(referenced.size()), "outcome=\"stored\"");
  metrics.Add("fracrecon_stow_instances_total", static_cast<double>(failed.size()), "outcome=\"failed\"");
  json response{{"00081190", json{{"vr", "UR"}}}};
  if (!failed.empty()) response["00081198"] = json{{"vr", "SQ"}, {"Value", failed}};
  if (!referenced.empty()) response["00081199"] = json{{"vr", "SQ"}, {"Value", referenced}};
  const int status = failed.empty() ? 200 : referenced.empty() ? 409 : 202;
  return IngestAnswer{.http_status = status,
                      .content_type = "application/dicom+json",
                      .body = response.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace),
                      .stored = static_cast<int>(referenced.size()),
                      .refused = static_cast<int>(failed.size())};
}

}  // namespace fracrecon::server
