// ReadDicomSeries / ScanDicomDirectory on series the tests write themselves:
// every kind of bad input gets a clear error naming the file and the problem.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcddirif.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmjpeg/djrploss.h>

#include "engine/io/dicom_codecs.h"
#include "engine/io/dicom_series.h"
#include "engine/io/dicom_writer.h"
#include "tests/test_support.h"

namespace fracrecon::io {
namespace {

namespace fs = std::filesystem;
using ::fracrecon::testing::TempDir;

// ---- helpers ---------------------------------------------------------------

constexpr int kSlices = 6;

ImageGeometry SmallGeometry() {
  ImageGeometry g;
  g.size = Eigen::Vector3i(12, 10, kSlices);
  g.spacing_mm = Eigen::Vector3d(0.5, 0.75, 2.0);
  g.origin_mm = Eigen::Vector3d(-40.0, 12.5, -300.0);
  g.direction = Eigen::AngleAxisd(0.2, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
  return g;
}

Volume SmallVolume(unsigned seed = 1, int lowest = -1024, int highest = 2500) {
  Volume v(SmallGeometry());
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> hu(lowest, highest);
  for (int16_t& x : v.voxels) x = static_cast<int16_t>(hu(rng));
  return v;
}

Volume WriteSeries(const fs::path& dir, CtSeriesMetadata meta = {}, unsigned seed = 1) {
  const Volume v = SmallVolume(seed);
  auto written = WriteCtSeries(v, dir, meta);
  EXPECT_TRUE(written.ok()) << written.error().ToString();
  return v;
}

fs::path Slice(const fs::path& dir, int k) {
  char name[32];
  std::snprintf(name, sizeof(name), "IM%05d.dcm", k + 1);
  return dir / name;
}

// Loads a file, lets `edit` change its data set, and saves it in its own syntax.
template <typename Edit>
void EditFile(const fs::path& file, Edit edit) {
  DcmFileFormat format;
  ASSERT_TRUE(format.loadFile(file.string().c_str()).good()) << file;
  format.loadAllDataIntoMemory();
  const E_TransferSyntax xfer = format.getDataset()->getOriginalXfer();
  edit(*format.getDataset(), *format.getMetaInfo());
  ASSERT_TRUE(format
                  .saveFile(file.string().c_str(), xfer, EET_ExplicitLength, EGL_recalcGL, EPD_noChange, 0, 0,
                            EWM_fileformat)
                  .good())
      << file;
}

void PutPosition(DcmDataset& d, const Eigen::Vector3d& p) {
  char text[128];
  std::snprintf(text, sizeof(text), "%.10g\\%.10g\\%.10g", p.x(), p.y(), p.z());
  ASSERT_TRUE(d.putAndInsertString(DCM_ImagePositionPatient, text).good());
}

Eigen::Vector3d GetPosition(DcmDataset& d) {
  Eigen::Vector3d p;
  for (int a = 0; a < 3; ++a)
    d.findAndGetFloat64(DCM_ImagePositionPatient, p[a], static_cast<unsigned long>(a));
  return p;
}

void WriteText(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
}

bool Contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

bool AnyContains(const std::vector<std::string>& lines, const std::string& needle) {
  return std::any_of(lines.begin(), lines.end(), [&](const std::string& l) { return Contains(l, needle); });
}

#define EXPECT_ERROR(result, expected_code, ...)                                          \
  do {                                                                                    \
    ASSERT_FALSE((result).ok()) << "expected an error";                                   \
    EXPECT_EQ((result).error().code, expected_code) << (result).error().ToString();       \
    for (const std::string& fragment : std::initializer_list<std::string>{__VA_ARGS__}) { \
      EXPECT_TRUE(Contains((result).error().message, fragment))                           \
          << "'" << fragment << "' not in: " << (result).error().message;                 \
    }                                                                                     \
  } while (false)

// ---- directories ------------------------------------------------------------

TEST(DicomSeries, MissingDirectory) {
  TempDir tmp("missing");
  auto r = ReadDicomSeries(tmp / "nope");
  EXPECT_ERROR(r, ErrorCode::kNotFound, "nope", "no such directory");
  EXPECT_FALSE(ScanDicomDirectory(tmp / "nope").ok());
}

TEST(DicomSeries, AFileIsNotADirectory) {
  TempDir tmp("file");
  WriteText(tmp / "x.dcm", "x");
  auto r = ReadDicomSeries(tmp / "x.dcm");
  EXPECT_ERROR(r, ErrorCode::kInvalidArgument, "x.dcm", "not a directory");
}

TEST(DicomSeries, EmptyDirectory) {
  TempDir tmp("empty");
  fs::create_directories(tmp / "sub" / "deeper");  // folders alone hold nothing
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kNotFound, tmp.path().string(), "empty directory");
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(scan->files_seen, 0);
  EXPECT_TRUE(scan->series.empty());
}

TEST(DicomSeries, NoDicomAtAll) {
  TempDir tmp("nodicom");
  WriteText(tmp / "notes.txt", "these are not the images you are looking for\n");
  WriteText(tmp / "image.png", std::string("\x89PNG\r\n\x1a\n", 8) + std::string(200, '\0'));
  WriteText(tmp / "tiny", "ab");
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kNotFound, tmp.path().string(), "no DICOM images", "3 file(s)", "3 not DICOM");
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(scan->files_seen, 3);
  EXPECT_EQ(scan->skipped_non_dicom, 3);
  EXPECT_EQ(scan->dicom_files, 0);
}

TEST(DicomSeries, NonDicomFilesMixedInAreSkippedAndCounted) {
  TempDir tmp("mixed");
  const Volume v = WriteSeries(tmp / "series");
  WriteText(tmp / "README.txt", "scanned on a Tuesday\n");
  WriteText(tmp / "series" / "Thumbs.db", std::string(300, '\x07'));
  auto loaded = ReadDicomSeries(tmp.path());
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  EXPECT_EQ(loaded->volume.voxels, v.voxels);
  EXPECT_TRUE(AnyContains(loaded->warnings, "skipped 2 non-DICOM"))
      << ::testing::PrintToString(loaded->warnings);
  EXPECT_TRUE(AnyContains(loaded->warnings, "README.txt"));
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(scan->files_seen, kSlices + 2);
  EXPECT_EQ(scan->dicom_files, kSlices);
  EXPECT_EQ(scan->skipped_non_dicom, 2);
}

TEST(DicomSeries, UnparseableDicomIsSkippedWithAWarning) {
  TempDir tmp("unparseable");
  const Volume v = WriteSeries(tmp / "series");
  // A Part-10 preamble and magic followed by an element whose length runs far
  // past the end of the file.
  std::string broken(128, '\0');
  broken += "DICM";
  broken += std::string("\x02\x00\x10\x00UI\xff\x7f", 8) + "1.2";
  WriteText(tmp / "broken.dcm", broken);
  auto loaded = ReadDicomSeries(tmp.path());
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  EXPECT_EQ(loaded->volume.voxels, v.voxels);
  EXPECT_TRUE(AnyContains(loaded->warnings, "broken.dcm")) << ::testing::PrintToString(loaded->warnings);
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(scan->skipped_non_dicom, 1);
}

TEST(DicomSeries, OneSliceIsNotAVolume) {
  TempDir tmp("one");
  Volume v = SmallVolume();
  v.geometry.size.z() = 1;
  v.voxels.resize(static_cast<size_t>(v.geometry.VoxelCount()));
  ASSERT_TRUE(WriteCtSeries(v, tmp.path(), {}).ok());
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "IM00001.dcm", "one slice is not a volume");
}

// ---- choosing a series ---------------------------------------------------------

TEST(DicomSeries, SeveralCtSeriesWithoutAChoiceAreListed) {
  TempDir tmp("several");
  CtSeriesMetadata a;
  a.series_number = 1;
  a.series_description = "bone kernel";
  CtSeriesMetadata b;
  b.series_number = 2;
  b.series_description = "soft kernel";
  WriteSeries(tmp / "a", a);
  // Series b has one slice fewer, so the listing's counts differ.
  Volume shorter = SmallVolume(2);
  shorter.geometry.size.z() = kSlices - 1;
  shorter.voxels.resize(static_cast<size_t>(shorter.geometry.VoxelCount()));
  auto wb = WriteCtSeries(shorter, tmp / "b", b);
  ASSERT_TRUE(wb.ok());
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  ASSERT_EQ(scan->series.size(), 2u);

  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInvalidArgument, "2 CT series", scan->series[0].series_instance_uid,
               scan->series[1].series_instance_uid, "'bone kernel'", "'soft kernel'", "6 slices", "5 slices");

  auto chosen = ReadDicomSeries(tmp.path(), {.series_instance_uid = wb->series_instance_uid});
  ASSERT_TRUE(chosen.ok()) << chosen.error().ToString();
  EXPECT_EQ(chosen->volume.geometry.size.z(), kSlices - 1);
  EXPECT_EQ(chosen->volume.voxels, shorter.voxels);
  EXPECT_EQ(chosen->summary.description, "soft kernel");

  auto absent = ReadDicomSeries(tmp.path(), {.series_instance_uid = "1.2.3.4"});
  EXPECT_ERROR(absent, ErrorCode::kNotFound, "1.2.3.4", "bone kernel", "soft kernel");
}

TEST(DicomSeries, TheOnlyCtSeriesIsTakenBesideOtherModalities) {
  TempDir tmp("ct_and_mr");
  CtSeriesMetadata ct;
  ct.series_number = 1;
  CtSeriesMetadata mr;
  mr.series_number = 2;
  mr.modality = "MR";
  const Volume v = WriteSeries(tmp / "ct", ct, 3);
  WriteSeries(tmp / "mr", mr, 4);
  auto loaded = ReadDicomSeries(tmp.path());
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  EXPECT_EQ(loaded->summary.modality, "CT");
  EXPECT_EQ(loaded->volume.voxels, v.voxels);
}

TEST(DicomSeries, WrongModalityIsNamedAndRefused) {
  TempDir tmp("mr");
  CtSeriesMetadata mr;
  mr.modality = "MR";
  mr.series_description = "T1 sagittal";
  WriteSeries(tmp / "mr", mr);
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kUnsupported, "no CT series", "MR", "T1 sagittal");

  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  ASSERT_EQ(scan->series.size(), 1u);
  EXPECT_TRUE(AnyContains(scan->series[0].problems, "modality MR is not CT"));
  auto chosen = ReadDicomSeries(tmp.path(), {.series_instance_uid = scan->series[0].series_instance_uid});
  EXPECT_ERROR(chosen, ErrorCode::kUnsupported, "is MR, not CT", scan->series[0].series_instance_uid);

  TempDir cr_dir("cr");
  CtSeriesMetadata cr;
  cr.modality = "CR";
  WriteSeries(cr_dir.path(), cr);
  auto cr_result = ReadDicomSeries(cr_dir.path());
  EXPECT_ERROR(cr_result, ErrorCode::kUnsupported, "CR");
}

// ---- geometry ------------------------------------------------------------------

TEST(DicomSeries, MissingSliceIsAGap) {
  TempDir tmp("gap");
  WriteSeries(tmp.path());
  fs::remove(Slice(tmp.path(), 3));
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "missing slices", "IM00003.dcm", "IM00005.dcm", "4 mm", "2 mm",
               "1 slice(s) missing");
}

TEST(DicomSeries, DuplicateSlicesAreRefused) {
  TempDir tmp("duplicate");
  WriteSeries(tmp.path());
  fs::copy_file(Slice(tmp.path(), 2), tmp / "copy_of_3.dcm");
  EditFile(tmp / "copy_of_3.dcm", [](DcmDataset& d, DcmMetaInfo& m) {
    d.putAndInsertString(DCM_SOPInstanceUID, "2.25.12345");
    m.putAndInsertString(DCM_MediaStorageSOPInstanceUID, "2.25.12345");
  });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "duplicate slices", "IM00003.dcm", "copy_of_3.dcm");
}

TEST(DicomSeries, IrregularSpacingIsRefused) {
  TempDir tmp("irregular");
  WriteSeries(tmp.path());
  // Move slice 3 by 0.6 mm along the normal: gaps become 2.6 and 1.4 mm.
  const Eigen::Vector3d normal = SmallGeometry().direction.col(2);
  EditFile(Slice(tmp.path(), 3),
           [&](DcmDataset& d, DcmMetaInfo&) { PutPosition(d, GetPosition(d) + 0.6 * normal); });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "IM00004.dcm");
}

TEST(DicomSeries, InconsistentOrientationIsRefused) {
  TempDir tmp("orientation");
  WriteSeries(tmp.path());
  EditFile(Slice(tmp.path(), 4), [](DcmDataset& d, DcmMetaInfo&) {
    d.putAndInsertString(DCM_ImageOrientationPatient, "1\\0\\0\\0\\1\\0");
  });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "orientation differs", "IM00005.dcm", "IM00001.dcm");
}

TEST(DicomSeries, InconsistentSizeIsRefused) {
  TempDir tmp("size");
  WriteSeries(tmp.path());
  EditFile(Slice(tmp.path(), 1), [](DcmDataset& d, DcmMetaInfo&) {
    const std::vector<Uint16> pixels(8 * 10, 1024);
    d.putAndInsertUint16(DCM_Columns, 8);
    d.putAndInsertUint16Array(DCM_PixelData, pixels.data(), static_cast<unsigned long>(pixels.size()));
  });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "slice size differs", "IM00002.dcm", "12 x 10", "8 x 10");
}

TEST(DicomSeries, InconsistentPixelSpacingIsRefused) {
  TempDir tmp("spacing");
  WriteSeries(tmp.path());
  EditFile(Slice(tmp.path(), 5),
           [](DcmDataset& d, DcmMetaInfo&) { d.putAndInsertString(DCM_PixelSpacing, "0.75\\0.6"); });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "pixel spacing differs", "IM00006.dcm");
}

TEST(DicomSeries, GantryTiltIsRefused) {
  TempDir tmp("tilt");
  WriteSeries(tmp.path());
  // A 12 degree tilt: each slice shifts in-plane (along the column direction)
  // by tan(12 deg) times its distance along the normal.
  const ImageGeometry g = SmallGeometry();
  const double shift = std::tan(12.0 * M_PI / 180.0) * g.spacing_mm.z();
  for (int k = 0; k < kSlices; ++k) {
    EditFile(Slice(tmp.path(), k), [&](DcmDataset& d, DcmMetaInfo&) {
      PutPosition(d, GetPosition(d) + k * shift * g.direction.col(1));
      d.putAndInsertString(DCM_GantryDetectorTilt, "12");
    });
  }
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kInconsistent, "gantry tilt", "IM00006.dcm", "12 deg");
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  EXPECT_TRUE(AnyContains(scan->series.at(0).problems, "gantry tilt"));
}

TEST(DicomSeries, MissingPositionNamesTheFileAndTag) {
  TempDir tmp("noposition");
  WriteSeries(tmp.path());
  EditFile(Slice(tmp.path(), 2),
           [](DcmDataset& d, DcmMetaInfo&) { delete d.remove(DCM_ImagePositionPatient); });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kFormat, "IM00003.dcm", "(0020,0032) ImagePositionPatient missing");
}

TEST(DicomSeries, MultiFrameIsRefused) {
  TempDir tmp("multiframe");
  WriteSeries(tmp.path());
  EditFile(Slice(tmp.path(), 0),
           [](DcmDataset& d, DcmMetaInfo&) { d.putAndInsertString(DCM_NumberOfFrames, "2"); });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kUnsupported, "IM00001.dcm", "multi-frame");
}

// ---- pixel data ------------------------------------------------------------------

TEST(DicomSeries, TruncatedFileIsRefused) {
  TempDir tmp("truncated");
  WriteSeries(tmp.path());
  const fs::path victim = Slice(tmp.path(), 2);
  fs::resize_file(victim, fs::file_size(victim) - 50);  // cuts into the pixel data
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kFormat, "IM00003.dcm", "truncated");
}

TEST(DicomSeries, ShortPixelDataElementIsRefused) {
  TempDir tmp("shortpixels");
  WriteSeries(tmp.path());
  EditFile(Slice(tmp.path(), 4), [](DcmDataset& d, DcmMetaInfo&) {
    const std::vector<Uint16> pixels(12 * 9, 1024);  // one row short
    d.putAndInsertUint16Array(DCM_PixelData, pixels.data(), static_cast<unsigned long>(pixels.size()));
  });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kFormat, "IM00005.dcm", "truncated pixel data", "216 bytes", "need 240");
}

// Lets `edit` change the first fragment of a slice's encapsulated pixel data
// (written in `xfer`), then saves the file.
void EditFirstFragment(const fs::path& file, E_TransferSyntax xfer,
                       const std::function<void(std::vector<Uint8>&)>& edit) {
  EditFile(file, [&](DcmDataset& d, DcmMetaInfo&) {
    DcmElement* element = nullptr;
    ASSERT_TRUE(d.findAndGetElement(DCM_PixelData, element).good());
    DcmPixelSequence* sequence = nullptr;
    ASSERT_TRUE(
        dynamic_cast<DcmPixelData*>(element)->getEncapsulatedRepresentation(xfer, nullptr, sequence).good());
    DcmPixelItem* fragment = nullptr;
    ASSERT_TRUE(sequence->getItem(fragment, 1).good());
    Uint8* bytes = nullptr;
    fragment->getUint8Array(bytes);
    std::vector<Uint8> edited(bytes, bytes + fragment->getLength());
    edit(edited);
    fragment->putUint8Array(edited.data(), static_cast<Uint32>(edited.size()));
  });
}

TEST(DicomSeries, CorruptJpeg2000FrameIsRefused) {
  TempDir tmp("badj2k");
  CtSeriesMetadata meta;
  meta.transfer_syntax_uid = "1.2.840.10008.1.2.4.90";
  WriteSeries(tmp.path(), meta);
  // Keep only the first 40 bytes of the codestream (main header, no tile data).
  EditFirstFragment(Slice(tmp.path(), 1), EXS_JPEG2000LosslessOnly,
                    [](std::vector<Uint8>& bytes) { bytes.resize(40); });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kFormat, "IM00002.dcm", "JPEG 2000");
}

// DCMTK 3.6.7's scan for a JPEG fragment's bit depth never returns on a TEM
// marker (FF 01) before the frame header; the fuzzer found a slice whose
// fragment begins FF FF FF FF 01. It is refused, naming the fragment.
TEST(DicomSeries, AJpegFragmentThatWouldHangTheDecoderIsRefused) {
  TempDir tmp("jpegtem");
  CtSeriesMetadata meta;
  meta.transfer_syntax_uid = "1.2.840.10008.1.2.4.70";
  WriteSeries(tmp.path(), meta);
  EditFirstFragment(Slice(tmp.path(), 2), EXS_JPEGProcess14SV1, [](std::vector<Uint8>& bytes) {
    ASSERT_GT(bytes.size(), 8u);
    for (int k = 0; k < 4; ++k) bytes[static_cast<size_t>(k)] = 0xFF;
    bytes[4] = 0x01;
  });
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kFormat, "IM00003.dcm", "TEM marker", "fragment 1", "byte 3");
}

TEST(DicomSeries, AbsurdDimensionsAreRefusedBeforeAllocating) {
  TempDir tmp("absurd");
  WriteSeries(tmp.path());
  // Claim 65535 x 65535 pixels per slice (8 GiB per slice as int16); the pixel
  // data stays small, so only a check from the headers can stop this: the
  // declared PixelData length cannot hold that many pixels.
  for (int k = 0; k < kSlices; ++k) {
    EditFile(Slice(tmp.path(), k), [](DcmDataset& d, DcmMetaInfo&) {
      d.putAndInsertUint16(DCM_Rows, 65535);
      d.putAndInsertUint16(DCM_Columns, 65535);
    });
  }
  auto r = ReadDicomSeries(tmp.path());
  EXPECT_ERROR(r, ErrorCode::kFormat, "IM00001.dcm", "240 bytes", "65535 x 65535 x 16 bits need 8589672450");

  TempDir small("small_limit");
  WriteSeries(small.path());
  auto limited = ReadDicomSeries(small.path(), {.max_voxels = 12 * 10 * kSlices - 1});
  EXPECT_ERROR(limited, ErrorCode::kResourceExhausted, "12 x 10 x 6");
  auto enough = ReadDicomSeries(small.path(), {.max_voxels = 12 * 10 * kSlices});
  EXPECT_TRUE(enough.ok());
}

TEST(DicomSeries, RescaleIsAppliedPerSliceAndOutOfRangeHuIsClamped) {
  TempDir tmp("rescale");
  const Volume v = WriteSeries(tmp.path());  // stored = HU + 1024 (intercept -1024, slope 1)
  // Slice 0: slope 2, intercept -1000. Slice 1: intercept +31000, which takes
  // HU above 32767 for stored values above 1767.
  EditFile(Slice(tmp.path(), 0), [](DcmDataset& d, DcmMetaInfo&) {
    d.putAndInsertString(DCM_RescaleSlope, "2");
    d.putAndInsertString(DCM_RescaleIntercept, "-1000");
  });
  EditFile(Slice(tmp.path(), 1),
           [](DcmDataset& d, DcmMetaInfo&) { d.putAndInsertString(DCM_RescaleIntercept, "31000"); });
  auto loaded = ReadDicomSeries(tmp.path());
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  const Volume& r = loaded->volume;
  int64_t expected_clamped = 0;
  for (int j = 0; j < v.geometry.size.y(); ++j) {
    for (int i = 0; i < v.geometry.size.x(); ++i) {
      const int stored0 = v.at(i, j, 0) + 1024;
      EXPECT_EQ(r.at(i, j, 0), 2 * stored0 - 1000);
      const int stored1 = v.at(i, j, 1) + 1024;
      const int hu1 = stored1 + 31000;
      expected_clamped += hu1 > 32767;
      EXPECT_EQ(r.at(i, j, 1), std::min(hu1, 32767));
      EXPECT_EQ(r.at(i, j, 2), v.at(i, j, 2));
    }
  }
  ASSERT_GT(expected_clamped, 0);
  EXPECT_TRUE(
      AnyContains(loaded->warnings, std::to_string(expected_clamped) + " voxel(s) outside the int16 range"))
      << ::testing::PrintToString(loaded->warnings);
}

TEST(DicomSeries, BitsStoredMasksHighBitsAndExtendsTheSign) {
  TempDir tmp("bits12");
  const Volume v = WriteSeries(tmp.path());
  // Rewrite slice 0 as signed 12-bit values with junk in the top 4 bits (as
  // old scanners leave overlay bits there): value = HU / 2, intercept 0, slope 2.
  std::vector<int> expected(static_cast<size_t>(12 * 10));
  EditFile(Slice(tmp.path(), 0), [&](DcmDataset& d, DcmMetaInfo&) {
    std::vector<Uint16> words(expected.size());
    for (size_t p = 0; p < words.size(); ++p) {
      const int value = std::clamp(v.voxels[p] / 2, -2048, 2047);
      expected[p] = 2 * value;
      words[p] = static_cast<Uint16>((value & 0x0FFF) | 0xA000);
    }
    d.putAndInsertUint16(DCM_BitsStored, 12);
    d.putAndInsertUint16(DCM_HighBit, 11);
    d.putAndInsertUint16(DCM_PixelRepresentation, 1);
    d.putAndInsertString(DCM_RescaleSlope, "2");
    d.putAndInsertString(DCM_RescaleIntercept, "0");
    d.putAndInsertUint16Array(DCM_PixelData, words.data(), static_cast<unsigned long>(words.size()));
  });
  auto loaded = ReadDicomSeries(tmp.path());
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  for (size_t p = 0; p < expected.size(); ++p) ASSERT_EQ(loaded->volume.voxels[p], expected[p]) << p;
  EXPECT_TRUE(std::any_of(expected.begin(), expected.end(), [](int e) { return e < 0; }));
}

// 8-bit data, native and JPEG baseline (DCMTK's 8-bit lossy codec): the
// decoders the writer never produces still go through the same ingest.
TEST(DicomSeries, EightBitNativeAndJpegBaselineDecode) {
  for (const E_TransferSyntax xfer : {EXS_LittleEndianExplicit, EXS_JPEGProcess1}) {
    TempDir tmp(xfer == EXS_JPEGProcess1 ? "jpeg_baseline" : "eight_bit");
    WriteSeries(tmp.path());
    internal::EnsureDcmtkCodecsRegistered();
    const int columns = 12;
    const int rows = 10;
    // A smooth ramp: JPEG at quality 100 keeps it within a few grey levels.
    std::vector<Uint8> pixels(static_cast<size_t>(columns * rows));
    for (int j = 0; j < rows; ++j) {
      for (int i = 0; i < columns; ++i)
        pixels[static_cast<size_t>(j * columns + i)] = static_cast<Uint8>(60 + 8 * i + 5 * j);
    }
    for (int k = 0; k < kSlices; ++k) {
      const fs::path file = Slice(tmp.path(), k);
      DcmFileFormat format;
      ASSERT_TRUE(format.loadFile(file.string().c_str()).good());
      DcmDataset& d = *format.getDataset();
      d.putAndInsertUint16(DCM_BitsAllocated, 8);
      d.putAndInsertUint16(DCM_BitsStored, 8);
      d.putAndInsertUint16(DCM_HighBit, 7);
      d.putAndInsertUint16(DCM_PixelRepresentation, 0);
      d.putAndInsertString(DCM_RescaleSlope, "4");
      d.putAndInsertString(DCM_RescaleIntercept, "-1000");
      d.putAndInsertUint8Array(DCM_PixelData, pixels.data(), static_cast<unsigned long>(pixels.size()));
      if (xfer == EXS_JPEGProcess1) {
        const DJ_RPLossy quality(100);
        ASSERT_TRUE(d.chooseRepresentation(xfer, &quality).good());
        ASSERT_TRUE(d.canWriteXfer(xfer));
      }
      ASSERT_TRUE(format.saveFile(file.string().c_str(), xfer).good());
    }
    auto loaded = ReadDicomSeries(tmp.path());
    ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
    EXPECT_EQ(loaded->summary.transfer_syntax_uid, DcmXfer(xfer).getXferID());
    const int tolerance = xfer == EXS_JPEGProcess1 ? 4 * 3 : 0;  // 3 grey levels x slope 4
    for (int k = 0; k < kSlices; ++k) {
      for (int j = 0; j < rows; ++j) {
        for (int i = 0; i < columns; ++i) {
          const int expected = 4 * pixels[static_cast<size_t>(j * columns + i)] - 1000;
          ASSERT_NEAR(loaded->volume.at(i, j, k), expected, tolerance) << i << "," << j << "," << k;
        }
      }
    }
  }
}

// ---- identity and file-set oddities ------------------------------------------------

TEST(DicomSeries, BlankUidsStillLoadWithAWarning) {
  TempDir tmp("blank");
  const Volume v = WriteSeries(tmp.path());
  for (int k = 0; k < kSlices; ++k) {
    EditFile(Slice(tmp.path(), k), [](DcmDataset& d, DcmMetaInfo& m) {
      d.putAndInsertString(DCM_SeriesInstanceUID, "");
      d.putAndInsertString(DCM_StudyInstanceUID, "");
      d.putAndInsertString(DCM_SOPInstanceUID, "");
      m.putAndInsertString(DCM_MediaStorageSOPInstanceUID, "");
    });
  }
  auto loaded = ReadDicomSeries(tmp.path());
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  EXPECT_EQ(loaded->volume.voxels, v.voxels);
  EXPECT_TRUE(loaded->volume.geometry.SameGrid(v.geometry, 1e-4));
  EXPECT_TRUE(loaded->summary.series_instance_uid.empty());
  EXPECT_TRUE(AnyContains(loaded->warnings, "blank UIDs"));
  EXPECT_TRUE(AnyContains(loaded->warnings, "SeriesInstanceUID, StudyInstanceUID, SOPInstanceUID"));
}

TEST(DicomSeries, BlankUidSeriesWithDifferentNumbersStayApart) {
  TempDir tmp("blank_two");
  CtSeriesMetadata a;
  a.series_number = 1;
  CtSeriesMetadata b;
  b.series_number = 2;
  b.modality = "MR";
  WriteSeries(tmp / "a", a);
  WriteSeries(tmp / "b", b);
  for (const char* sub : {"a", "b"}) {
    for (int k = 0; k < kSlices; ++k) {
      EditFile(Slice(tmp / sub, k),
               [](DcmDataset& d, DcmMetaInfo&) { d.putAndInsertString(DCM_SeriesInstanceUID, ""); });
    }
  }
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(scan->series.size(), 2u);
  auto loaded = ReadDicomSeries(tmp.path());  // the only CT
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  EXPECT_EQ(loaded->summary.modality, "CT");
}

TEST(DicomSeries, DicomdirIsSkippedAndTheImagesAreRead) {
  TempDir tmp("dicomdir");
  // DICOMDIR file IDs allow only 8-character upper-case components: no ".dcm".
  const Volume v = WriteSeries(tmp / "SERIES1");
  for (int k = 0; k < kSlices; ++k) {
    fs::rename(Slice(tmp / "SERIES1", k), tmp / "SERIES1" / ("IM" + std::to_string(k + 1)));
  }
  {
    // DicomDirInterface resolves file IDs against the working directory;
    // the guard restores it even when an assertion returns early.
    struct WorkingDirectory {
      fs::path previous = fs::current_path();
      ~WorkingDirectory() { fs::current_path(previous); }
    } restore;
    fs::current_path(tmp.path());
    DicomDirInterface dicomdir;
    dicomdir.enableInventMode(OFTrue);  // the writer leaves StudyDate/Time/ID empty (type 2)
    ASSERT_TRUE(
        dicomdir.createNewDicomDir(DicomDirInterface::AP_GeneralPurpose, "DICOMDIR", "FRACRECON").good());
    for (int k = 0; k < kSlices; ++k) {
      const std::string id = "SERIES1/IM" + std::to_string(k + 1);
      EXPECT_TRUE(dicomdir.addDicomFile(id.c_str()).good()) << id;
    }
    ASSERT_TRUE(dicomdir.writeDicomDir().good());
  }
  ASSERT_TRUE(fs::exists(tmp / "DICOMDIR"));
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  EXPECT_EQ(scan->skipped_non_image, 1);
  EXPECT_EQ(scan->skipped_non_dicom, 0);
  EXPECT_EQ(scan->dicom_files, kSlices);
  EXPECT_TRUE(scan->warnings.empty()) << scan->warnings.front();
  auto loaded = ReadDicomSeries(tmp.path());
  ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
  EXPECT_EQ(loaded->volume.voxels, v.voxels);
  EXPECT_TRUE(loaded->warnings.empty());
}

TEST(DicomSeries, FilesWithoutThePart10PreambleAreRead) {
  for (const E_TransferSyntax xfer : {EXS_LittleEndianImplicit, EXS_LittleEndianExplicit}) {
    TempDir tmp(xfer == EXS_LittleEndianImplicit ? "bare_implicit" : "bare_explicit");
    const Volume v = WriteSeries(tmp.path());
    for (int k = 0; k < kSlices; ++k) {
      DcmFileFormat format;
      ASSERT_TRUE(format.loadFile(Slice(tmp.path(), k).string().c_str()).good());
      format.loadAllDataIntoMemory();
      // The bare data set, no preamble and no meta header (ACR-NEMA style).
      ASSERT_TRUE(format.getDataset()->saveFile(Slice(tmp.path(), k).string().c_str(), xfer).good());
    }
    {
      std::ifstream in(Slice(tmp.path(), 0), std::ios::binary);
      char head[132] = {};
      in.read(head, sizeof(head));
      ASSERT_NE(std::string(head + 128, 4), "DICM");
    }
    auto loaded = ReadDicomSeries(tmp.path());
    ASSERT_TRUE(loaded.ok()) << loaded.error().ToString();
    EXPECT_EQ(loaded->volume.voxels, v.voxels);
    EXPECT_TRUE(loaded->volume.geometry.SameGrid(v.geometry, 1e-4));
  }
}

TEST(DicomSeries, ScanSummaryDescribesTheSeries) {
  TempDir tmp("summary");
  CtSeriesMetadata meta;
  meta.series_description = "ankle 0.5";
  meta.series_number = 7;
  meta.transfer_syntax_uid = "1.2.840.10008.1.2.5";
  meta.reverse_instance_numbers = true;
  WriteSeries(tmp.path(), meta);
  auto scan = ScanDicomDirectory(tmp.path());
  ASSERT_TRUE(scan.ok());
  ASSERT_EQ(scan->series.size(), 1u);
  const SeriesSummary& s = scan->series[0];
  const ImageGeometry g = SmallGeometry();
  EXPECT_EQ(s.modality, "CT");
  EXPECT_EQ(s.description, "ankle 0.5");
  EXPECT_EQ(s.series_number, 7);
  EXPECT_EQ(s.slices, kSlices);
  EXPECT_EQ(s.dimensions, (std::array<int, 3>{12, 10, kSlices}));
  EXPECT_NEAR(s.spacing_mm.x(), 0.5, 1e-12);
  EXPECT_NEAR(s.spacing_mm.y(), 0.75, 1e-12);
  EXPECT_NEAR(s.spacing_mm.z(), 2.0, 1e-9);
  for (int a = 0; a < 6; ++a)
    EXPECT_NEAR(s.orientation[static_cast<size_t>(a)], g.direction(a % 3, a / 3), 1e-12);
  EXPECT_EQ(s.transfer_syntax_uid, "1.2.840.10008.1.2.5");
  EXPECT_EQ(s.transfer_syntax_name, "RLE Lossless");
  EXPECT_TRUE(s.problems.empty()) << s.problems.front();
  ASSERT_EQ(s.files.size(), static_cast<size_t>(kSlices));
  EXPECT_TRUE(Contains(s.files.front(), "IM00001.dcm"));  // sorted along the normal
  EXPECT_TRUE(Contains(s.files.back(), "IM00006.dcm"));
}

TEST(DicomSeries, ConcurrentReadsAgree) {
  TempDir tmp("threads");
  CtSeriesMetadata meta;
  meta.transfer_syntax_uid = "1.2.840.10008.1.2.4.80";  // a codec, so registration is exercised
  const Volume v = WriteSeries(tmp.path(), meta);
  std::vector<std::thread> threads;
  std::vector<int> ok(4, 0);
  for (size_t t = 0; t < ok.size(); ++t) {
    threads.emplace_back([&, t] {
      auto loaded = ReadDicomSeries(tmp.path());
      ok[t] = loaded.ok() && loaded->volume.voxels == v.voxels;
    });
  }
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(std::count(ok.begin(), ok.end(), 1), 4);
}

TEST(DicomSeries, BadOptionsAreRefused) {
  TempDir tmp("options");
  WriteSeries(tmp.path());
  EXPECT_FALSE(ReadDicomSeries(tmp.path(), {.max_voxels = 0}).ok());
  EXPECT_FALSE(ReadDicomSeries(tmp.path(), {.spacing_tolerance = 0.0}).ok());
}

}  // namespace
}  // namespace fracrecon::io
