#include "server/dicom/dicom_receiver.h"

#include <atomic>
#include <random>
#include <set>
#include <thread>

#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmnet/diutil.h>
#include <dcmtk/dcmnet/scp.h>
#include <dcmtk/oflog/oflog.h>
#include <spdlog/spdlog.h>

#include "server/dicom/instance_ingest.h"

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;

class StoreScp final : public DcmSCP {
 public:
  StoreScp(ReceivedSeriesStore& store, const DicomReceiverOptions& options, std::atomic<bool>& stop)
      : store_(store), options_(options), stop_(stop) {}

 protected:
  OFCondition handleIncomingCommand(T_DIMSE_Message* message,
                                    const DcmPresentationContextInfo& info) override {
    if (message->CommandField != DIMSE_C_STORE_RQ) return DcmSCP::handleIncomingCommand(message, info);
    T_DIMSE_C_StoreRQ& request = message->msg.CStoreRQ;
    // Straight to a file (the data set bytes as sent, after a meta header
    // DCMTK writes): DCMTK's in-memory receive would parse the data set with
    // its recursive parser before any check could run.
    const fs::path temp = store_.incoming_directory() / (RandomHex(16) + ".part");
    const OFCondition received = receiveSTORERequest(request, info.presentationContextID, OFString(temp.c_str()));
    if (received.bad()) {
      std::error_code ec;
      fs::remove(temp, ec);  // the association is broken; nothing was stored
      return received;
    }
    const IngestedInstance instance = IngestDicomFile(store_, temp);
    Count(instance);
    // The PS3.18 I.2.2 failure reasons IngestDicomFile gives are the C-STORE
    // status codes of PS3.4 Annex B.2.3 (0x0122, 0xA700, 0xA900, 0xCxxx).
    return sendSTOREResponse(info.presentationContextID, request, instance.failure_reason);
  }

  // One audit line per association (not per instance: each line is synced
  // to disk, and a series is hundreds of instances): how many instances were
  // stored and refused, and the series stored into. A refused instance may
  // have no readable series, so it is counted, not named.
  void notifyAssociationTermination() override {
    DcmSCP::notifyAssociationTermination();
    if (options_.audit != nullptr && (stored_ > 0 || refused_ > 0)) {
      Caller pacs{.name = std::string("dicom:") + getPeerAETitle().c_str(), .peer = getPeerIP().c_str()};
      std::string detail = std::to_string(stored_) + " stored, " + std::to_string(refused_) + " refused";
      const char* separator = "; series ";
      for (const std::string& series : series_) {
        detail += separator + series;
        separator = ", ";
      }
      options_.audit->Record(pacs, "c-store", "", refused_ == 0 ? ApiCode::kOk : ApiCode::kInvalidArgument, detail);
    }
    stored_ = refused_ = 0;
    series_.clear();
  }

  OFBool checkCalledAETitleAccepted(const OFString& called) override {
    return OFString(options_.ae_title.c_str()) == called;
  }

  OFBool checkCallingAETitleAccepted(const OFString& calling) override {
    for (const std::string& allowed : options_.allowed_calling_ae_titles) {
      if (OFString(allowed.c_str()) == calling) return OFTrue;
    }
    DicomLog()->warn("association from calling AE '{}' refused: not on the allow-list", calling.c_str());
    return OFFalse;
  }

  OFBool stopAfterConnectionTimeout() override { return stop_.load(); }
  OFBool stopAfterCurrentAssociation() override { return stop_.load(); }

 private:
  void Count(const IngestedInstance& instance) {
    if (!instance.stored()) {
      ++refused_;
      return;
    }
    ++stored_;
    series_.insert(instance.series_instance_uid);
  }

  ReceivedSeriesStore& store_;
  const DicomReceiverOptions& options_;
  std::atomic<bool>& stop_;
  // This association's instances.
  int stored_ = 0;
  int refused_ = 0;
  std::set<std::string> series_;
};

ApiStatus ValidateOptions(const DicomReceiverOptions& options) {
  auto valid_ae = [](const std::string& ae) {
    if (ae.empty() || ae.size() > 16) return false;
    for (char c : ae) {
      if (c < 0x20 || c > 0x7e || c == '\\') return false;
    }
    return true;
  };
  if (!valid_ae(options.ae_title)) {
    return MakeApiError(ApiCode::kInvalidArgument, "DICOM AE title: 1..16 printable characters");
  }
  for (const std::string& ae : options.allowed_calling_ae_titles) {
    if (!valid_ae(ae))
      return MakeApiError(ApiCode::kInvalidArgument, "allowed calling AE title '" + ae + "' is malformed");
  }
  if (options.port < 1 || options.port > 65535)
    return MakeApiError(ApiCode::kInvalidArgument, "DICOM port: 1..65535");
  return {};
}

}  // namespace

void ConfigureDcmtkLogging(bool json_logs) {
  OFLog::getLogger("dcmtk").setLogLevel(json_logs ? OFLogger::OFF_LOG_LEVEL : OFLogger::ERROR_LOG_LEVEL);
}

struct DicomReceiver::Impl {
  ReceivedSeriesStore& store;
  DicomReceiverOptions options;
  std::atomic<bool> stop{false};
  std::unique_ptr<StoreScp> scp;
  std::thread thread;
  Impl(ReceivedSeriesStore& s, DicomReceiverOptions o) : store(s), options(std::move(o)) {}
};

ApiResult<std::unique_ptr<DicomReceiver>> DicomReceiver::Start(ReceivedSeriesStore& store,
                                                               const DicomReceiverOptions& options) {
  FRACRECON_API_RETURN_IF_ERROR(ValidateOptions(options));
  std::unique_ptr<DicomReceiver> receiver(new DicomReceiver());
  receiver->impl_ = std::make_unique<Impl>(store, options);
  Impl& impl = *receiver->impl_;
  impl.scp = std::make_unique<StoreScp>(store, impl.options, impl.stop);
  StoreScp& scp = *impl.scp;
  scp.setPort(static_cast<Uint16>(options.port));
  scp.setAETitle(options.ae_title.c_str());
  scp.setMaxReceivePDULength(static_cast<Uint32>(options.max_pdu_bytes));
  scp.setACSETimeout(static_cast<Uint32>(options.timeout_s));
  scp.setDIMSETimeout(static_cast<Uint32>(options.timeout_s));
  scp.setDIMSEBlockingMode(DIMSE_NONBLOCKING);
  // Non-blocking accept with a 1 s timeout, so Stop() is noticed.
  scp.setConnectionBlockingMode(DUL_NOBLOCK);
  scp.setConnectionTimeout(1);
  scp.setHostLookupEnabled(OFFalse);
  OFList<OFString> syntaxes;
  syntaxes.push_back(UID_LittleEndianExplicitTransferSyntax);
  syntaxes.push_back(UID_LittleEndianImplicitTransferSyntax);
  syntaxes.push_back(UID_BigEndianExplicitTransferSyntax);
  // CT only: the pipeline reconstructs from CT; other modalities are refused at
  // association time (abstract syntax not supported), which a PACS reports clearly.
  for (const std::string& sop_class : AcceptedStorageSopClasses()) {
    if (scp.addPresentationContext(sop_class.c_str(), syntaxes).bad()) {
      return MakeApiError(ApiCode::kInternal, "DICOM: cannot configure presentation contexts");
    }
  }
  if (scp.setEnableVerification().bad())
    return MakeApiError(ApiCode::kInternal, "DICOM: cannot enable C-ECHO");
  const OFCondition opened = scp.openListenPort();
  if (opened.bad()) {
    return MakeApiError(ApiCode::kUnavailable, "DICOM: cannot listen on port " +
                                                   std::to_string(options.port) + ": " + opened.text());
  }
  impl.thread = std::thread([&impl] {
    while (!impl.stop) {
      const OFCondition result = impl.scp->acceptAssociations();
      if (impl.stop) break;
      if (result.bad() && result != NET_EC_StopAfterConnectionTimeout &&
          result != NET_EC_StopAfterAssociation) {
        // acceptAssociations() has dropped the network: listen again.
        DicomLog()->error("DICOM receiver: {}; listening again", result.text());
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        const OFCondition reopened = impl.scp->openListenPort();
        if (reopened.bad()) DicomLog()->error("DICOM receiver: {}", reopened.text());
      }
    }
  });
  DicomLog()->info("DICOM C-STORE SCP listening: AE {} port {}", options.ae_title, options.port);
  return receiver;
}

DicomReceiver::~DicomReceiver() { Stop(); }

void DicomReceiver::Stop() {
  if (!impl_ || impl_->stop.exchange(true)) return;
  if (impl_->thread.joinable()) impl_->thread.join();
}

}  // namespace fracrecon::server
