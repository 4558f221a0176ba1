// AdjustFragment end to end on 127.0.0.1 (ephemeral ports): a phantom job runs
// the whole pipeline; one fragment is put at its solved pose moved by a small
// known offset, fixed, over gRPC (revision 2: exactly at that pose, revision 1
// still readable, with its files under revisions/1/), then another fragment is
// adjusted over REST as an initial pose (revision 3: the earlier fixed pose
// stays), then that fragment is put at one of its candidate poses by number
// (revision 4). Bad inputs are refused with the status that names the
// problem, and a refused adjustment adds no revision.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "engine/core/rigid_transform.h"
#include "engine/phantom/case_writer.h"
#include "engine/phantom/phantom.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/api/grpc_service.h"
#include "server/api/proto_convert.h"
#include "server/api/rest_server.h"
#include "server/core/job_manager.h"
#include "server/core/local_artifact_store.h"
#include "server/core/reconstruction_service.h"
#include "server/core/sha256.h"
#include "server/core/sqlite_job_store.h"
#include "server/core/stages.h"
#include "tests/integration/server_grpc_upload.h"
#include "tests/integration/server_phantom_case.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using fracrecon::testing::ReadFile;
using nlohmann::json;
using namespace std::chrono_literals;

Eigen::Matrix4d FromProtoMatrix(const v1::Matrix4& m) {
  Eigen::Matrix4d out = Eigen::Matrix4d::Zero();
  for (int k = 0; k < m.values_size() && k < 16; ++k) out(k / 4, k % 4) = m.values(k);
  return out;
}

void ToProtoMatrix(const Eigen::Matrix4d& m, v1::Matrix4* out) {
  out->clear_values();
  for (int k = 0; k < 16; ++k) out->add_values(m(k / 4, k % 4));
}

const v1::Fragment* FindFragment(const v1::JobResult& r, const std::string& id) {
  for (const v1::Fragment& f : r.result().fragments()) {
    if (f.id() == id) return &f;
  }
  return nullptr;
}

class ServerAdjustTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::make_unique<testing::TempDir>("adjust");
    store_ = std::move(SqliteJobStore::Open(dir_->path() / "jobs.db")).value();
    artifacts_ = std::make_unique<LocalArtifactStore>(dir_->path());
    manager_ = std::make_unique<JobManager>(*store_, *artifacts_, DefaultPipeline(),
                                            JobManagerOptions{.max_concurrent_jobs = 1}, &metrics_);
    ASSERT_TRUE(manager_->Start().ok());
    service_ = std::make_unique<ReconstructionService>(*store_, *artifacts_, *manager_, metrics_);
    auto server = GrpcServer::Start(*service_, {.listen = "127.0.0.1:0", .enable_reflection = false});
    ASSERT_TRUE(server.ok()) << server.error().message;
    server_ = std::move(server).value();
    auto rest = RestServer::Start(*service_, {.address = "127.0.0.1", .port = 0});
    ASSERT_TRUE(rest.ok()) << rest.error().message;
    rest_ = std::move(rest).value();
    stub_ = v1::Reconstruction::NewStub(
        grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()), grpc::InsecureChannelCredentials()));
  }
  void TearDown() override {
    stub_.reset();
    if (rest_) rest_->Stop();
    if (server_) server_->Shutdown();
    if (manager_) manager_->Shutdown();
  }

  std::unique_ptr<grpc::ClientContext> Context(std::chrono::seconds timeout = 120s) {
    auto context = std::make_unique<grpc::ClientContext>();
    context->set_deadline(std::chrono::system_clock::now() + timeout);
    return context;
  }

  void UploadAndCommit(const std::string& job_id, v1::SeriesRole role, const fs::path& dir) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    ASSERT_NO_FATAL_FAILURE(fracrecon::testing::UploadWholeFiles(*stub_, job_id, role, files));
    v1::CommitSeriesRequest commit;
    commit.set_job_id(job_id);
    commit.set_role(role);
    v1::Series series;
    const grpc::Status committed = stub_->CommitSeries(Context().get(), commit, &series);
    ASSERT_TRUE(committed.ok()) << committed.error_message();
  }

  grpc::Status Adjust(const std::string& job_id, const std::string& fragment_id, const Eigen::Matrix4d& pose,
                      bool fix, v1::JobResult* out, int values = 16) {
    v1::AdjustFragmentRequest request;
    request.set_job_id(job_id);
    request.set_fragment_id(fragment_id);
    ToProtoMatrix(pose, request.mutable_transform());
    while (request.transform().values_size() > values) request.mutable_transform()->mutable_values()->RemoveLast();
    request.set_fix_pose(fix);
    return stub_->AdjustFragment(Context().get(), request, out);
  }

  grpc::Status Result(const std::string& job_id, int revision, v1::JobResult* out) {
    v1::GetResultRequest request;
    request.set_job_id(job_id);
    request.set_revision(revision);
    return stub_->GetResult(Context().get(), request, out);
  }

  std::string Download(const std::string& job_id, const std::string& path) {
    v1::DownloadArtifactRequest request;
    request.set_job_id(job_id);
    request.set_path(path);
    auto context = Context();
    auto reader = stub_->DownloadArtifact(context.get(), request);
    v1::ArtifactChunk chunk;
    std::string bytes;
    while (reader->Read(&chunk)) bytes += chunk.data();
    EXPECT_TRUE(reader->Finish().ok()) << path;
    return bytes;
  }

  // One HTTP/1.1 request to the REST adapter: status and body.
  std::pair<int, std::string> Http(http::verb method, const std::string& target, const std::string& body) {
    asio::io_context io;
    asio::ip::tcp::socket socket(io);
    socket.connect({asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(rest_->port())});
    http::request<http::string_body> req{method, target, 11};
    req.set(http::field::host, "127.0.0.1");
    req.set(http::field::content_type, "application/json");
    req.body() = body;
    req.prepare_payload();
    http::write(socket, req);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(64 << 20);
    http::read(socket, buffer, parser);
    return {parser.get().result_int(), parser.get().body()};
  }

  std::unique_ptr<testing::TempDir> dir_;
  std::unique_ptr<SqliteJobStore> store_;
  std::unique_ptr<LocalArtifactStore> artifacts_;
  Metrics metrics_;
  std::unique_ptr<JobManager> manager_;
  std::unique_ptr<ReconstructionService> service_;
  std::unique_ptr<GrpcServer> server_;
  std::unique_ptr<RestServer> rest_;
  std::unique_ptr<v1::Reconstruction::Stub> stub_;
};

TEST_F(ServerAdjustTest, AdjustedFragmentIsANewRevisionAtTheGivenPoseAndTheOldOneStaysReadable) {
  const auto t0 = std::chrono::steady_clock::now();
  testing::TempDir case_dir("case");
  const auto generated = testing::WriteSmallPhantomCase(case_dir.path(), 3, 4);
  ASSERT_TRUE(generated);

  v1::CreateJobRequest create;
  create.set_request_id("adjust-1");
  v1::Job job;
  ASSERT_TRUE(stub_->CreateJob(Context().get(), create, &job).ok());
  const std::string id = job.job_id();
  UploadAndCommit(id, v1::SERIES_ROLE_FRACTURED, case_dir / "fractured");
  UploadAndCommit(id, v1::SERIES_ROLE_INTACT, case_dir / "intact");

  // Not finished yet: refused, naming the state.
  {
    v1::JobResult out;
    const grpc::Status early = Adjust(id, "F2", Eigen::Matrix4d::Identity(), true, &out);
    EXPECT_EQ(early.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << early.error_message();
    EXPECT_NE(early.error_message().find("created"), std::string::npos) << early.error_message();
  }

  v1::StartJobRequest start;
  start.set_job_id(id);
  v1::Job started;
  ASSERT_TRUE(stub_->StartJob(Context().get(), start, &started).ok());
  v1::WatchJobRequest watch;
  watch.set_job_id(id);
  auto watch_context = Context(600s);
  auto events = stub_->WatchJob(watch_context.get(), watch);
  v1::JobEvent event, last;
  while (events->Read(&event)) last = event;
  ASSERT_TRUE(events->Finish().ok());
  ASSERT_EQ(last.state(), v1::JOB_STATE_SUCCEEDED) << last.error().stage() << ": " << last.error().message();
  const double pipeline_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  v1::JobResult first;
  ASSERT_TRUE(Result(id, 0, &first).ok());
  EXPECT_EQ(first.revision(), 1);
  EXPECT_EQ(first.latest_revision(), 1);
  ASSERT_TRUE(first.has_result());
  const std::string base = first.result().base_fragment();
  // The tibial fragments other than the base are the adjustable ones; take
  // the first placed one (else the first at all).
  std::vector<std::string> movable;
  for (const v1::Fragment& f : first.result().fragments()) {
    if (f.id() != base && f.bone() == "tibia") movable.push_back(f.id());
  }
  ASSERT_GE(movable.size(), 2u) << "the phantom needs two non-base tibial fragments";
  std::stable_partition(movable.begin(), movable.end(),
                        [&](const std::string& f) { return FindFragment(first, f)->status() == "placed"; });
  const std::string target = movable[0], other = movable[1];
  const Eigen::Matrix4d before = FromProtoMatrix(FindFragment(first, target)->transform());
  const Eigen::Matrix4d other_before = FromProtoMatrix(FindFragment(first, other)->transform());
  // The solved pose moved by 2 degrees and (0.6, -0.4, 0.3) mm.
  const RigidTransform offset =
      RigidTransform::FromAxisAngle(Eigen::Vector3d(1, 2, 0.5).normalized(), 2.0 * M_PI / 180.0,
                                    Eigen::Vector3d(0.6, -0.4, 0.3));
  const Eigen::Matrix4d given = offset.ToMatrix4() * before;

  // Bad inputs; none adds a revision.
  {
    v1::JobResult out;
    grpc::Status s = Adjust("j-000000000000000000000000", target, given, true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << s.error_message();
    s = Adjust(id, "F99", given, true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::NOT_FOUND) << s.error_message();
    EXPECT_NE(s.error_message().find("F99"), std::string::npos) << s.error_message();
    s = Adjust(id, base, given, true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("base"), std::string::npos) << s.error_message();
    s = Adjust(id, "tibia", given, true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("fragment_id"), std::string::npos) << s.error_message();
    Eigen::Matrix4d scaled = given;
    scaled.topLeftCorner<3, 3>() *= 1.05;
    s = Adjust(id, target, scaled, true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("transform"), std::string::npos) << s.error_message();
    EXPECT_NE(s.error_message().find("not rigid"), std::string::npos) << s.error_message();
    Eigen::Matrix4d mirrored = given;
    mirrored.col(0).head<3>() *= -1.0;  // orthonormal but a reflection
    s = Adjust(id, target, mirrored, true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    s = Adjust(id, target, given, true, &out, /*values=*/15);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("transform"), std::string::npos) << s.error_message();
    EXPECT_NE(s.error_message().find("15"), std::string::npos) << s.error_message();
    Eigen::Matrix4d not_finite = given;
    not_finite(0, 3) = std::nan("");
    s = Adjust(id, target, not_finite, true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    v1::JobResult still;
    ASSERT_TRUE(Result(id, 0, &still).ok());
    EXPECT_EQ(still.latest_revision(), 1);
    EXPECT_EQ(Result(id, 2, &still).error_code(), grpc::StatusCode::NOT_FOUND);
  }

  // Fixed at the given pose over gRPC: revision 2.
  const auto t_adjust = std::chrono::steady_clock::now();
  v1::JobResult second;
  const grpc::Status adjusted = Adjust(id, target, given, /*fix=*/true, &second);
  ASSERT_TRUE(adjusted.ok()) << adjusted.error_message();
  const double adjust_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_adjust).count();
  EXPECT_EQ(second.revision(), 2);
  EXPECT_EQ(second.latest_revision(), 2);
  ASSERT_TRUE(second.has_result());
  ASSERT_NE(FindFragment(second, target), nullptr);
  EXPECT_EQ(FindFragment(second, target)->status(), "placed");
  const Eigen::Matrix4d at = FromProtoMatrix(FindFragment(second, target)->transform());
  EXPECT_LT((at - given).cwiseAbs().maxCoeff(), 1e-9) << "the fixed fragment is not at the given pose:\n" << at;
  EXPECT_GT((at - before).cwiseAbs().maxCoeff(), 0.1) << "the pose did not change";
  EXPECT_EQ(second.result().fragments_size(), first.result().fragments_size());
  EXPECT_EQ(second.result().base_fragment(), base);
  // The series' summary carries over although the adjustment read no series.
  EXPECT_EQ(second.result().inputs().fractured().series_instance_uid(),
            first.result().inputs().fractured().series_instance_uid());
  EXPECT_EQ(second.result().timings_s().count("adjust"), 1u);
  // GetResult answers the latest; the reduced surface moved with the pose.
  v1::JobResult latest;
  ASSERT_TRUE(Result(id, 0, &latest).ok());
  EXPECT_EQ(latest.revision(), 2);
  EXPECT_LT((FromProtoMatrix(FindFragment(latest, target)->transform()) - given).cwiseAbs().maxCoeff(), 1e-9);
  const std::string reduced_top = Download(id, "reduced/" + target + ".stl");
  const std::string reduced_old = Download(id, "revisions/1/reduced/" + target + ".stl");
  ASSERT_GT(reduced_top.size(), 84u);
  EXPECT_EQ(reduced_top.size(), reduced_old.size());
  EXPECT_NE(reduced_top, reduced_old);

  // Revision 1 is still readable, unchanged, its files under revisions/1/.
  v1::JobResult old;
  ASSERT_TRUE(Result(id, 1, &old).ok());
  EXPECT_EQ(old.revision(), 1);
  EXPECT_EQ(old.latest_revision(), 2);
  EXPECT_EQ((FromProtoMatrix(FindFragment(old, target)->transform()) - before).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(old.result().global_alignment_error_mm(), first.result().global_alignment_error_mm());
  ASSERT_GT(old.artifacts_size(), 0);
  for (const v1::Artifact& a : old.artifacts()) EXPECT_EQ(a.path().rfind("revisions/1/", 0), 0u) << a.path();
  const json old_file = json::parse(Download(id, "revisions/1/result.json"));
  const json new_file = json::parse(Download(id, "result.json"));
  const json& old_target = *std::find_if(old_file["fragments"].begin(), old_file["fragments"].end(),
                                         [&](const json& f) { return f["id"] == target; });
  const json& new_target = *std::find_if(new_file["fragments"].begin(), new_file["fragments"].end(),
                                         [&](const json& f) { return f["id"] == target; });
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(old_target["transform"][r][c].get<double>(), before(r, c));
      EXPECT_NEAR(new_target["transform"][r][c].get<double>(), given(r, c), 1e-9);
    }
  }
  const json record = json::parse(Download(id, "revisions/2/adjust.json"));
  EXPECT_EQ(record["fragment_id"], target);
  EXPECT_EQ(record["fix_pose"], true);
  EXPECT_EQ(record["based_on"], 1);

  // Over REST: the other fragment as an initial pose (global alignment may
  // move it): revision 3; the fragment fixed in revision 2 stays where it was put.
  const RigidTransform nudge = RigidTransform::FromAxisAngle(Eigen::Vector3d(0, 0, 1), 1.0 * M_PI / 180.0,
                                                             Eigen::Vector3d(0.3, 0.2, -0.2));
  v1::AdjustFragmentRequest body;
  ToProtoMatrix(nudge.ToMatrix4() * other_before, body.mutable_transform());
  body.set_fix_pose(false);
  const auto [status, text] = Http(http::verb::post, "/v1/jobs/" + id + "/fragments/" + other + ":adjust", ToJson(body));
  ASSERT_EQ(status, 200) << text;
  v1::JobResult third;
  ASSERT_TRUE(FromJson(text, third).ok()) << text;
  EXPECT_EQ(third.revision(), 3);
  EXPECT_EQ(third.latest_revision(), 3);
  EXPECT_LT((FromProtoMatrix(FindFragment(third, target)->transform()) - given).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(FindFragment(third, other)->status(), "placed");
  const auto [rest_old, rest_old_text] = Http(http::verb::get, "/v1/jobs/" + id + "/result?revision=2", "");
  ASSERT_EQ(rest_old, 200) << rest_old_text;
  v1::JobResult second_again;
  ASSERT_TRUE(FromJson(rest_old_text, second_again).ok());
  EXPECT_EQ(second_again.revision(), 2);
  EXPECT_EQ(FromProtoMatrix(FindFragment(second_again, other)->transform()),
            FromProtoMatrix(FindFragment(second, other)->transform()));
  // REST errors are RFC 7807 problem details naming the field.
  {
    const auto [code, problem] =
        Http(http::verb::post, "/v1/jobs/" + id + "/fragments/" + other + ":adjust", R"({"transform":{"values":[1,0,0]}})");
    EXPECT_EQ(code, 400);
    const json p = json::parse(problem);
    EXPECT_EQ(p["code"], "INVALID_ARGUMENT");
    EXPECT_NE(p["detail"].get<std::string>().find("transform"), std::string::npos) << problem;
    const auto [missing, missing_text] = Http(http::verb::get, "/v1/jobs/" + id + "/result?revision=7", "");
    EXPECT_EQ(missing, 404) << missing_text;
  }

  // A candidate pose by number. The phantom's fragments were all placed or
  // not, so `other` is given two candidate poses in the latest revision's
  // solve.json, as a search refusing it as ambiguous would have kept them.
  const Eigen::Matrix4d candidate_1 = FromProtoMatrix(FindFragment(third, other)->transform());
  const Eigen::Matrix4d candidate_2 =
      RigidTransform::FromAxisAngle(Eigen::Vector3d(0, 1, 0), 3.0 * M_PI / 180.0,
                                    Eigen::Vector3d(-0.5, 0.4, 0.8))
          .ToMatrix4() *
      candidate_1;
  {
    const auto result_dir = artifacts_->ResultDirectory(id);
    ASSERT_TRUE(result_dir.ok());
    const fs::path solve_json = result_dir.value() / "revisions" / "3" / "solve.json";
    json solve = json::parse(ReadFile(solve_json));
    bool found = false;
    for (json& f : solve["fragments"]) {
      if (f["id"] != other) continue;
      found = true;
      f["candidate_transforms"] = json::array();
      for (const Eigen::Matrix4d* m : {&candidate_1, &candidate_2}) {
        json rows = json::array();
        for (int r = 0; r < 4; ++r) rows.push_back({(*m)(r, 0), (*m)(r, 1), (*m)(r, 2), (*m)(r, 3)});
        f["candidate_transforms"].push_back(rows);
      }
    }
    ASSERT_TRUE(found);
    std::ofstream(solve_json) << solve.dump(2);
  }
  const auto adjust_candidate = [&](const std::string& fragment, int candidate, bool with_transform,
                                    v1::JobResult* out) {
    v1::AdjustFragmentRequest request;
    request.set_job_id(id);
    request.set_fragment_id(fragment);
    request.set_candidate(candidate);
    if (with_transform) ToProtoMatrix(candidate_2, request.mutable_transform());
    request.set_fix_pose(true);
    return stub_->AdjustFragment(Context().get(), request, out);
  };
  {
    v1::JobResult out;
    grpc::Status s = adjust_candidate(other, 2, /*with_transform=*/true, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("not both"), std::string::npos) << s.error_message();
    s = adjust_candidate(other, 3, false, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("1..2 expected"), std::string::npos) << s.error_message();
    EXPECT_EQ(s.error_message().find(dir_->path().string()), std::string::npos) << s.error_message();
    s = adjust_candidate(target, 1, false, &out);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
    EXPECT_NE(s.error_message().find("kept 0 candidate"), std::string::npos) << s.error_message();
    const auto [code, problem] =
        Http(http::verb::post, "/v1/jobs/" + id + "/fragments/" + other + ":adjust", R"({"candidate": -1})");
    EXPECT_EQ(code, 400) << problem;
    EXPECT_NE(json::parse(problem)["detail"].get<std::string>().find("candidate"), std::string::npos)
        << problem;
    v1::JobResult still;
    ASSERT_TRUE(Result(id, 0, &still).ok());
    EXPECT_EQ(still.latest_revision(), 3);
  }
  v1::JobResult fourth;
  const grpc::Status picked = adjust_candidate(other, 2, false, &fourth);
  ASSERT_TRUE(picked.ok()) << picked.error_message();
  EXPECT_EQ(fourth.revision(), 4);
  EXPECT_LT((FromProtoMatrix(FindFragment(fourth, other)->transform()) - candidate_2).cwiseAbs().maxCoeff(),
            1e-9);
  EXPECT_LT((FromProtoMatrix(FindFragment(fourth, target)->transform()) - given).cwiseAbs().maxCoeff(), 1e-9);
  const json picked_record = json::parse(Download(id, "revisions/4/adjust.json"));
  EXPECT_EQ(picked_record["candidate"], 2);
  EXPECT_EQ(picked_record["based_on"], 3);
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c)
      EXPECT_NEAR(picked_record["transform"][r][c].get<double>(), candidate_2(r, c), 1e-12);
  }
  std::cout << "[ measure ] pipeline " << pipeline_s << " s, one adjustment (gRPC) " << adjust_s << " s\n";
}

}  // namespace
}  // namespace fracrecon::server
