// Series pushed by a PACS (DICOM C-STORE, server/dicom/dicom_receiver.h), kept
// under DATA_DIR/received/<StudyInstanceUID>/<SeriesInstanceUID>/<SOPInstanceUID>.dcm.
// An instance is durable (file and directory fsynced) before the receiver
// answers the C-STORE with success. C-STORE never says that a series is
// complete, so a series counts as received once no instance arrived for the
// quiet period. Protocol-free: the DCMTK adapter writes a temporary file and
// hands it over with Adopt.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "server/core/api_error.h"

namespace fracrecon::server {

struct ReceivedSeries {
  std::string study_instance_uid = {};
  std::string series_instance_uid = {};
  int files = 0;
  int64_t bytes = 0;
  int64_t last_received_ms = 0;  // unix epoch milliseconds of the newest instance
  bool complete = false;         // the quiet period has passed since then
};

// A DICOM UID: 1..64 characters of [0-9.], starting and ending with a digit.
bool IsDicomUid(std::string_view uid);

class ReceivedSeriesStore {
 public:
  ReceivedSeriesStore(std::filesystem::path root, std::chrono::milliseconds quiet_period);

  // Where adapters write an instance before Adopt (same file system as the store).
  const std::filesystem::path& incoming_directory() const { return incoming_; }
  // Moves `temp_file` (a complete DICOM file) to its place, durably; a resent
  // instance replaces the earlier copy. kInvalidArgument for a malformed UID.
  ApiStatus Adopt(const std::filesystem::path& temp_file, const std::string& study_uid,
                  const std::string& series_uid, const std::string& sop_instance_uid);

  // Every series, by study then series UID; `now_ms` decides completeness.
  ApiResult<std::vector<ReceivedSeries>> List(int64_t now_ms) const;
  // One series and its files (sorted); kNotFound when nothing was received.
  ApiResult<ReceivedSeries> Find(const std::string& series_uid, int64_t now_ms,
                                 std::vector<std::filesystem::path>* files = nullptr) const;

  std::chrono::milliseconds quiet_period() const { return quiet_period_; }

 private:
  std::filesystem::path root_, incoming_;
  std::chrono::milliseconds quiet_period_;
  mutable std::mutex mutex_;  // Adopt vs. listing of the same directory
};

}  // namespace fracrecon::server
