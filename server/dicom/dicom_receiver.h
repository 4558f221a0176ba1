// The DICOM C-STORE SCP (DCMTK): a PACS pushes series to a configured AE title
// and port; only calling AE titles on the allow-list are accepted. Each
// instance is received to a file, checked (IngestDicomFile: structure, SOP
// class, UIDs) and stored through ReceivedSeriesStore (durable before the
// success status goes back). C-ECHO is answered too. No DCMTK types in this header.
//
// One association at a time (further ones wait in the listen backlog): a PACS
// sends a series in one association, and ingest is disk-bound.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "server/core/api_error.h"
#include "server/core/audit_log.h"
#include "server/core/received_series_store.h"

namespace fracrecon::server {

struct DicomReceiverOptions {
  std::string ae_title = "FRACRECON";  // called AE title we answer to (1..16 characters)
  int port = 11112;                    // 1..65535
  // Calling AE titles accepted; an empty list accepts nobody.
  std::vector<std::string> allowed_calling_ae_titles = {};
  int max_pdu_bytes = 65536;
  int timeout_s = 30;  // ACSE and DIMSE timeouts
  // Where each association's instances are recorded (principal "dicom:<calling AE>"); may be null.
  AuditLog* audit = nullptr;
};

// DCMTK logs through its own logger, to stderr, as text: INFO and WARN lines
// for every association, every C-STORE and every header read up to the pixel
// data, none of which says more than the "dicom" spdlog logger does. From here
// on DCMTK logs errors only, or nothing when `json_logs` (a text line would
// break a log shipper's JSON parsing). Process-wide; main calls it once.
void ConfigureDcmtkLogging(bool json_logs);

class DicomReceiver {
 public:
  static ApiResult<std::unique_ptr<DicomReceiver>> Start(ReceivedSeriesStore& store,
                                                         const DicomReceiverOptions& options);
  ~DicomReceiver();
  DicomReceiver(const DicomReceiver&) = delete;
  DicomReceiver& operator=(const DicomReceiver&) = delete;
  // Finishes the current association, then stops listening (within about a second).
  void Stop();

  struct Impl;

 private:
  DicomReceiver() = default;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fracrecon::server
