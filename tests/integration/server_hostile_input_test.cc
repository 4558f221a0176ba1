// Hostile input against the real fracrecond (a child process on loopback): a
// corpus of malformed DICOM series made here from a small valid series
// (declared lengths past the end, sequences nested thousands deep, Rows x
// Columns that do not match the pixel data, mixed orientations, files that
// are not DICOM at all, truncated files, huge declared dimensions, wrong
// modality), each uploaded and committed through gRPC and through REST. Each
// must be refused with INVALID_ARGUMENT / HTTP 400 and a message that names
// the file and the problem; the server must stay up, and its peak resident
// memory (VmHWM) must stay under a bound. The valid series commits, as a
// control that the checks can tell the difference.
#include <algorithm>
#include <chrono>
#include <cstring>
#include <iostream>
#include <map>
#include <random>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>

#include "engine/io/dicom_writer.h"
#include "fracrecon/v1/reconstruction.grpc.pb.h"
#include "server/core/sha256.h"
#include "tests/integration/hostile_dicom.h"
#include "tests/integration/server_process.h"
#include "tests/integration/server_test_fixtures.h"
#include "tests/test_support.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using fracrecon::testing::ReadFile;
using namespace fracrecon::testing::hostile_dicom;
using fracrecon::testing::ServerProcess;
using fracrecon::testing::TempDir;
using nlohmann::json;

// Peak resident memory the server may reach over the whole corpus. It idles
// at a few tens of MiB; one slice of a 11585 x 11585 claim alone would be 256
// MiB and the volume 1 GiB, had it been allocated.
constexpr long kPeakRssBoundMib = 400;
constexpr int kSlices = 4;

struct File {
  std::string name;
  std::string bytes;
};

struct Case {
  std::string name;
  std::vector<File> files;
  std::string bad_file;                  // the file the message must name
  std::vector<std::string> any_problem;  // the message names one of these
};

// ---- building the corpus ------------------------------------------------------

std::string SliceName(int k) {
  char name[32];
  std::snprintf(name, sizeof name, "IM%05d.dcm", k + 1);
  return name;
}

bool LongLength(const std::string& b, size_t vr) {
  const std::string v = b.substr(vr, 2);
  for (const char* l : {"OB", "OD", "OF", "OL", "OV", "OW", "SQ", "SV", "UC", "UN", "UR", "UT", "UV"}) {
    if (v == l) return true;
  }
  return false;
}

// Offset of the top-level element (group, element) in an explicit-VR little
// endian Part 10 file (what WriteCtSeries writes), or npos.
size_t FindElement(const std::string& b, uint16_t group, uint16_t element) {
  size_t at = 132;
  while (at + 8 <= b.size()) {
    const uint16_t g = Le16(b, at), e = Le16(b, at + 2);
    if (g == group && e == element) return at;
    const bool long_length = LongLength(b, at + 4);
    const uint32_t length = long_length ? Le32(b, at + 8) : Le16(b, at + 6);
    if (length == 0xFFFFFFFFu) return std::string::npos;
    at += (long_length ? 12 : 8) + length;
  }
  return std::string::npos;
}

// Loads `bytes` with DCMTK, lets `edit` change the data set, and saves it.
template <typename Edit>
std::string Edited(const fs::path& scratch, const std::string& bytes, Edit edit) {
  { std::ofstream(scratch, std::ios::binary) << bytes; }
  DcmFileFormat format;
  EXPECT_TRUE(format.loadFile(scratch.string().c_str()).good());
  format.loadAllDataIntoMemory();
  edit(*format.getDataset());
  EXPECT_TRUE(format.saveFile(scratch.string().c_str(), EXS_LittleEndianExplicit).good());
  return ReadFile(scratch);
}

std::vector<File> ValidSeries(const fs::path& dir) {
  ImageGeometry g;
  g.size = {16, 16, kSlices};
  g.spacing_mm = {0.8, 0.8, 1.0};
  Volume v(g, -1000);
  for (size_t i = 0; i < v.voxels.size(); ++i)
    v.voxels[i] = static_cast<int16_t>(static_cast<int>((i * 37) % 2000) - 1000);
  io::CtSeriesMetadata metadata;
  metadata.uid_seed = 91;
  EXPECT_TRUE(io::WriteCtSeries(v, dir, metadata).ok());
  std::vector<File> files;
  for (int k = 0; k < kSlices; ++k) files.push_back({SliceName(k), ReadFile(dir / SliceName(k))});
  return files;
}

std::vector<Case> Corpus(const fs::path& dir) {
  const std::vector<File> valid = ValidSeries(dir / "valid");
  const fs::path scratch = dir / "scratch.dcm";
  std::vector<Case> corpus;
  const auto with = [&](int k, std::string bytes) {
    std::vector<File> files = valid;
    files[static_cast<size_t>(k)].bytes = std::move(bytes);
    return files;
  };
  const auto all = [&](auto edit) {
    std::vector<File> files = valid;
    for (File& f : files) f.bytes = Edited(scratch, f.bytes, edit);
    return files;
  };

  {  // A header element's 16-bit length runs past the end of the file.
    std::string b = valid[1].bytes;
    const size_t at = FindElement(b, 0x0008, 0x0060);  // Modality
    EXPECT_NE(at, std::string::npos);
    PutLe16(b, at + 6, 0xFFF0);
    corpus.push_back(
        {"header_length_past_end", with(1, b), SliceName(1), {"truncated", "corrupt", "past the end"}});
  }
  {  // PixelData declares 2 GiB in a 1 KiB file.
    std::string b = valid[2].bytes;
    const size_t at = FindElement(b, 0x7FE0, 0x0010);
    EXPECT_NE(at, std::string::npos);
    PutLe32(b, at + 8, 0x7FFFFFF0u);
    corpus.push_back(
        {"pixel_length_past_end", with(2, b), SliceName(2), {"truncated", "corrupt", "past the end"}});
  }
  {  // Sequences nested 20000 deep (undefined lengths) after the pixel data.
    corpus.push_back({"nested_undefined_20000",
                      with(0, valid[0].bytes + NestedUndefined(20000)),
                      SliceName(0),
                      {"nested more than 64 deep"}});
  }
  {  // ... and 3000 deep with explicit lengths.
    corpus.push_back({"nested_defined_3000",
                      with(3, valid[3].bytes + NestedDefined(3000)),
                      SliceName(3),
                      {"nested more than 64 deep"}});
  }
  corpus.push_back({"rows_columns_exceed_pixel_data",
                    all([](DcmDataset& d) { d.putAndInsertUint16(DCM_Rows, 20); }),
                    SliceName(0),
                    {"Rows x Columns do not match the pixel data"}});
  corpus.push_back({"huge_dimensions_65535",
                    all([](DcmDataset& d) {
                      d.putAndInsertUint16(DCM_Rows, 65535);
                      d.putAndInsertUint16(DCM_Columns, 65535);
                    }),
                    SliceName(0),
                    {"Rows x Columns do not match the pixel data"}});
  // Just under the engine's voxel guard (512 Mi voxels): 1 GiB if allocated.
  corpus.push_back({"huge_dimensions_under_voxel_guard",
                    all([](DcmDataset& d) {
                      d.putAndInsertUint16(DCM_Rows, 11585);
                      d.putAndInsertUint16(DCM_Columns, 11585);
                    }),
                    SliceName(0),
                    {"Rows x Columns do not match the pixel data"}});
  {  // One slice of another size.
    corpus.push_back(
        {"one_slice_other_size",
         with(2, Edited(scratch, valid[2].bytes, [](DcmDataset& d) { d.putAndInsertUint16(DCM_Rows, 8); })),
         SliceName(2),
         {"size", "Rows", "rows"}});
  }
  {  // Mixed orientations within the series.
    corpus.push_back({"mixed_orientation",
                      with(1, Edited(scratch, valid[1].bytes,
                                     [](DcmDataset& d) {
                                       d.putAndInsertString(DCM_ImageOrientationPatient, "0\\1\\0\\-1\\0\\0");
                                     })),
                      SliceName(1),
                      {"orientation"}});
  }
  {  // Not DICOM at all: text, random bytes, an empty file, a PNG.
    std::vector<File> text;
    for (int k = 0; k < kSlices; ++k) text.push_back({SliceName(k), "this is a note, not an image\n"});
    corpus.push_back({"all_text", text, SliceName(0), {"not a DICOM file"}});
    std::mt19937 rng(7);
    std::string noise(4096, '\0');
    for (char& c : noise) c = static_cast<char>(rng() & 0xFF);
    corpus.push_back({"random_bytes", with(1, noise), SliceName(1), {"not a DICOM file"}});
    corpus.push_back({"empty_file", with(3, ""), SliceName(3), {"not a DICOM file"}});
    corpus.push_back({"png",
                      with(0, std::string("\x89PNG\r\n\x1a\n", 8) + std::string(64, '\0')),
                      SliceName(0),
                      {"not a DICOM file"}});
    // A bare data set that starts like DICOM and then is garbage.
    corpus.push_back({"bare_garbage",
                      with(2, std::string("\x08\x00\x05\x00", 4) + noise),
                      SliceName(2),
                      {"unreadable", "truncated", "corrupt", "not a DICOM file", "not part of the series",
                       "without an image"}});
  }
  {  // Truncated files: inside the header, inside the pixel data.
    corpus.push_back({"truncated_header",
                      with(1, valid[1].bytes.substr(0, 300)),
                      SliceName(1),
                      {"truncated", "corrupt", "unreadable", "not part of the series"}});
    corpus.push_back({"truncated_pixels",
                      with(2, valid[2].bytes.substr(0, valid[2].bytes.size() - 100)),
                      SliceName(2),
                      // Refused by the structure check (PixelData's declared
                      // length runs past the end) or by the pixel reader.
                      {"truncated", "past the end"}});
  }
  // A problem of the whole series: the message names the modality, not a file.
  corpus.push_back({"wrong_modality",
                    all([](DcmDataset& d) { d.putAndInsertString(DCM_Modality, "MR"); }),
                    "MR",
                    {"not CT", "CT only"}});
  return corpus;
}

// ---- clients --------------------------------------------------------------------

struct Answer {
  int status = 0;
  std::string content_type, body;
};

Answer Http(int port, http::verb method, const std::string& target, const std::string& body = "",
            const std::string& content_type = "application/json") {
  asio::io_context io;
  tcp::socket socket(io);
  socket.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), static_cast<unsigned short>(port)));
  http::request<http::string_body> req{method, target, 11};
  req.set(http::field::host, "127.0.0.1");
  if (!body.empty()) req.set(http::field::content_type, content_type);
  req.body() = body;
  req.prepare_payload();
  http::write(socket, req);
  beast::flat_buffer buffer;
  http::response<http::string_body> res;
  http::read(socket, buffer, res);
  return {static_cast<int>(res.result_int()), std::string(res[http::field::content_type]), res.body()};
}

std::unique_ptr<grpc::ClientContext> Context() {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  return context;
}

// Creates a job, uploads `files`, commits them: the commit's status.
grpc::Status CommitThroughGrpc(v1::Reconstruction::Stub& stub, const std::string& request_id,
                               const std::vector<File>& files) {
  v1::CreateJobRequest create;
  create.set_request_id(request_id);
  v1::Job job;
  grpc::Status status = stub.CreateJob(Context().get(), create, &job);
  if (!status.ok()) return status;
  v1::UploadSeriesResponse uploaded;
  {
    auto context = Context();
    auto writer = stub.UploadSeries(context.get(), &uploaded);
    for (const File& f : files) {
      v1::UploadSeriesRequest request;
      request.set_job_id(job.job_id());
      request.set_role(v1::SERIES_ROLE_FRACTURED);
      request.set_file_name(f.name);
      request.set_data(f.bytes);
      request.set_finish_file(true);
      request.set_sha256(Sha256Hex(f.bytes));
      if (!writer->Write(request)) break;
    }
    writer->WritesDone();
    status = writer->Finish();
    if (!status.ok()) return grpc::Status(status.error_code(), "upload: " + status.error_message());
  }
  v1::CommitSeriesRequest commit;
  commit.set_job_id(job.job_id());
  commit.set_role(v1::SERIES_ROLE_FRACTURED);
  v1::Series series;
  return stub.CommitSeries(Context().get(), commit, &series);
}

// The same through REST: the commit's answer (or the first failing one).
Answer CommitThroughRest(int port, const std::string& request_id, const std::vector<File>& files) {
  const Answer created = Http(port, http::verb::post, "/v1/jobs", json{{"request_id", request_id}}.dump());
  if (created.status != 201) return created;
  const std::string id = json::parse(created.body).value("job_id", "");
  for (const File& f : files) {
    const Answer put =
        Http(port, http::verb::put,
             "/v1/jobs/" + id + "/series/fractured/files/" + f.name + "?sha256=" + Sha256Hex(f.bytes),
             f.bytes, "application/dicom");
    if (put.status != 201) return put;
  }
  return Http(port, http::verb::post, "/v1/jobs/" + id + "/series/fractured:commit");
}

bool NamesOneOf(const std::string& message, const std::vector<std::string>& fragments) {
  return std::any_of(fragments.begin(), fragments.end(),
                     [&](const std::string& f) { return message.find(f) != std::string::npos; });
}

TEST(ServerHostileInput, MalformedDicomIsRefusedWithInvalidArgumentAndBoundedMemory) {
  TempDir dir("hostile");
  const std::vector<Case> corpus = Corpus(dir.path());
  ASSERT_GE(corpus.size(), 15u);

  std::string why;
  auto server = ServerProcess::Start({.data_dir = dir / "data", .log_file = dir / "server.log"}, &why);
  ASSERT_TRUE(server) << why;
  auto channel = grpc::CreateChannel(server->grpc_address(), grpc::InsecureChannelCredentials());
  auto stub = v1::Reconstruction::NewStub(channel);
  const long idle_kib = server->PeakRssKib();

  // Control: the valid series commits through both APIs.
  const std::vector<File> valid = ValidSeries(dir / "control");
  const grpc::Status control = CommitThroughGrpc(*stub, "control-grpc", valid);
  ASSERT_TRUE(control.ok()) << control.error_message();
  const Answer control_rest = CommitThroughRest(server->http_port(), "control-rest", valid);
  ASSERT_EQ(control_rest.status, 200) << control_rest.body;

  for (const Case& c : corpus) {
    SCOPED_TRACE(c.name);
    const grpc::Status status = CommitThroughGrpc(*stub, c.name + "-grpc", c.files);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_NE(status.error_message().find(c.bad_file), std::string::npos) << status.error_message();
    EXPECT_TRUE(NamesOneOf(status.error_message(), c.any_problem)) << status.error_message();
    // Server paths never appear in a message, only the uploaded names.
    EXPECT_EQ(status.error_message().find((dir / "data").string()), std::string::npos)
        << status.error_message();
    ASSERT_TRUE(server->Alive()) << c.name << " killed the server (status " << server->exit_status() << ")";

    const Answer answer = CommitThroughRest(server->http_port(), c.name + "-rest", c.files);
    EXPECT_EQ(answer.status, 400) << answer.body;
    EXPECT_EQ(answer.content_type, "application/problem+json");
    const json problem = json::parse(answer.body, nullptr, false);
    ASSERT_TRUE(problem.is_object()) << answer.body;
    EXPECT_EQ(problem.value("code", ""), "INVALID_ARGUMENT");
    const std::string detail = problem.value("detail", "");
    EXPECT_NE(detail.find(c.bad_file), std::string::npos) << detail;
    EXPECT_TRUE(NamesOneOf(detail, c.any_problem)) << detail;
    ASSERT_TRUE(server->Alive()) << c.name << " killed the server (status " << server->exit_status() << ")";
    std::cout << "  " << c.name << ": " << status.error_message().substr(0, 240) << "\n";
  }

  EXPECT_EQ(Http(server->http_port(), http::verb::get, "/healthz").status, 200);
  const long peak_kib = server->PeakRssKib();
  std::cout << "fracrecond peak RSS " << peak_kib / 1024 << " MiB (idle " << idle_kib / 1024 << " MiB) over "
            << corpus.size() << " hostile series x 2 APIs\n";
  EXPECT_GT(peak_kib, 0);
  EXPECT_LT(peak_kib, kPeakRssBoundMib * 1024) << "the server's peak RSS went past the bound";
  server->Stop();
}

}  // namespace
}  // namespace fracrecon::server
