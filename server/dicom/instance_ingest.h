// One DICOM Part-10 instance that arrived over HTTP (DICOMweb STOW-RS) or
// DICOM C-STORE into the ReceivedSeriesStore, so a job can be created from it
// whichever way it came. The bytes are kept verbatim (the file the client
// sent, meta header included); DCMTK reads its header to find the UIDs and
// check the SOP class. No DCMTK types in this header.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <spdlog/logger.h>

#include "server/core/received_series_store.h"

namespace fracrecon::server {

// PS3.18 Annex I.2.2 failure reasons (0008,1197) used here.
inline constexpr uint16_t kStowProcessingFailure = 0x0110;
inline constexpr uint16_t kStowSopClassNotSupported = 0x0122;
inline constexpr uint16_t kStowOutOfResources = 0xA700;
inline constexpr uint16_t kStowDataSetDoesNotMatch = 0xA900;
inline constexpr uint16_t kStowCannotUnderstand = 0xC000;
// Implementation-specific (Cxxx, "cannot understand" range, as I.2.2 allows):
// the instance's StudyInstanceUID is not the one in the request's target URI.
inline constexpr uint16_t kStowStudyMismatch = 0xC409;

struct IngestedInstance {
  // What could be read (empty when the bytes are not DICOM at all).
  std::string sop_class_uid = {};
  std::string sop_instance_uid = {};
  std::string study_instance_uid = {};
  std::string series_instance_uid = {};
  uint16_t failure_reason = 0;  // 0 = stored durably; else a PS3.18 I.2.2 code above
  std::string problem = {};     // with failure_reason: what is wrong, for a person (no patient data)
  bool stored() const { return failure_reason == 0; }
};

// CT image storage SOP classes: what the pipeline reconstructs from, and what
// both ingests (C-STORE presentation contexts, STOW-RS) accept.
const std::vector<std::string>& AcceptedStorageSopClasses();
bool IsAcceptedStorageSopClass(std::string_view sop_class_uid);

// The "dicom" logger both ingests write to, and a random hex name for an
// incoming file before it is adopted into the store.
std::shared_ptr<spdlog::logger> DicomLog();
std::string RandomHex(int digits);

// Checks that `part10` is a DICOM file (128-byte preamble, "DICM", meta
// header) of an accepted SOP class whose UIDs are well formed (and, when
// `expected_study_uid` is not empty, of that study), then stores it durably
// (ReceivedSeriesStore::Adopt). Never throws; every refusal is a failure reason.
IngestedInstance IngestDicomInstance(ReceivedSeriesStore& store, std::string_view part10,
                                     std::string_view expected_study_uid = {});

// The same checks on a Part-10 file already written into
// store.incoming_directory() (C-STORE receives straight to such a file): its
// structure first (engine/io's guard: nesting depth, lengths past the end), so
// DCMTK's recursive parser never sees a hostile data set, then the header. The
// file is adopted into the store or removed.
IngestedInstance IngestDicomFile(ReceivedSeriesStore& store, const std::filesystem::path& incoming,
                                 std::string_view expected_study_uid = {});

}  // namespace fracrecon::server
