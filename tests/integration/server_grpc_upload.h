// One gRPC upload helper for the integration tests that send a whole series.
#pragma once

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/core/sha256.h"
#include "tests/integration/server_test_fixtures.h"

namespace fracrecon::testing {

// Sends every file whole in one UploadSeries stream, each with its SHA-256;
// fails the calling test on a refused write or a non-OK status.
inline void UploadWholeFiles(fracrecon::v1::Reconstruction::Stub& stub, const std::string& job_id,
                             fracrecon::v1::SeriesRole role, const std::vector<std::filesystem::path>& files,
                             std::chrono::seconds timeout = std::chrono::seconds(120)) {
  fracrecon::v1::UploadSeriesResponse response;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + timeout);
  auto writer = stub.UploadSeries(&context, &response);
  for (const std::filesystem::path& file : files) {
    const std::string data = ReadFile(file);
    fracrecon::v1::UploadSeriesRequest request;
    request.set_job_id(job_id);
    request.set_role(role);
    request.set_file_name(file.filename().string());
    request.set_data(data);
    request.set_finish_file(true);
    request.set_sha256(server::Sha256Hex(data));
    ASSERT_TRUE(writer->Write(request));
  }
  writer->WritesDone();
  const grpc::Status status = writer->Finish();
  ASSERT_TRUE(status.ok()) << status.error_message();
}

}  // namespace fracrecon::testing
