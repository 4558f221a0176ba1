#include "server/dicom/dicom_receiver.h"

#include <atomic>
#include <random>
#include <thread>

#include <dcmtk/dcmdata/dcdatset.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmnet/diutil.h>
#include <dcmtk/dcmnet/scp.h>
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
    DcmDataset* dataset = nullptr;
    const OFCondition received = receiveSTORERequest(request, info.presentationContextID, dataset);
    Uint16 status = STATUS_STORE_Error_CannotUnderstand;
    if (received.good() && dataset != nullptr) status = Store(*dataset);
    delete dataset;
    if (received.bad()) return received;  // the association is broken; nothing was stored
    return sendSTOREResponse(info.presentationContextID, request, status);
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
  // Writes the instance to a temporary file and hands it to the store; the
  // DIMSE status says whether it is kept. Logs UIDs only, never patient data.
  Uint16 Store(DcmDataset& dataset) {
    OFString study, series, sop;
    dataset.findAndGetOFString(DCM_StudyInstanceUID, study);
    dataset.findAndGetOFString(DCM_SeriesInstanceUID, series);
    dataset.findAndGetOFString(DCM_SOPInstanceUID, sop);
    if (!IsDicomUid(study.c_str()) || !IsDicomUid(series.c_str()) || !IsDicomUid(sop.c_str())) {
      DicomLog()->warn("instance refused: missing or malformed Study/Series/SOP Instance UID");
      return STATUS_STORE_Error_DataSetDoesNotMatchSOPClass;
    }
    const fs::path temp = store_.incoming_directory() / (RandomHex(16) + ".part");
    DcmFileFormat file(&dataset);  // a deep copy; the meta header is made on save
    const OFCondition saved = file.saveFile(temp.c_str(), EXS_LittleEndianExplicit);
    if (saved.bad()) {
      std::error_code ec;
      fs::remove(temp, ec);
      DicomLog()->error("series {}: cannot write an instance: {}", series.c_str(), saved.text());
      return STATUS_STORE_Refused_OutOfResources;
    }
    const ApiStatus adopted = store_.Adopt(temp, study.c_str(), series.c_str(), sop.c_str());
    if (!adopted.ok()) {
      std::error_code ec;
      fs::remove(temp, ec);
      DicomLog()->error("series {}: {}", series.c_str(), adopted.error().message);
      return STATUS_STORE_Refused_OutOfResources;
    }
    return STATUS_Success;
  }

  ReceivedSeriesStore& store_;
  const DicomReceiverOptions& options_;
  std::atomic<bool>& stop_;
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
