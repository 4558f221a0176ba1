// The REST adapter's multi-file DICOM ingests, kept apart from the routing in
// rest_server.cc:
//   POST /v1/jobs/{id}/series/{role}/files   multipart/form-data: `file` parts
//        (with a filename) paired in order with `sha256` fields, each file
//        stored and verified like a raw PUT; answers UploadSeriesResponse.
//   POST /dicomweb/studies[/{study}]         DICOMweb STOW-RS (PS3.18 10.5):
//        multipart/related; type="application/dicom", one Part-10 instance per
//        part, into the received-series store (as if pushed over C-STORE);
//        answers the Store Instances Response Module as DICOM JSON with
//        200 (all stored), 202 (some) or 409 (none).
// A malformed body (no boundary, unterminated part, too many parts, ...) is
// kInvalidArgument (400 problem details).
#pragma once

#include <string>
#include <string_view>

#include "server/api/multipart.h"
#include "server/core/caller.h"
#include "server/core/metrics.h"
#include "server/core/received_series_store.h"
#include "server/core/reconstruction_service.h"

namespace fracrecon::server {

// A response other than problem details: status, media type, body.
struct IngestAnswer {
  int http_status = 200;
  std::string content_type = "application/json";
  std::string body = {};
  int stored = 0;   // STOW-RS: instances stored durably ...
  int refused = 0;  // ... and refused (for the audit log)
};

ApiResult<IngestAnswer> UploadMultipartFiles(ReconstructionService& core, const Caller& caller,
                                             const std::string& job_id, SeriesRole role,
                                             std::string_view content_type, std::string_view body,
                                             const MultipartLimits& limits);

// `study_uid` is the {study} of the target URI (empty for /dicomweb/studies).
// kFailedPrecondition when `store` is null (no received-series store configured).
ApiResult<IngestAnswer> StoreInstancesStowRs(ReceivedSeriesStore* store, Metrics& metrics,
                                             std::string_view content_type, std::string_view body,
                                             std::string_view study_uid, const MultipartLimits& limits);

}  // namespace fracrecon::server
