// DICOM series ingest: scan a directory, group by series, pick one, check its
// geometry from the headers, then decode its slices into an int16 HU Volume.
// DCMTK parses and decodes; JPEG 2000 frames go to OpenJPEG (dicom_jpeg2000.cc).
#include "engine/io/dicom_series.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dccodec.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcpixel.h>
#include <dcmtk/dcmdata/dcpixseq.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "engine/io/dicom_codecs.h"
#include "engine/io/dicom_jpeg2000.h"
#include "engine/io/dicom_slice.h"

namespace fracrecon::io {
namespace {

namespace fs = std::filesystem;
using internal::ClassifiedFile;
using internal::FileKind;
using internal::SliceHeader;

constexpr char kJpeg2000LosslessUid[] = "1.2.840.10008.1.2.4.90";
constexpr char kJpeg2000Uid[] = "1.2.840.10008.1.2.4.91";
// How many file names a warning lists before it says "and N more".
constexpr size_t kNamesInWarnings = 3;

bool IsJpeg2000(const std::string& uid) { return uid == kJpeg2000LosslessUid || uid == kJpeg2000Uid; }

// Files whose SeriesInstanceUID was blanked (de-identification) would all
// collapse into one "series"; keep apart what is visibly different.
std::string GroupKey(const SliceHeader& h) {
  if (!h.series_instance_uid.empty()) return "uid:" + h.series_instance_uid;
  return "blank:" + h.study_instance_uid + "|" + h.modality + "|" + std::to_string(h.series_number) + "|" +
         h.description + "|" + h.frame_of_reference_uid;
}

std::string Fmt(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

std::string ListOfNames(const std::vector<fs::path>& names) {
  std::string s;
  for (size_t i = 0; i < names.size() && i < kNamesInWarnings; ++i) s += (i ? ", " : "") + names[i].string();
  if (names.size() > kNamesInWarnings)
    s += " and " + std::to_string(names.size() - kNamesInWarnings) + " more";
  return s;
}

std::string DescribeSeries(const SeriesSummary& s) {
  return (s.series_instance_uid.empty() ? std::string("(blank SeriesInstanceUID)") : s.series_instance_uid) +
         "  " + (s.modality.empty() ? "?" : s.modality) + "  '" + s.description + "'  " +
         std::to_string(s.slices) + (s.slices == 1 ? " slice" : " slices");
}

std::string ListSeries(const std::vector<SeriesSummary>& series) {
  std::string s;
  for (const SeriesSummary& one : series) s += "\n  " + DescribeSeries(one);
  return s;
}

// What a decoded slice needs beyond its geometry; checked before any pixel is read.
Status CheckPixelModule(const SliceHeader& h) {
  const std::string file = h.file.string();
  if (!h.read_error.empty()) {
    return MakeError(ErrorCode::kFormat,
                     file + ": truncated or corrupt file (DCMTK stopped reading: " + h.read_error + ")");
  }
  if (!h.has_pixel_data) return MakeError(ErrorCode::kFormat, file + ": (7FE0,0010) PixelData missing");
  if (h.frames > 1) {
    return MakeError(ErrorCode::kUnsupported,
                     file + ": multi-frame image (" + std::to_string(h.frames) +
                         " frames); only one image per file (CT Image Storage) is supported");
  }
  if (h.samples_per_pixel != 1) {
    return MakeError(ErrorCode::kUnsupported, file + ": " + std::to_string(h.samples_per_pixel) +
                                                  " samples per pixel (colour); CT must be greyscale");
  }
  if (h.bits_allocated != 8 && h.bits_allocated != 16) {
    return MakeError(ErrorCode::kUnsupported, file + ": (0028,0100) BitsAllocated " +
                                                  std::to_string(h.bits_allocated) +
                                                  "; only 8 and 16 are supported");
  }
  if (h.bits_stored < 1 || h.bits_stored > h.bits_allocated || h.high_bit < h.bits_stored - 1 ||
      h.high_bit >= h.bits_allocated) {
    return MakeError(ErrorCode::kFormat, file + ": inconsistent pixel module: BitsAllocated " +
                                             std::to_string(h.bits_allocated) + ", BitsStored " +
                                             std::to_string(h.bits_stored) + ", HighBit " +
                                             std::to_string(h.high_bit));
  }
  if (!std::isfinite(h.rescale_slope) || h.rescale_slope == 0.0 || !std::isfinite(h.rescale_intercept)) {
    return MakeError(ErrorCode::kFormat, file + ": (0028,1053) RescaleSlope " + Fmt(h.rescale_slope) +
                                             " / (0028,1052) RescaleIntercept " + Fmt(h.rescale_intercept) +
                                             " cannot map stored values to HU");
  }
  if (h.rows <= 0 || h.columns <= 0) {
    return MakeError(ErrorCode::kFormat, file + ": (0028,0010) Rows x (0028,0011) Columns is " +
                                             std::to_string(h.columns) + " x " + std::to_string(h.rows) +
                                             "; an image needs at least one pixel");
  }
  // Native pixel data must hold Rows x Columns samples: checked from the
  // declared length, so absurd dimensions are refused before any allocation.
  const uint64_t bytes_needed =
      uint64_t(h.rows) * uint64_t(h.columns) * uint64_t(h.bits_allocated / 8) * uint64_t(std::max(h.frames, 1));
  if (h.native_pixel_bytes && *h.native_pixel_bytes < bytes_needed) {
    return MakeError(ErrorCode::kFormat,
                     file + ": truncated pixel data: (7FE0,0010) PixelData holds " +
                         std::to_string(*h.native_pixel_bytes) + " bytes where " + std::to_string(h.columns) +
                         " x " + std::to_string(h.rows) + " x " + std::to_string(h.bits_allocated) +
                         " bits need " + std::to_string(bytes_needed) +
                         " (Rows x Columns do not match the pixel data)");
  }
  if (IsJpeg2000(h.transfer_syntax_uid)) return {};
  const DcmXfer xfer(h.transfer_syntax_uid.c_str());
  if (xfer.getXfer() == EXS_Unknown) {
    return MakeError(ErrorCode::kUnsupported, file + ": transfer syntax " + h.transfer_syntax_uid +
                                                  " is not one fracrecon can decode");
  }
  if (xfer.isEncapsulated() && !DcmCodecList::canChangeCoding(xfer.getXfer(), EXS_LittleEndianExplicit)) {
    return MakeError(ErrorCode::kUnsupported, file + ": no decoder for transfer syntax " +
                                                  h.transfer_syntax_name + " (" + h.transfer_syntax_uid +
                                                  ")");
  }
  return {};
}

// Stored pixel value -> HU, per PS3.3 C.7.6.3 (HighBit, BitsStored, sign) and
// C.11.1 (modality LUT as RescaleSlope/Intercept). Out-of-int16 HU is clamped
// and counted.
class StoredToHu {
 public:
  StoredToHu(const SliceHeader& h, int bits_stored, int shift, bool is_signed)
      : bits_(bits_stored),
        shift_(shift),
        signed_(is_signed),
        slope_(h.rescale_slope),
        intercept_(h.rescale_intercept),
        integer_(h.rescale_slope == 1.0 && h.rescale_intercept == std::floor(h.rescale_intercept) &&
                 std::abs(h.rescale_intercept) < 1e9),
        mask_(bits_stored >= 32 ? 0xFFFFFFFFu : ((1u << bits_stored) - 1u)) {}

  // raw: the bits as stored (before HighBit shift and masking).
  int16_t operator()(uint32_t raw, int64_t& clamped) const {
    const uint32_t bits = (raw >> shift_) & mask_;
    int64_t value = bits;
    if (signed_ && bits_ < 32 && (bits & (1u << (bits_ - 1))) != 0) value -= int64_t{1} << bits_;
    return ToHu(value, clamped);
  }

  int16_t ToHu(int64_t value, int64_t& clamped) const {
    int64_t hu = integer_ ? value + static_cast<int64_t>(intercept_)
                          : std::llround(static_cast<double>(value) * slope_ + intercept_);
    if (hu < std::numeric_limits<int16_t>::min()) {
      ++clamped;
      hu = std::numeric_limits<int16_t>::min();
    } else if (hu > std::numeric_limits<int16_t>::max()) {
      ++clamped;
      hu = std::numeric_limits<int16_t>::max();
    }
    return static_cast<int16_t>(hu);
  }

 private:
  int bits_;
  int shift_;
  bool signed_;
  double slope_;
  double intercept_;
  bool integer_;
  uint32_t mask_;
};

// The data set's encapsulated pixel data in its own transfer syntax, or
// nullptr (no PixelData, or not encapsulated).
DcmPixelSequence* EncapsulatedSequence(DcmDataset& data) {
  DcmElement* element = nullptr;
  if (data.findAndGetElement(DCM_PixelData, element).bad() || element == nullptr) return nullptr;
  auto* pixel = dynamic_cast<DcmPixelData*>(element);
  DcmPixelSequence* sequence = nullptr;
  if (pixel == nullptr ||
      pixel->getEncapsulatedRepresentation(data.getOriginalXfer(), nullptr, sequence).bad()) {
    return nullptr;
  }
  return sequence;
}

Status DecodeJpeg2000Slice(DcmDataset& data, const SliceHeader& h, int16_t* out, int64_t& clamped) {
  const std::string file = h.file.string();
  DcmElement* element = nullptr;
  if (data.findAndGetElement(DCM_PixelData, element).bad() || element == nullptr) {
    return MakeError(ErrorCode::kFormat, file + ": (7FE0,0010) PixelData missing");
  }
  DcmPixelSequence* sequence = EncapsulatedSequence(data);
  if (sequence == nullptr) {
    return MakeError(ErrorCode::kFormat,
                     file + ": JPEG 2000 transfer syntax but the pixel data is not encapsulated");
  }
  // Item 0 is the basic offset table; a single-frame image's codestream is the
  // concatenation of all further fragments.
  std::vector<uint8_t> codestream;
  for (unsigned long i = 1; i < sequence->card(); ++i) {
    DcmPixelItem* item = nullptr;
    Uint8* bytes = nullptr;
    if (sequence->getItem(item, i).bad() || item == nullptr) break;
    if (item->getLength() == 0) continue;
    if (item->getUint8Array(bytes).bad() || bytes == nullptr) {
      return MakeError(ErrorCode::kFormat,
                       file + ": JPEG 2000 fragment " + std::to_string(i) + " unreadable");
    }
    codestream.insert(codestream.end(), bytes, bytes + item->getLength());
  }
  const int64_t pixels = int64_t{h.rows} * h.columns;
  FRACRECON_ASSIGN_OR_RETURN(internal::Jpeg2000Image image,
                             internal::DecodeJpeg2000(codestream.data(), codestream.size(), pixels, file));
  if (image.width != h.columns || image.height != h.rows) {
    return MakeError(ErrorCode::kFormat, file + ": JPEG 2000 frame is " + std::to_string(image.width) +
                                             " x " + std::to_string(image.height) + " but the header says " +
                                             std::to_string(h.columns) + " x " + std::to_string(h.rows));
  }
  const bool dicom_signed = h.pixel_representation == 1;
  if (image.is_signed == dicom_signed) {
    // The codestream carries the true sample values: no masking needed.
    const StoredToHu convert(h, image.precision, 0, dicom_signed);
    for (int64_t p = 0; p < pixels; ++p)
      out[p] = convert.ToHu(image.samples[static_cast<size_t>(p)], clamped);
  } else {
    // Some encoders store signed data as unsigned samples (or the reverse);
    // PixelRepresentation decides, as in the other syntaxes.
    const StoredToHu convert(h, image.precision, 0, dicom_signed);
    for (int64_t p = 0; p < pixels; ++p) {
      out[p] = convert(static_cast<uint32_t>(image.samples[static_cast<size_t>(p)]), clamped);
    }
  }
  return {};
}

// Whether DCMTK 3.6.7 can scan a JPEG fragment for its bit depth. Its
// DJCodecDecoder::scanJpegDataForBitDepth walks the markers up to the first
// SOF and, on a TEM marker (FF 01), does not advance: it never returns. A
// fuzzed fragment beginning FF FF FF FF 01 hung the ingest (fuzz_dicom_series,
// decision 0085's session). This is the same walk, refusing what would hang
// it; anything else it stops at, DCMTK refuses cleanly itself.
Status CheckJpegScanEnds(const Uint8* data, Uint32 length, const std::string& file, unsigned long fragment) {
  Uint32 offset = 0;
  while (offset + 4 < length) {
    if (data[offset] != 0xFF) return {};  // DCMTK: invalid marker, it stops
    const Uint8 m = data[offset + 1];
    const bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
    if (sof) return {};
    if (m == 0x01) {
      return MakeError(ErrorCode::kFormat, file + ": corrupt JPEG pixel data: fragment " +
                                               std::to_string(fragment) +
                                               " has a TEM marker (FF 01) at byte " + std::to_string(offset) +
                                               " before its frame header");
    }
    if (m == 0xFF) {
      offset += 1;  // fill byte
    } else if (m >= 0xD0 && m <= 0xD9) {
      offset += 2;  // RSTn, SOI, EOI
    } else if (m == 0xC4 || m == 0xC8 || m == 0xCC || m >= 0xDA) {
      offset += ((Uint32{data[offset + 2]} << 8) | data[offset + 3]) + 2;  // a segment with a length
    } else if (m > 2 && m <= 0xBF) {
      offset += 2;  // reserved markers
    } else {
      return {};  // DCMTK: invalid marker, it stops
    }
  }
  return {};
}

Status CheckJpegFragments(DcmDataset& data, const std::string& file) {
  DcmPixelSequence* sequence = EncapsulatedSequence(data);
  if (sequence == nullptr) return {};
  // Item 0 is the basic offset table.
  for (unsigned long i = 1; i < sequence->card(); ++i) {
    DcmPixelItem* item = nullptr;
    Uint8* bytes = nullptr;
    if (sequence->getItem(item, i).bad() || item == nullptr) break;
    if (item->getLength() == 0 || item->getUint8Array(bytes).bad() || bytes == nullptr) continue;
    FRACRECON_RETURN_IF_ERROR(CheckJpegScanEnds(bytes, item->getLength(), file, i));
  }
  return {};
}

// Decodes one slice into out[rows*columns] (row-major, i.e. x fastest).
Status DecodeSlice(const SliceHeader& h, int16_t* out, int64_t& clamped) {
  const std::string file = h.file.string();
  DcmFileFormat format;
  const OFCondition status = format.loadFile(OFFilename(file.c_str()));
  if (status.bad()) {
    return MakeError(ErrorCode::kFormat, file +
                                             ": truncated or corrupt file, pixel data unreadable (DCMTK: " +
                                             std::string(status.text()) + ")");
  }
  DcmDataset& data = *format.getDataset();
  if (IsJpeg2000(h.transfer_syntax_uid)) return DecodeJpeg2000Slice(data, h, out, clamped);
  if (DcmXfer(data.getOriginalXfer()).isEncapsulated()) {
    FRACRECON_RETURN_IF_ERROR(CheckJpegFragments(data, file));
    const OFCondition decoded = data.chooseRepresentation(EXS_LittleEndianExplicit, nullptr);
    if (decoded.bad() || !data.canWriteXfer(EXS_LittleEndianExplicit)) {
      return MakeError(ErrorCode::kFormat, file + ": decoding " + h.transfer_syntax_name +
                                               " pixel data failed (DCMTK: " + std::string(decoded.text()) +
                                               ")");
    }
  }
  DcmElement* element = nullptr;
  if (data.findAndGetElement(DCM_PixelData, element).bad() || element == nullptr) {
    return MakeError(ErrorCode::kFormat, file + ": (7FE0,0010) PixelData missing");
  }
  const size_t pixels = static_cast<size_t>(h.rows) * static_cast<size_t>(h.columns);
  const size_t bytes_needed = pixels * static_cast<size_t>(h.bits_allocated / 8);
  const size_t bytes_present = element->getLength();
  if (bytes_present < bytes_needed) {
    return MakeError(ErrorCode::kFormat,
                     file + ": truncated pixel data: " + std::to_string(bytes_present) + " bytes where " +
                         std::to_string(h.columns) + " x " + std::to_string(h.rows) + " x " +
                         std::to_string(h.bits_allocated) + " bits need " + std::to_string(bytes_needed));
  }
  // DCMTK hands OW values in host byte order and OB values as bytes; the VR
  // decides which accessor answers.
  Uint16* words = nullptr;
  Uint8* bytes = nullptr;
  if (element->getUint16Array(words).bad()) words = nullptr;
  if (words == nullptr) {
    const OFCondition got = element->getUint8Array(bytes);
    if (got.bad() || bytes == nullptr) {
      return MakeError(ErrorCode::kFormat,
                       file + ": pixel data unreadable (DCMTK: " + std::string(got.text()) + ")");
    }
  }
  const StoredToHu convert(h, h.bits_stored, h.high_bit + 1 - h.bits_stored, h.pixel_representation == 1);
  if (h.bits_allocated == 16) {
    for (size_t p = 0; p < pixels; ++p) {
      const uint32_t raw =
          words != nullptr ? words[p] : static_cast<uint32_t>(bytes[2 * p] | (bytes[2 * p + 1] << 8));
      out[p] = convert(raw, clamped);
    }
  } else {
    for (size_t p = 0; p < pixels; ++p) {
      const uint32_t raw =
          bytes != nullptr ? bytes[p] : static_cast<uint32_t>((words[p / 2] >> (8 * (p % 2))) & 0xFF);
      out[p] = convert(raw, clamped);
    }
  }
  return {};
}

// The scan plus, for each summary, the headers of its slices (same order).
struct ScannedDirectory {
  DirectoryScan scan;
  std::vector<std::vector<SliceHeader>> slices;
  // Files that are not images, each as "file: what it is" (for reject_other_files).
  std::vector<std::string> other_files;
};

SeriesSummary Summarize(std::vector<SliceHeader>& slices) {
  SeriesSummary s;
  std::sort(slices.begin(), slices.end(),
            [](const SliceHeader& a, const SliceHeader& b) { return a.file < b.file; });
  {
    const SliceHeader& f = slices.front();
    s.series_instance_uid = f.series_instance_uid;
    s.study_instance_uid = f.study_instance_uid;
    s.modality = f.modality;
    s.description = f.description;
    s.series_number = f.series_number;
    s.transfer_syntax_uid = f.transfer_syntax_uid;
    s.transfer_syntax_name = f.transfer_syntax_name;
    s.slices = static_cast<int>(slices.size());
    s.dimensions = {f.columns, f.rows, s.slices};
    if (f.pixel_spacing_mm)
      s.spacing_mm = Eigen::Vector3d((*f.pixel_spacing_mm)[1], (*f.pixel_spacing_mm)[0], 0.0);
    if (f.orientation) s.orientation = *f.orientation;
  }
  if (s.modality != "CT") {
    s.problems.push_back("modality " + (s.modality.empty() ? std::string("(missing)") : s.modality) +
                         " is not CT");
  }
  for (const SliceHeader& h : slices) {
    if (Status ok = CheckPixelModule(h); !ok) {
      s.problems.push_back(ok.error().message);
      break;
    }
  }
  auto stack = internal::AnalyzeStack(slices, {});
  if (stack.ok()) {
    std::vector<SliceHeader> sorted;
    sorted.reserve(slices.size());
    for (size_t i : stack->order) sorted.push_back(std::move(slices[i]));
    slices = std::move(sorted);
    s.spacing_mm.z() = stack->geometry.spacing_mm.z();
  } else {
    s.problems.push_back(stack.error().message);
    s.spacing_mm.z() = internal::MedianSliceGap(slices);
  }
  for (const SliceHeader& h : slices) s.files.push_back(h.file.string());
  return s;
}

Result<ScannedDirectory> Scan(const fs::path& dir) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return MakeError(ErrorCode::kNotFound, dir.string() + ": no such directory");
  if (!fs::is_directory(dir, ec)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     dir.string() + ": not a directory (give the folder of the series)");
  }
  internal::EnsureDcmtkCodecsRegistered();

  ScannedDirectory out;
  DirectoryScan& scan = out.scan;
  std::vector<fs::path> files;
  fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec);
  if (ec) return MakeError(ErrorCode::kIo, dir.string() + ": cannot list the directory: " + ec.message());
  for (const fs::recursive_directory_iterator end; it != end; it.increment(ec)) {
    if (ec) break;
    std::error_code type_ec;
    if (it->is_regular_file(type_ec)) files.push_back(it->path());
  }
  if (ec) scan.warnings.push_back(dir.string() + ": listing stopped early: " + ec.message());
  std::sort(files.begin(), files.end());
  scan.files_seen = static_cast<int>(files.size());

  std::vector<fs::path> not_dicom;
  std::vector<std::string> unreadable;
  std::map<std::string, size_t> group_of_key;
  std::vector<std::vector<SliceHeader>> groups;
  for (const fs::path& file : files) {
    ClassifiedFile c = internal::ReadSliceHeader(file);
    switch (c.kind) {
      case FileKind::kNotDicom:
        not_dicom.push_back(file);
        out.other_files.push_back(file.string() + ": not a DICOM file (no DICM marker, no data set at its start)");
        break;
      case FileKind::kUnreadable:
        unreadable.push_back(file.string() + ": " + c.reason);
        out.other_files.push_back(file.string() + ": unreadable DICOM: " + c.reason);
        break;
      case FileKind::kNonImage:
        ++scan.skipped_non_image;
        out.other_files.push_back(file.string() + ": DICOM without an image (" + c.reason + ")");
        break;
      case FileKind::kImage: {
        ++scan.dicom_files;
        const std::string key = GroupKey(c.header);
        auto [slot, inserted] = group_of_key.emplace(key, groups.size());
        if (inserted) groups.emplace_back();
        groups[slot->second].push_back(std::move(c.header));
        break;
      }
    }
  }
  scan.skipped_non_dicom = static_cast<int>(not_dicom.size() + unreadable.size());
  if (!not_dicom.empty()) {
    scan.warnings.push_back("skipped " + std::to_string(not_dicom.size()) +
                            " non-DICOM file(s): " + ListOfNames(not_dicom));
  }
  for (size_t i = 0; i < unreadable.size() && i < kNamesInWarnings; ++i) {
    scan.warnings.push_back("skipped unreadable DICOM file " + unreadable[i]);
  }
  if (unreadable.size() > kNamesInWarnings) {
    scan.warnings.push_back("skipped " + std::to_string(unreadable.size() - kNamesInWarnings) +
                            " more unreadable DICOM files");
  }

  std::vector<SeriesSummary> summaries;
  for (auto& group : groups) summaries.push_back(Summarize(group));
  std::vector<size_t> order(groups.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const SeriesSummary& x = summaries[a];
    const SeriesSummary& y = summaries[b];
    return std::tie(x.modality, x.description, x.series_number, x.series_instance_uid) <
           std::tie(y.modality, y.description, y.series_number, y.series_instance_uid);
  });
  for (size_t i : order) {
    scan.series.push_back(std::move(summaries[i]));
    out.slices.push_back(std::move(groups[i]));
  }
  return out;
}

std::string BlankUidWarning(const std::vector<SliceHeader>& slices) {
  std::vector<std::string> blank;
  const auto any_blank = [&](auto member) {
    return std::any_of(slices.begin(), slices.end(),
                       [&](const SliceHeader& h) { return (h.*member).empty(); });
  };
  if (any_blank(&SliceHeader::series_instance_uid)) blank.push_back("SeriesInstanceUID");
  if (any_blank(&SliceHeader::study_instance_uid)) blank.push_back("StudyInstanceUID");
  if (any_blank(&SliceHeader::sop_instance_uid)) blank.push_back("SOPInstanceUID");
  if (blank.empty()) return {};
  std::string names;
  for (size_t i = 0; i < blank.size(); ++i) names += (i ? ", " : "") + blank[i];
  return "blank UIDs (de-identified data?): " + names +
         " empty; the series was grouped by study, modality, series number and description instead";
}

}  // namespace

Result<DirectoryScan> ScanDicomDirectory(const std::filesystem::path& dir) {
  FRACRECON_ASSIGN_OR_RETURN(ScannedDirectory scanned, Scan(dir));
  return std::move(scanned.scan);
}

Result<LoadedSeries> ReadDicomSeries(const std::filesystem::path& dir, const SeriesReadOptions& options) {
  if (options.max_voxels <= 0 || !(options.spacing_tolerance > 0 && options.spacing_tolerance < 0.5) ||
      !(options.orientation_tolerance > 0 && options.orientation_tolerance < 0.1)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "SeriesReadOptions: max_voxels must be > 0, spacing_tolerance in (0, 0.5), "
                     "orientation_tolerance in (0, 0.1)");
  }
  FRACRECON_ASSIGN_OR_RETURN(ScannedDirectory scanned, Scan(dir));
  const DirectoryScan& scan = scanned.scan;
  const std::string where = dir.string();
  if (scan.files_seen == 0) {
    return MakeError(ErrorCode::kNotFound, where + ": empty directory, no files to read");
  }
  if (options.reject_other_files && !scanned.other_files.empty()) {
    const size_t more = scanned.other_files.size() - 1;
    return MakeError(ErrorCode::kFormat,
                     scanned.other_files.front() +
                         (more > 0 ? " (and " + std::to_string(more) + " more file(s) that are not images)" : "") +
                         "; every file of the series must be a DICOM image");
  }
  if (scan.series.empty()) {
    std::string detail = std::to_string(scan.files_seen) +
                         " file(s): " + std::to_string(scan.skipped_non_dicom) +
                         " not DICOM or unreadable, " + std::to_string(scan.skipped_non_image) +
                         " DICOM without an image (e.g. DICOMDIR)";
    return MakeError(ErrorCode::kNotFound, where + ": no DICOM images (" + detail + ")");
  }

  size_t chosen = scan.series.size();
  if (!options.series_instance_uid.empty()) {
    for (size_t i = 0; i < scan.series.size(); ++i) {
      if (scan.series[i].series_instance_uid == options.series_instance_uid) chosen = i;
    }
    if (chosen == scan.series.size()) {
      return MakeError(ErrorCode::kNotFound, where + ": no series with SeriesInstanceUID " +
                                                 options.series_instance_uid +
                                                 "; the directory holds:" + ListSeries(scan.series));
    }
  } else {
    std::vector<size_t> ct;
    for (size_t i = 0; i < scan.series.size(); ++i) {
      if (scan.series[i].modality == "CT") ct.push_back(i);
    }
    if (ct.empty()) {
      return MakeError(ErrorCode::kUnsupported, where +
                                                    ": no CT series; fracrecon reconstructs from CT only, "
                                                    "and the directory holds:" +
                                                    ListSeries(scan.series));
    }
    if (ct.size() > 1) {
      std::vector<SeriesSummary> cts;
      for (size_t i : ct) cts.push_back(scan.series[i]);
      return MakeError(
          ErrorCode::kInvalidArgument,
          where + ": " + std::to_string(ct.size()) +
              " CT series and none chosen; choose one by its SeriesInstanceUID:" + ListSeries(cts));
    }
    chosen = ct.front();
  }

  if (options.reject_other_files && scan.series.size() > 1) {
    // Every file was sent as a slice of one series: name one that is not.
    const SeriesSummary& other = scan.series[chosen == 0 ? 1 : 0];
    std::string message = (other.files.empty() ? std::string("a file") : other.files.front()) +
                          " is not part of the series (" + DescribeSeries(other) + " beside " +
                          DescribeSeries(scan.series[chosen]) + ")";
    for (const std::string& problem : other.problems) message += "; " + problem;
    return MakeError(ErrorCode::kInconsistent, message);
  }
  const SeriesSummary& summary = scan.series[chosen];
  const std::vector<SliceHeader>& slices = scanned.slices[chosen];
  if (summary.modality != "CT") {
    return MakeError(ErrorCode::kUnsupported,
                     where + ": series " + DescribeSeries(summary) + " is " +
                         (summary.modality.empty() ? std::string("of unknown modality") : summary.modality) +
                         ", not CT; fracrecon reconstructs from CT only");
  }
  for (const SliceHeader& h : slices) FRACRECON_RETURN_IF_ERROR(CheckPixelModule(h));

  // Memory guard from the headers alone, before anything is allocated.
  int64_t max_rows = 0;
  int64_t max_columns = 0;
  for (const SliceHeader& h : slices) {
    max_rows = std::max<int64_t>(max_rows, h.rows);
    max_columns = std::max<int64_t>(max_columns, h.columns);
  }
  const int64_t voxels = max_rows * max_columns * static_cast<int64_t>(slices.size());
  if (voxels > options.max_voxels) {
    return MakeError(ErrorCode::kResourceExhausted,
                     where + ": series " + DescribeSeries(summary) + " would be " +
                         std::to_string(max_columns) + " x " + std::to_string(max_rows) + " x " +
                         std::to_string(slices.size()) + " = " + std::to_string(voxels) + " voxels (" +
                         std::to_string(voxels * 2 / (1024 * 1024)) + " MiB), above the limit of " +
                         std::to_string(options.max_voxels) + " voxels (SeriesReadOptions::max_voxels)");
  }

  FRACRECON_ASSIGN_OR_RETURN(
      internal::StackGeometry stack,
      internal::AnalyzeStack(slices, {.spacing_tolerance = options.spacing_tolerance,
                                      .orientation_tolerance = options.orientation_tolerance}));

  LoadedSeries out;
  out.summary = summary;
  out.warnings = scan.warnings;
  out.warnings.insert(out.warnings.end(), stack.warnings.begin(), stack.warnings.end());
  if (std::string blank = BlankUidWarning(slices); !blank.empty()) out.warnings.push_back(blank);

  out.volume = Volume(stack.geometry);
  const size_t slice_voxels = static_cast<size_t>(stack.geometry.size.x()) * stack.geometry.size.y();
  int64_t clamped = 0;
  for (size_t k = 0; k < stack.order.size(); ++k) {
    FRACRECON_RETURN_IF_ERROR(
        DecodeSlice(slices[stack.order[k]], out.volume.voxels.data() + k * slice_voxels, clamped));
  }
  if (clamped > 0) {
    out.warnings.push_back(std::to_string(clamped) +
                           " voxel(s) outside the int16 range after RescaleSlope/Intercept were clamped to "
                           "[-32768, 32767] HU");
  }
  return out;
}

}  // namespace fracrecon::io
