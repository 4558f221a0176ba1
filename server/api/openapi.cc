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
    "/v1/jobs/{job_id}/series/{role}:commit": {"post": {"summary": "CommitSeries", "responses": {"200": {"description": "Series"}, "400": {"$ref": "#/components/responses/Problem"}}}},
    "/v1/jobs/{job_id}/events": {"get": {"summary": "WatchJob as server-sent events (data: JobEvent JSON)", "responses": {"200": {"description": "text/event-stream"}}}},
    "/v1/jobs/{job_id}/result": {"get": {"summary": "GetResult", "responses": {"200": {"description": "JobResult"}}}},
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
    "responses": {"Problem": {"description": "RFC 7807 problem details", "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}}}
  }
})json";
  return kDocument;
}

}  // namespace fracrecon::server
