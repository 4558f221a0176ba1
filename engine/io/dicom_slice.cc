// DCMTK adapter: the header of one DICOM file -> SliceHeader.
#include <cstdio>
#include <cstring>
#include <fstream>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmdata/dcstack.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmdata/dcxfer.h>

#include "engine/io/dicom_slice.h"
#include "engine/io/dicom_structure.h"

namespace fracrecon::io::internal {
namespace {

// Elements longer than this stay on disk while scanning (DCMTK loads them on
// demand), so a scan of a large series never reads its pixel data.
constexpr Uint32 kHeaderMaxReadLength = 4096;

std::string Trimmed(std::string s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  size_t first = 0;
  while (first < s.size() && s[first] == ' ') ++first;
  return s.substr(first);
}

std::string GetString(DcmItem& item, const DcmTagKey& tag) {
  OFString value;
  if (item.findAndGetOFStringArray(tag, value).bad()) return {};
  return Trimmed(value.c_str());
}

std::optional<int> GetInt(DcmItem& item, const DcmTagKey& tag) {
  // US (Rows, BitsAllocated...) and IS (InstanceNumber, NumberOfFrames) both
  // answer findAndGetSint32 in DCMTK only for some VRs, so try both readers.
  Uint16 u16 = 0;
  if (item.findAndGetUint16(tag, u16).good()) return static_cast<int>(u16);
  Sint32 s32 = 0;
  if (item.findAndGetSint32(tag, s32).good()) return static_cast<int>(s32);
  return std::nullopt;
}

// At least `count` numbers from a DS (or FD) element, else nullopt.
std::optional<std::vector<double>> GetDoubles(DcmItem& item, const DcmTagKey& tag, unsigned count) {
  std::vector<double> values(count);
  for (unsigned i = 0; i < count; ++i) {
    Float64 v = 0;
    if (item.findAndGetFloat64(tag, v, i).bad()) return std::nullopt;
    values[i] = v;
  }
  return values;
}

// A file without the 128-byte preamble and "DICM" may still be a bare data
// set (old ACR-NEMA style exports). Those start with a low group (0002 meta
// or 0008 identifying) in either byte order; anything else is not DICOM, and
// is not handed to DCMTK, whose guesses on text files produce noise.
bool LooksLikeBareDataset(const unsigned char* bytes, std::streamsize n) {
  if (n < 8) return false;
  const unsigned group_le = bytes[0] | (bytes[1] << 8);
  const unsigned element_le = bytes[2] | (bytes[3] << 8);
  const unsigned group_be = (bytes[0] << 8) | bytes[1];
  const unsigned element_be = (bytes[2] << 8) | bytes[3];
  const auto plausible = [](unsigned group, unsigned element) {
    return (group == 0x0002 || group == 0x0008) && element < 0x0100;
  };
  return plausible(group_le, element_le) || plausible(group_be, element_be);
}

// The first element of `item` (sequences included, pixel data not) whose
// declared length exceeds `file_bytes`, as "(gggg,eeee) declares N bytes", or
// "". DCMTK leaves a long value on disk and allocates its declared length when
// it is first read; CheckDicomStructure walks what it can parse, but a file
// whose meta information it cannot follow is left to DCMTK, whose reading may
// then differ (a 1.3 KiB file had DCMTK read a 4 GiB Rows value; found by
// fuzz_dicom_series). This checks DCMTK's own parse before any value is read.
std::string LengthPastTheFile(DcmItem& item, uint64_t file_bytes) {
  DcmStack stack;
  while (item.nextObject(stack, OFTrue).good()) {
    DcmObject* object = stack.top();
    const Uint32 length = object->getLengthField();
    if (length == DCM_UndefinedLength || length <= file_bytes || object->getTag() == DCM_PixelData) continue;
    char text[96];
    std::snprintf(text, sizeof text, "(%04X,%04X) declares %u bytes", object->getGTag(), object->getETag(), length);
    return text;
  }
  return "";
}

}  // namespace

ClassifiedFile ReadSliceHeader(const std::filesystem::path& file) {
  ClassifiedFile out;
  out.header.file = file;
  {
    std::ifstream in(file, std::ios::binary);
    unsigned char bytes[132] = {};
    in.read(reinterpret_cast<char*>(bytes), sizeof(bytes));
    const std::streamsize n = in.gcount();
    const bool part10 = n == 132 && std::memcmp(bytes + 128, "DICM", 4) == 0;
    if (!part10 && !LooksLikeBareDataset(bytes, n)) {
      out.kind = FileKind::kNotDicom;
      return out;
    }
  }
  // DCMTK recurses without limit into nested sequences: check first.
  if (const StructureCheck structure = CheckDicomStructure(file); !structure.ok) {
    out.kind = FileKind::kUnreadable;
    out.reason = structure.reason;
    return out;
  }

  DcmFileFormat format;
  const OFCondition status = format.loadFile(OFFilename(file.string().c_str()), EXS_Unknown, EGL_noChange,
                                             kHeaderMaxReadLength, ERM_autoDetect);
  DcmDataset& data = *format.getDataset();
  DcmMetaInfo& meta = *format.getMetaInfo();
  if (status.bad() && data.card() == 0) {
    out.kind = FileKind::kUnreadable;
    out.reason = status.text();
    return out;
  }
  std::error_code size_error;
  const uint64_t file_bytes = std::filesystem::file_size(file, size_error);
  for (DcmItem* item : {static_cast<DcmItem*>(&meta), static_cast<DcmItem*>(&data)}) {
    if (const std::string past = LengthPastTheFile(*item, size_error ? 0 : file_bytes); !past.empty()) {
      out.kind = FileKind::kUnreadable;
      out.reason = "element " + past + ", more than the whole file (" + std::to_string(file_bytes) + " bytes)";
      return out;
    }
  }
  SliceHeader& h = out.header;
  if (status.bad()) h.read_error = status.text();

  const std::string media_class = GetString(meta, DCM_MediaStorageSOPClassUID);
  if (media_class == UID_MediaStorageDirectoryStorage || data.tagExists(DCM_DirectoryRecordSequence)) {
    out.kind = FileKind::kNonImage;
    out.reason = "DICOMDIR";
    return out;
  }
  h.has_pixel_data = data.tagExists(DCM_PixelData);
  if (DcmElement* pixels = nullptr; h.has_pixel_data && !DcmXfer(data.getOriginalXfer()).isEncapsulated() &&
                                    data.findAndGetElement(DCM_PixelData, pixels).good() && pixels != nullptr) {
    h.native_pixel_bytes = pixels->getLength();  // the declared length; the value stays on disk
    std::error_code ec;
    const uintmax_t file_bytes = std::filesystem::file_size(file, ec);
    if (!ec && *h.native_pixel_bytes != 0xFFFFFFFFu && *h.native_pixel_bytes > file_bytes && h.read_error.empty()) {
      h.read_error = "(7FE0,0010) PixelData declares " + std::to_string(*h.native_pixel_bytes) +
                     " bytes, past the end of the " + std::to_string(file_bytes) + "-byte file";
    }
  }
  if (!h.has_pixel_data && !data.tagExists(DCM_Rows)) {
    // DCMTK stopping early is why there is no image, not a DICOMDIR-like object.
    out.kind = status.bad() ? FileKind::kUnreadable : FileKind::kNonImage;
    out.reason = status.bad() ? std::string("truncated or corrupt before its image (DCMTK: ") + status.text() + ")"
                              : "no pixel data";
    return out;
  }
  out.kind = FileKind::kImage;

  h.sop_class_uid = GetString(data, DCM_SOPClassUID);
  if (h.sop_class_uid.empty()) h.sop_class_uid = media_class;
  h.series_instance_uid = GetString(data, DCM_SeriesInstanceUID);
  h.study_instance_uid = GetString(data, DCM_StudyInstanceUID);
  h.sop_instance_uid = GetString(data, DCM_SOPInstanceUID);
  h.frame_of_reference_uid = GetString(data, DCM_FrameOfReferenceUID);
  h.modality = GetString(data, DCM_Modality);
  if (h.modality.empty() && h.sop_class_uid == UID_CTImageStorage) h.modality = "CT";
  h.description = GetString(data, DCM_SeriesDescription);
  h.series_number = GetInt(data, DCM_SeriesNumber).value_or(0);
  h.instance_number = GetInt(data, DCM_InstanceNumber);

  // The meta header names the syntax even when DCMTK does not know it
  // (e.g. newer JPEG 2000 variants); otherwise take what DCMTK detected.
  const DcmXfer xfer(data.getOriginalXfer());
  h.transfer_syntax_uid = GetString(meta, DCM_TransferSyntaxUID);
  if (h.transfer_syntax_uid.empty()) h.transfer_syntax_uid = xfer.getXferID();
  const DcmXfer named(h.transfer_syntax_uid.c_str());
  h.transfer_syntax_name = named.getXfer() != EXS_Unknown ? named.getXferName() : "unknown";

  h.rows = GetInt(data, DCM_Rows).value_or(0);
  h.columns = GetInt(data, DCM_Columns).value_or(0);
  h.frames = GetInt(data, DCM_NumberOfFrames).value_or(1);
  h.samples_per_pixel = GetInt(data, DCM_SamplesPerPixel).value_or(1);
  h.bits_allocated = GetInt(data, DCM_BitsAllocated).value_or(0);
  h.bits_stored = GetInt(data, DCM_BitsStored).value_or(h.bits_allocated);
  h.high_bit = GetInt(data, DCM_HighBit).value_or(h.bits_stored - 1);
  h.pixel_representation = GetInt(data, DCM_PixelRepresentation).value_or(0);
  h.photometric = GetString(data, DCM_PhotometricInterpretation);

  if (auto v = GetDoubles(data, DCM_PixelSpacing, 2))
    h.pixel_spacing_mm = std::array<double, 2>{(*v)[0], (*v)[1]};
  if (auto v = GetDoubles(data, DCM_ImagePositionPatient, 3))
    h.position_mm = Eigen::Vector3d((*v)[0], (*v)[1], (*v)[2]);
  if (auto v = GetDoubles(data, DCM_ImageOrientationPatient, 6)) {
    h.orientation = std::array<double, 6>{(*v)[0], (*v)[1], (*v)[2], (*v)[3], (*v)[4], (*v)[5]};
  }
  if (auto v = GetDoubles(data, DCM_RescaleSlope, 1)) h.rescale_slope = (*v)[0];
  if (auto v = GetDoubles(data, DCM_RescaleIntercept, 1)) h.rescale_intercept = (*v)[0];
  if (auto v = GetDoubles(data, DCM_GantryDetectorTilt, 1)) h.gantry_tilt_deg = (*v)[0];
  return out;
}

}  // namespace fracrecon::io::internal
