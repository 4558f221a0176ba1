// libFuzzer target: the DICOM front end as the service runs it on a commit.
// The input is one or more files, separated by kSeparator; they are written as
// a series directory and read with ScanDicomDirectory and ReadDicomSeries
// (reject_other_files, as CommitSeries does). A crash, a sanitizer report, an
// error without a message or a loaded volume that does not match its summary
// is a finding.
//
// FRACRECON_FUZZ_WRITE_SEEDS=DIR: writes the seed corpus (small valid series
// in every transfer syntax the writer knows, single slices, a nested
// sequence) into DIR and exits; script/fuzz does that before each run.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "engine/io/dicom_series.h"
#include "engine/io/dicom_writer.h"

namespace {

namespace fs = std::filesystem;
using namespace fracrecon;

constexpr std::string_view kSeparator = "\n--fracrecon-next-file--\n";
constexpr size_t kMaxFiles = 4;

fs::path WorkDir() {
  static const fs::path dir = [] {
    const fs::path base = fs::exists("/dev/shm") ? fs::path("/dev/shm") : fs::temp_directory_path();
    fs::path d = base / ("fracrecon-fuzz-dicom-" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteSeeds(const fs::path& out) {
  fs::create_directories(out);
  ImageGeometry g;
  g.size = {8, 6, 3};
  g.spacing_mm = {0.7, 0.7, 1.5};
  Volume v(g, -1000);
  for (size_t i = 0; i < v.voxels.size(); ++i)
    v.voxels[i] = static_cast<int16_t>(static_cast<int>((i * 131) % 2400) - 1000);
  const char* syntaxes[] = {"",
                            "1.2.840.10008.1.2",
                            "1.2.840.10008.1.2.2",
                            "1.2.840.10008.1.2.1.99",
                            "1.2.840.10008.1.2.5",
                            "1.2.840.10008.1.2.4.70",
                            "1.2.840.10008.1.2.4.80",
                            "1.2.840.10008.1.2.4.90"};
  int n = 0;
  for (const char* syntax : syntaxes) {
    const fs::path dir = WorkDir() / ("seed" + std::to_string(n));
    fs::remove_all(dir);
    io::CtSeriesMetadata metadata;
    metadata.uid_seed = 5;
    metadata.transfer_syntax_uid = syntax;
    if (!io::WriteCtSeries(v, dir, metadata).ok()) continue;
    std::string series;
    for (int k = 1; k <= g.size.z(); ++k) {
      char name[32];
      std::snprintf(name, sizeof name, "IM%05d.dcm", k);
      const std::string slice = ReadAll(dir / name);
      if (k > 1) series += kSeparator;
      series += slice;
      if (k == 1) std::ofstream(out / ("slice-" + std::to_string(n)), std::ios::binary) << slice;
    }
    std::ofstream(out / ("series-" + std::to_string(n)), std::ios::binary) << series;
    fs::remove_all(dir);
    ++n;
  }
  std::ofstream(out / "text", std::ios::binary) << "not DICOM";
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* seeds = std::getenv("FRACRECON_FUZZ_WRITE_SEEDS")) {
    WriteSeeds(seeds);
    std::error_code ec;
    fs::remove_all(WorkDir(), ec);
    std::exit(0);
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const fs::path dir = WorkDir() / "series";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  size_t begin = 0;
  for (size_t file = 0; file < kMaxFiles && begin <= input.size(); ++file) {
    size_t end = input.find(kSeparator, begin);
    if (end == std::string_view::npos || file + 1 == kMaxFiles) end = input.size();
    char name[32];
    std::snprintf(name, sizeof name, "IM%05zu.dcm", file + 1);
    std::ofstream(dir / name, std::ios::binary)
        .write(input.data() + begin, static_cast<std::streamsize>(end - begin));
    begin = end + kSeparator.size();
  }

  auto scan = io::ScanDicomDirectory(dir);
  if (!scan.ok() && scan.error().message.empty()) std::abort();
  // A small voxel limit keeps the fuzzer's memory in check; the guard itself
  // is part of what is exercised.
  auto loaded = io::ReadDicomSeries(dir, {.max_voxels = 1 << 22, .reject_other_files = true});
  if (!loaded.ok()) {
    if (loaded.error().message.empty()) std::abort();
    return 0;
  }
  const Volume& v = loaded->volume;
  const auto& dims = loaded->summary.dimensions;
  if (v.geometry.size.x() != dims[0] || v.geometry.size.y() != dims[1] || v.geometry.size.z() != dims[2])
    std::abort();
  if (v.voxels.size() != size_t(dims[0]) * size_t(dims[1]) * size_t(dims[2])) std::abort();
  return 0;
}
