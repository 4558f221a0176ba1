// The OpenAPI 3 description of the REST resources (rest_server.cc). Bodies are
// the Protobuf JSON mapping of proto/fracrecon/v1 with proto field names.
#include <string>

#include "server/api/rest_server.h"

namespace fracrecon::server {

const std::string& OpenApiDocument() {
  static const std::string kDocument = R"json({
  "openapi": "3.0.3",
  "info": {"title": "fracrecon", "version": "v1",
           "description": "Reconstruction jobs. Bodies are the Protobuf JSON mapping of fracrecon.v1 messages (proto field names). Errors are RFC 7807 application/problem+json."},
  "paths": {
    "/healthz": {"get": {"summary": "liveness", "security": [], "responses": {"200": {"description": "serving"}}}},
    "/metrics": {"get": {"summary": "Prometheus text metrics", "responses": {"200": {"description": "metrics"}}}},
    "/v1/jobs": {
      "post": {"summary": "CreateJob (idempotent by request_id)", "requestBody": {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/CreateJobRequest"}}}},
               "responses": {"201": {"description": "created Job"}, "200": {"description": "existing Job for this request_id"}, "400": {"$ref": "#/components/responses/Problem"}}},
      "get": {"summary": "ListJobs", "parameters": [
                {"name": "page_size", "in": "query", "schema": {"type": "integer"}},
                {"name": "page_token", "in": "query", "schema": {"type": "string"}},
                {"name": "state", "in": "query", "schema": {"type": "string", "enum": ["created","queued","running","succeeded","failed","cancelled"]}}],
              "responses": {"200": {"description": "ListJobsResponse"}}}},
    "/v1/jobs/{job_id}": {
      "get": {"summary": "GetJob", "responses": {"200": {"description": "Job"}, "404": {"$ref": "#/components/responses/Problem"}}},
      "delete": {"summary": "DeleteJob", "responses": {"204": {"description": "deleted"}, "409": {"$ref": "#/components/responses/Problem"}}}},
    "/v1/received-series": {"get": {"summary": "ListReceivedSeries: series pushed over DICOM C-STORE; POST /v1/jobs with fractured_series_instance_uid / intact_series_instance_uid makes a job of them",
                                    "parameters": [{"name": "complete_only", "in": "query", "schema": {"type": "boolean"}}],
                                    "responses": {"200": {"description": "ListReceivedSeriesResponse"}, "409": {"$ref": "#/components/responses/Problem"}}}},
    "/v1/jobs/{job_id}:start": {"post": {"summary": "StartJob", "responses": {"200": {"description": "Job"}}}},
    "/v1/jobs/{job_id}:cancel": {"post": {"summary": "CancelJob", "responses": {"200": {"description": "Job"}}}},
    "/v1/jobs/{job_id}/series/{role}/files/{file_name}": {
      "put": {"summary": "Upload one DICOM file (raw body); SHA-256 in ?sha256= or X-Content-SHA256",
              "requestBody": {"content": {"application/dicom": {}, "application/octet-stream": {}}},
              "responses": {"201": {"description": "UploadedFile"}, "400": {"$ref": "#/components/responses/Problem"}}},
      "get": {"summary": "QueryUpload: bytes stored so far", "responses": {"200": {"description": "QueryUploadResponse"}}}},
    "/v1/jobs/{job_id}/series/{role}/files": {
      "post": {"summary": "Upload several DICOM files in one multipart/form-data request: `file` parts (with a filename) paired in order with `sha256` fields (64 hex digits each); files before a failing one stay stored",
               "requestBody": {"content": {"multipart/form-data": {"schema": {"type": "object", "properties": {
                 "file": {"type": "array", "items": {"type": "string", "format": "binary"}},
                 "sha256": {"type": "array", "items": {"type": "string"}}}}}}},
               "responses": {"201": {"description": "UploadSeriesResponse"}, "400": {"$ref": "#/components/responses/Problem"}, "413": {"$ref": "#/components/responses/Problem"}}}},
    "/dicomweb/studies": {
      "post": {"summary": "DICOMweb STOW-RS (PS3.18 10.5): store Part-10 CT instances into the received series (as if pushed over C-STORE); a job is then created from them with fractured_series_instance_uid / intact_series_instance_uid",
               "requestBody": {"content": {"multipart/related; type=\"application/dicom\"": {"schema": {"type": "string", "format": "binary"}}}},
               "responses": {"200": {"$ref": "#/components/responses/StowResponse"}, "202": {"$ref": "#/components/responses/StowResponse"},
                             "409": {"$ref": "#/components/responses/StowResponse"}, "400": {"$ref": "#/components/responses/Problem"},
                             "413": {"$ref": "#/components/responses/Problem"}, "415": {"$ref": "#/components/responses/Problem"}}}},
    "/dicomweb/studies/{study}": {
      "post": {"summary": "STOW-RS into one study: instances of another study fail with FailureReason 0xC409",
               "parameters": [{"name": "study", "in": "path", "required": true, "schema": {"type": "string"}}],
               "requestBody": {"content": {"multipart/related; type=\"application/dicom\"": {"schema": {"type": "string", "format": "binary"}}}},
               "responses": {"200": {"$ref": "#/components/responses/StowResponse"}, "202": {"$ref": "#/components/responses/StowResponse"},
                             "409": {"$ref": "#/components/responses/StowResponse"}, "400": {"$ref": "#/components/responses/Problem"}}}},
    "/v1/jobs/{job_id}/series/{role}:commit": {"post": {"summary": "CommitSeries", "responses": {"200": {"description": "Series"}, "400": {"$ref": "#/components/responses/Problem"}}}},
    "/v1/jobs/{job_id}/events": {"get": {"summary": "WatchJob as server-sent events (data: JobEvent JSON)", "responses": {"200": {"description": "text/event-stream"}}}},
    "/v1/jobs/{job_id}/result": {"get": {"summary": "GetResult (the latest revision, or ?revision=N)",
                                         "parameters": [{"name": "revision", "in": "query", "required": false, "schema": {"type": "integer", "minimum": 0}, "description": "0 or absent = latest"}],
                                         "responses": {"200": {"description": "JobResult"}, "404": {"$ref": "#/components/responses/Problem"}}}},
    "/v1/jobs/{job_id}/fragments/{fragment_id}:adjust": {"post": {"summary": "AdjustFragment: a user's pose for one fragment (transform.values: 16 numbers, row-major 4x4 fractured -> reduced; or candidate: N, the fragment's candidate pose N in the latest revision's solve.json candidate_transforms; fix_pose) -> re-solve from global alignment -> a new result revision",
                                         "requestBody": {"content": {"application/json": {"schema": {"type": "object", "properties": {"transform": {"type": "object", "properties": {"values": {"type": "array", "items": {"type": "number"}, "minItems": 16, "maxItems": 16}}}, "candidate": {"type": "integer", "minimum": 1}, "fix_pose": {"type": "boolean"}}}}}},
                                         "responses": {"200": {"description": "JobResult (the new revision)"}, "400": {"$ref": "#/components/responses/Problem"}, "404": {"$ref": "#/components/responses/Problem"}, "409": {"$ref": "#/components/responses/Problem"}}}},
    "/v1/jobs/{job_id}/artifacts/{path}": {"get": {"summary": "DownloadArtifact", "responses": {"200": {"description": "the artifact's bytes"}}}}
  },
  "security": [{"bearerAuth": []}],
  "components": {
    "securitySchemes": {"bearerAuth": {"type": "http", "scheme": "bearer",
                                       "description": "a token from `fracrecond token create NAME`; /healthz and /v1/openapi.json need none"}},
    "schemas": {
      "CreateJobRequest": {"type": "object", "properties": {"request_id": {"type": "string"}, "display_name": {"type": "string"}, "parameters": {"type": "object"}, "fractured_series_instance_uid": {"type": "string"}, "intact_series_instance_uid": {"type": "string"}}},
      "Problem": {"type": "object", "properties": {"type": {"type": "string"}, "title": {"type": "string"}, "status": {"type": "integer"}, "detail": {"type": "string"}, "code": {"type": "string"}}}
    },
    "responses": {"StowResponse": {"description": "Store Instances Response Module (PS3.18 Annex I) as DICOM JSON: 00081199 ReferencedSOPSequence (stored), 00081198 FailedSOPSequence with 00081197 FailureReason; 200 all stored, 202 some, 409 none",
                                   "content": {"application/dicom+json": {"schema": {"type": "object"}}}},
                  "Problem": {"description": "RFC 7807 problem details", "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}}}
  }
})json";
  return kDocument;
}

}  // namespace fracrecon::server
