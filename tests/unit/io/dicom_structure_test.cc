// CheckDicomStructure: sequences nested deeper than kMaxSequenceDepth are
// refused before DCMTK (whose parser recurses once per level) sees them, in
// each encoding; shallow nesting, ordinary slices and many pixel fragments
// pass.
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <zlib.h>

#include "engine/io/dicom_series.h"
#include "engine/io/dicom_slice.h"
#include "engine/io/dicom_structure.h"
#include "engine/io/dicom_writer.h"
#include "tests/test_support.h"

namespace fracrecon::io::internal {
namespace {

namespace fs = std::filesystem;
using ::fracrecon::testing::TempDir;

std::string Le16(uint16_t v) { return {static_cast<char>(v & 0xFF), static_cast<char>(v >> 8)}; }
std::string Le32(uint32_t v) {
  return Le16(static_cast<uint16_t>(v & 0xFFFF)) + Le16(static_cast<uint16_t>(v >> 16));
}
std::string Tag(uint16_t g, uint16_t e) { return Le16(g) + Le16(e); }

// Preamble + meta group naming `syntax`, explicit VR little endian.
std::string Part10(const std::string& syntax) {
  std::string uid = syntax;
  if (uid.size() % 2) uid.push_back('\0');
  const std::string ts = Tag(0x0002, 0x0010) + "UI" + Le16(static_cast<uint16_t>(uid.size())) + uid;
  const std::string length = Tag(0x0002, 0x0000) + "UL" + Le16(4) + Le32(static_cast<uint32_t>(ts.size()));
  return std::string(128, '\0') + "DICM" + length + ts;
}

std::string Modality(bool implicit) {
  return Tag(0x0008, 0x0060) + (implicit ? Le32(2) : "CS" + Le16(2)) + "CT";
}

// `depth` nested (0008,1115) sequences of undefined length.
std::string NestedUndefined(int depth, bool implicit) {
  std::string out;
  for (int i = 0; i < depth; ++i) {
    out += Tag(0x0008, 0x1115) + (implicit ? "" : std::string("SQ") + Le16(0)) + Le32(0xFFFFFFFFu);
    out += Tag(0xFFFE, 0xE000) + Le32(0xFFFFFFFFu);
  }
  return out;
}

std::string NestedDefined(int depth, bool implicit) {
  std::string inner;
  for (int i = 0; i < depth; ++i) {
    const std::string item = Tag(0xFFFE, 0xE000) + Le32(static_cast<uint32_t>(inner.size())) + inner;
    inner = Tag(0x0008, 0x1115) + (implicit ? "" : std::string("SQ") + Le16(0)) +
            Le32(static_cast<uint32_t>(item.size())) + item;
  }
  return inner;
}

fs::path Write(const TempDir& dir, const std::string& name, const std::string& bytes) {
  const fs::path p = dir / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

TEST(DicomStructure, DeepNestingIsRefusedInEveryEncoding) {
  TempDir dir("deep");
  const std::string explicit_le = Part10("1.2.840.10008.1.2.1");
  const std::string implicit_le = Part10("1.2.840.10008.1.2");
  for (const auto& [name, bytes] : std::vector<std::pair<std::string, std::string>>{
           {"explicit_undefined", explicit_le + Modality(false) + NestedUndefined(5000, false)},
           {"explicit_defined", explicit_le + Modality(false) + NestedDefined(200, false)},
           {"implicit_undefined", implicit_le + Modality(true) + NestedUndefined(5000, true)},
           {"implicit_defined", implicit_le + Modality(true) + NestedDefined(200, true)},
           {"bare_implicit", Modality(true) + NestedUndefined(300, true)},
       }) {
    SCOPED_TRACE(name);
    const fs::path file = Write(dir, name, bytes);
    const StructureCheck check = CheckDicomStructure(file);
    EXPECT_FALSE(check.ok);
    EXPECT_NE(check.reason.find("nested more than 64 deep"), std::string::npos) << check.reason;
    const ClassifiedFile c = ReadSliceHeader(file);
    EXPECT_EQ(c.kind, FileKind::kUnreadable);
  }
}

TEST(DicomStructure, ShallowNestingAndManyPixelFragmentsPass) {
  TempDir dir("shallow");
  const std::string explicit_le = Part10("1.2.840.10008.1.2.1");
  EXPECT_TRUE(
      CheckDicomStructure(Write(dir, "a", explicit_le + Modality(false) + NestedDefined(60, false))).ok);
  EXPECT_TRUE(
      CheckDicomStructure(Write(dir, "b", explicit_le + Modality(false) + NestedUndefined(10, false))).ok);
  // Encapsulated pixel data with 500 fragments: many item tags, no nesting.
  std::string pixels =
      Tag(0x7FE0, 0x0010) + "OB" + Le16(0) + Le32(0xFFFFFFFFu) + Tag(0xFFFE, 0xE000) + Le32(0);
  for (int i = 0; i < 500; ++i) pixels += Tag(0xFFFE, 0xE000) + Le32(4) + "\xFF\xD8\xFF\xD9";
  pixels += Tag(0xFFFE, 0xE0DD) + Le32(0);
  EXPECT_TRUE(
      CheckDicomStructure(Write(dir, "c", Part10("1.2.840.10008.1.2.4.70") + Modality(false) + pixels)).ok);
}

std::string RawDeflate(const std::string& data) {
  z_stream z{};
  EXPECT_EQ(deflateInit2(&z, 6, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY), Z_OK);
  std::string out(deflateBound(&z, data.size()) + 16, '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  z.avail_in = static_cast<uInt>(data.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  EXPECT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

// DCMTK reads a deflated data set into memory at every declared length: a
// small file claiming a 4 GiB value made it allocate and clear 4 GiB (found
// by fuzz_dicom_series). Lengths past the end of the inflated data are refused.
TEST(DicomStructure, DeflatedLengthsPastTheEndAreRefused) {
  TempDir dir("deflated");
  const std::string deflated = Part10("1.2.840.10008.1.2.1.99");
  const std::string huge = Tag(0x0008, 0x4D18) + "UN" + Le16(0) + Le32(0xFFFFFFF0u) + "abcd";
  const StructureCheck bad = CheckDicomStructure(Write(dir, "bad", deflated + RawDeflate(Modality(false) + huge)));
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.reason.find("past the end"), std::string::npos) << bad.reason;
  EXPECT_TRUE(CheckDicomStructure(Write(dir, "good", deflated + RawDeflate(Modality(false)))).ok);
}

// Deflate data that does not inflate is refused with zlib's reason, not walked
// as empty. A stream whose inflated size is exactly the reader's 64 KiB chunk
// still passes.
TEST(DicomStructure, DeflatedDataThatDoesNotInflateIsRefused) {
  TempDir dir("deflated");
  const std::string deflated = Part10("1.2.840.10008.1.2.1.99");
  // A stored block (first byte 0) whose LEN and NLEN do not complement.
  const std::string corrupt = std::string("\x00\x00\x02\x00\x01", 5) + "OB junk that is no deflate stream";
  const StructureCheck bad = CheckDicomStructure(Write(dir, "bad", deflated + corrupt));
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.reason.find("does not inflate"), std::string::npos) << bad.reason;
  const std::string value(65536 - 10 - 12, 'x');  // Modality is 10 bytes, an OB header 12
  const std::string exact = Modality(false) + Tag(0x0009, 0x1010) + "OB" + Le16(0) + Le32(static_cast<uint32_t>(value.size())) + value;
  ASSERT_EQ(exact.size(), 65536u);
  const StructureCheck good = CheckDicomStructure(Write(dir, "exact", deflated + RawDeflate(exact)));
  EXPECT_TRUE(good.ok) << good.reason;
}

// In a file on disk, pixel data past the end is the slice reader's to report
// (a truncated file); inflated, DCMTK allocates it whole: a 1.5 KiB file
// declaring 3.4 GB of pixel data (found by fuzz_dicom_series) is refused.
TEST(DicomStructure, DeflatedPixelDataPastTheEndIsRefused) {
  TempDir dir("deflated");
  const std::string pixels = Tag(0x7FE0, 0x0010) + "OW" + Le16(0) + Le32(0xD52E0030u) + "abcd";
  const StructureCheck deflated =
      CheckDicomStructure(Write(dir, "deflated", Part10("1.2.840.10008.1.2.1.99") + RawDeflate(Modality(false) + pixels)));
  EXPECT_FALSE(deflated.ok);
  EXPECT_NE(deflated.reason.find("(7FE0,0010)"), std::string::npos) << deflated.reason;
  EXPECT_TRUE(CheckDicomStructure(Write(dir, "plain", Part10("1.2.840.10008.1.2.1") + Modality(false) + pixels)).ok);
}

// Meta information that is not explicit VR little endian (an element with no
// valid VR) is refused: DCMTK reads it on tolerantly and out of step, then
// loads values at whatever lengths it finds (4 GiB and 3.7 GB in 1.2 KiB
// files; found by fuzz_dicom_series).
TEST(DicomStructure, MetaInformationWithoutValidVrsIsRefused) {
  TempDir dir("meta");
  std::string meta = Tag(0x0002, 0x0001) + "OB" + Le16(0) + Le32(2) + std::string("\x00\x01", 2) +
                     Tag(0x0002, 0xFFFF) + "\xFF\xFF" + Le16(4) + "abcd" +
                     Tag(0x0002, 0x0010) + "UI" + Le16(18) + std::string("1.2.840.10008.1.2\0", 18);
  meta = Tag(0x0002, 0x0000) + "UL" + Le16(4) + Le32(static_cast<uint32_t>(meta.size())) + meta;
  const std::string implicit_data = Modality(true) + Tag(0x0028, 0x0010) + Le32(0xFFFFFF02u) + "abcd";
  const fs::path file = Write(dir, "meta", std::string(128, '\0') + "DICM" + meta + implicit_data);
  const StructureCheck check = CheckDicomStructure(file);
  EXPECT_FALSE(check.ok);
  EXPECT_NE(check.reason.find("(0002,FFFF) at byte"), std::string::npos) << check.reason;
  EXPECT_NE(check.reason.find("no valid VR"), std::string::npos) << check.reason;
  const ClassifiedFile c = ReadSliceHeader(file);
  EXPECT_EQ(c.kind, FileKind::kUnreadable);
  EXPECT_NE(c.reason.find("no valid VR"), std::string::npos) << c.reason;
}

TEST(DicomStructure, WrittenSeriesPassAndStillLoad) {
  TempDir dir("series");
  ImageGeometry g;
  g.size = {6, 5, 3};
  Volume v(g, 100);
  for (const char* syntax : {"", "1.2.840.10008.1.2", "1.2.840.10008.1.2.2", "1.2.840.10008.1.2.1.99"}) {
    SCOPED_TRACE(syntax);
    const fs::path series = dir / (std::string("s") + syntax);
    CtSeriesMetadata metadata;
    metadata.transfer_syntax_uid = syntax;
    ASSERT_TRUE(WriteCtSeries(v, series, metadata).ok());
    for (const auto& e : fs::directory_iterator(series))
      EXPECT_TRUE(CheckDicomStructure(e.path()).ok) << e.path();
    EXPECT_TRUE(ReadDicomSeries(series, {.reject_other_files = true}).ok());
  }
}

TEST(DicomStructure, UploadedSeriesRefuseFilesThatAreNotImages) {
  TempDir dir("strict");
  ImageGeometry g;
  g.size = {6, 5, 3};
  ASSERT_TRUE(WriteCtSeries(Volume(g, 100), dir.path(), {}).ok());
  Write(dir, "notes.txt", "not an image");
  EXPECT_TRUE(ReadDicomSeries(dir.path()).ok());  // skipped with a warning
  auto strict = ReadDicomSeries(dir.path(), {.reject_other_files = true});
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.error().code, ErrorCode::kFormat);
  EXPECT_NE(strict.error().message.find("notes.txt: not a DICOM file"), std::string::npos)
      << strict.error().message;
}

}  // namespace
}  // namespace fracrecon::io::internal
