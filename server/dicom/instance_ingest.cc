#include "server/dicom/instance_ingest.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcmetinf.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <spdlog/spdlog.h>

#include "engine/io/dicom_structure.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;

IngestedInstance Failed(IngestedInstance instance, uint16_t reason, std::string problem) {
  instance.failure_reason = reason;
  instance.problem = std::move(problem);
  return instance;
}

std::string Get(DcmItem& item, const DcmTagKey& tag) {
  OFString value;
  item.findAndGetOFString(tag, value);
  return value.c_str();
}

}  // namespace

std::shared_ptr<spdlog::logger> DicomLog() {
  static const std::shared_ptr<spdlog::logger> logger = [] {
    auto existing = spdlog::get("dicom");
    return existing ? existing : spdlog::default_logger()->clone("dicom");
  }();
  return logger;
}

std::string RandomHex(int digits) {
  std::random_device device;
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (int i = 0; i < digits; ++i) out.push_back(kHex[device() & 0xF]);
  return out;
}

const std::vector<std::string>& AcceptedStorageSopClasses() {
  static const std::vector<std::string> kClasses = {UID_CTImageStorage, UID_EnhancedCTImageStorage,
                                                    UID_LegacyConvertedEnhancedCTImageStorage};
  return kClasses;
}

bool IsAcceptedStorageSopClass(std::string_view sop_class_uid) {
  const auto& classes = AcceptedStorageSopClasses();
  return std::find(classes.begin(), classes.end(), sop_class_uid) != classes.end();
}

IngestedInstance IngestDicomInstance(ReceivedSeriesStore& store, std::string_view part10,
                                     std::string_view expected_study_uid) {
  IngestedInstance out;
  // PS3.10 7.1: a 128-byte preamble, then "DICM", then the group 0002 meta header.
  if (part10.size() < 132 || part10.substr(128, 4) != "DICM") {
    return Failed(out, kStowCannotUnderstand, "not a DICOM Part-10 file (no DICM prefix at byte 128)");
  }
  const fs::path temp = store.incoming_directory() / (RandomHex(16) + ".stow");
  {
    std::ofstream file(temp, std::ios::binary | std::ios::trunc);
    file.write(part10.data(), static_cast<std::streamsize>(part10.size()));
    file.close();
    if (!file) {
      std::error_code ec;
      fs::remove(temp, ec);
      return Failed(out, kStowOutOfResources, "cannot write the instance to the receive directory");
    }
  }
  return IngestDicomFile(store, temp, expected_study_uid);
}

IngestedInstance IngestDicomFile(ReceivedSeriesStore& store, const fs::path& temp,
                                 std::string_view expected_study_uid) {
  IngestedInstance out;
  auto discard = [&temp] {
    std::error_code ec;
    fs::remove(temp, ec);
  };
  // DCMTK recurses once per nested sequence without a limit, and allocates a
  // long value at its declared length: the guard first, on the file itself.
  if (const io::StructureCheck structure = io::CheckDicomStructure(temp); !structure.ok) {
    discard();
    DicomLog()->warn("instance refused: {}", structure.reason);
    return Failed(out, kStowCannotUnderstand, "DICOM structure refused: " + structure.reason);
  }
  // The header only: the pixel data stays on disk (large elements are not
  // loaded), so a hostile declared length costs no memory here.
  DcmFileFormat format;
  const OFCondition loaded =
      format.loadFileUntilTag(temp.c_str(), EXS_Unknown, EGL_noChange, 4096, ERM_fileOnly, DCM_PixelData);
  if (loaded.bad()) {
    discard();
    return Failed(out, kStowCannotUnderstand, std::string("DICOM header unreadable: ") + loaded.text());
  }
  DcmDataset& dataset = *format.getDataset();
  DcmMetaInfo& meta = *format.getMetaInfo();
  out.sop_class_uid = Get(dataset, DCM_SOPClassUID);
  out.sop_instance_uid = Get(dataset, DCM_SOPInstanceUID);
  out.study_instance_uid = Get(dataset, DCM_StudyInstanceUID);
  out.series_instance_uid = Get(dataset, DCM_SeriesInstanceUID);
  const std::string meta_class = Get(meta, DCM_MediaStorageSOPClassUID);
  const std::string meta_instance = Get(meta, DCM_MediaStorageSOPInstanceUID);
  if (out.sop_class_uid.empty()) out.sop_class_uid = meta_class;
  if (out.sop_instance_uid.empty()) out.sop_instance_uid = meta_instance;
  IngestedInstance result = [&]() -> IngestedInstance {
    if (!IsAcceptedStorageSopClass(out.sop_class_uid)) {
      return Failed(out, kStowSopClassNotSupported,
                    "SOP class '" + out.sop_class_uid.substr(0, 64) + "' is not CT image storage");
    }
    if ((!meta_class.empty() && meta_class != out.sop_class_uid) ||
        (!meta_instance.empty() && meta_instance != out.sop_instance_uid)) {
      return Failed(out, kStowDataSetDoesNotMatch, "meta header and data set name different SOP instances");
    }
    for (const auto& [what, uid] : {std::pair{"StudyInstanceUID", &out.study_instance_uid},
                                    std::pair{"SeriesInstanceUID", &out.series_instance_uid},
                                    std::pair{"SOPInstanceUID", &out.sop_instance_uid}}) {
      if (!IsDicomUid(*uid)) return Failed(out, kStowDataSetDoesNotMatch, std::string(what) + " missing or malformed");
    }
    if (!expected_study_uid.empty() && out.study_instance_uid != expected_study_uid) {
      return Failed(out, kStowStudyMismatch, "instance of study " + out.study_instance_uid +
                                                 ", not of the study in the request URI");
    }
    const ApiStatus adopted =
        store.Adopt(temp, out.study_instance_uid, out.series_instance_uid, out.sop_instance_uid);
    if (!adopted.ok()) {
      DicomLog()->error("series {}: {}", out.series_instance_uid, adopted.error().message);
      return Failed(out, kStowOutOfResources, adopted.error().message);
    }
    return out;
  }();
  if (!result.stored()) {
    discard();
    DicomLog()->warn("STOW-RS instance refused (0x{:04X}): {}", result.failure_reason, result.problem);
  }
  return result;
}

}  // namespace fracrecon::server
