// Domain types (server/core) <-> fracrecon.v1 messages, shared by the gRPC and
// REST adapters. Protobuf only; no gRPC or HTTP.
#pragma once

#include <string>

#include "fracrecon/v1/reconstruction.pb.h"
#include "server/core/api_error.h"
#include "server/core/job.h"
#include "server/core/job_manager.h"
#include "server/core/reconstruction_service.h"

namespace fracrecon::server {

v1::Job ToProto(const JobRecord& job);
v1::Series ToProto(const SeriesRecord& series);
v1::JobEvent ToProto(const JobEvent& event);
v1::JobResult ToProto(const JobResultInfo& result);
v1::JobState ToProto(JobState state);
v1::SeriesRole ToProto(SeriesRole role);
v1::ListReceivedSeriesResponse ToProto(const std::vector<ReceivedSeries>& series);
// CreateJobRequest -> the core's input (both adapters).
CreateJobInput FromProto(const v1::CreateJobRequest& request);
AdjustFragmentInput FromProto(const v1::AdjustFragmentRequest& request);

JobParameters FromProto(const v1::JobParameters& parameters);
ApiResult<SeriesRole> FromProto(v1::SeriesRole role);
ApiResult<JobState> FromProto(v1::JobState state);

// result.json text -> ReconstructionResult (Protobuf JSON mapping; unknown
// fields ignored). kInternal when it does not parse.
ApiResult<v1::ReconstructionResult> ResultFromJson(const std::string& json);
// Protobuf JSON mapping with the proto field names (the REST body format).
std::string ToJson(const google::protobuf::Message& message);
ApiStatus FromJson(const std::string& json, google::protobuf::Message& message);

}  // namespace fracrecon::server
