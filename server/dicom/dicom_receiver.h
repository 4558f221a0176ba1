// The DICOM C-STORE SCP (DCMTK): a PACS pushes series to a configured AE title
// and port; only calling AE titles on the allow-list are accepted. Each
// instance is stored through ReceivedSeriesStore (durable before the success
// status goes back). C-ECHO is answered too. No DCMTK types in this header.
//
// One association at a time (further ones wait in the listen backlog): a PACS
// sends a series in one association, and ingest is disk-bound.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "server/core/api_error.h"
#include "server/core/received_series_store.h"

namespace fracrecon::server {

struct DicomReceiverOptions {
  std::string ae_title = "FRACRECON";  // called AE title we answer to (1..16 characters)
  int port = 11112;                    // 1..65535
  // Calling AE titles accepted; an empty list accepts nobody.
  std::vector<std::string> allowed_calling_ae_titles = {};
  int max_pdu_bytes = 65536;
  int timeout_s = 30;  // ACSE and DIMSE timeouts
};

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
