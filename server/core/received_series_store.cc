#include "server/core/received_series_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace fracrecon::server {
namespace {

namespace fs = std::filesystem;

ApiStatus SyncPath(const fs::path& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0)
    return MakeApiError(ApiCode::kInternal,
                        "received store: cannot open for sync: " + std::string(std::strerror(errno)));
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0)
    return MakeApiError(ApiCode::kInternal,
                        "received store: fsync failed: " + std::string(std::strerror(errno)));
  return {};
}

int64_t MtimeMs(const fs::path& file) {
  std::error_code ec;
  const auto time = fs::last_write_time(file, ec);
  if (ec) return 0;
  const auto since_epoch = std::chrono::file_clock::to_sys(time).time_since_epoch();
  return std::chrono::duration_cast<std::chrono::milliseconds>(since_epoch).count();
}

}  // namespace

bool IsDicomUid(std::string_view uid) {
  if (uid.empty() || uid.size() > 64 || uid.front() == '.' || uid.back() == '.') return false;
  return std::all_of(uid.begin(), uid.end(), [](char c) { return (c >= '0' && c <= '9') || c == '.'; });
}

ReceivedSeriesStore::ReceivedSeriesStore(fs::path root, std::chrono::milliseconds quiet_period)
    : root_(std::move(root)), incoming_(root_ / ".incoming"), quiet_period_(quiet_period) {
  std::error_code ec;
  fs::create_directories(incoming_, ec);
  // Left-overs of an interrupted receive were never acknowledged: drop them.
  for (const auto& entry : fs::directory_iterator(incoming_, ec)) fs::remove(entry.path(), ec);
}

ApiStatus ReceivedSeriesStore::Adopt(const fs::path& temp_file, const std::string& study_uid,
                                     const std::string& series_uid, const std::string& sop_instance_uid) {
  for (const auto& [what, uid] :
       {std::pair{"StudyInstanceUID", &study_uid}, std::pair{"SeriesInstanceUID", &series_uid},
        std::pair{"SOPInstanceUID", &sop_instance_uid}}) {
    if (!IsDicomUid(*uid))
      return MakeApiError(ApiCode::kInvalidArgument, std::string(what) + " is not a DICOM UID");
  }
  FRACRECON_API_RETURN_IF_ERROR(SyncPath(temp_file, O_RDONLY));
  std::lock_guard lock(mutex_);
  const fs::path dir = root_ / study_uid / series_uid;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    return MakeApiError(ApiCode::kInternal,
                        "received store: cannot create a series directory: " + ec.message());
  fs::rename(temp_file, dir / (sop_instance_uid + ".dcm"), ec);
  if (ec)
    return MakeApiError(ApiCode::kInternal,
                        "received store: cannot move an instance in place: " + ec.message());
  FRACRECON_API_RETURN_IF_ERROR(SyncPath(dir, O_RDONLY | O_DIRECTORY));
  FRACRECON_API_RETURN_IF_ERROR(SyncPath(dir.parent_path(), O_RDONLY | O_DIRECTORY));
  return SyncPath(root_, O_RDONLY | O_DIRECTORY);
}

ApiResult<std::vector<ReceivedSeries>> ReceivedSeriesStore::List(int64_t now_ms) const {
  std::lock_guard lock(mutex_);
  std::vector<ReceivedSeries> out;
  std::error_code ec;
  for (const auto& study : fs::directory_iterator(root_, ec)) {
    const std::string study_uid = study.path().filename().string();
    if (!study.is_directory() || !IsDicomUid(study_uid)) continue;
    for (const auto& series : fs::directory_iterator(study.path(), ec)) {
      const std::string series_uid = series.path().filename().string();
      if (!series.is_directory() || !IsDicomUid(series_uid)) continue;
      ReceivedSeries s{.study_instance_uid = study_uid, .series_instance_uid = series_uid};
      for (const auto& file : fs::directory_iterator(series.path(), ec)) {
        if (!file.is_regular_file() || file.path().extension() != ".dcm") continue;
        s.files += 1;
        s.bytes += static_cast<int64_t>(file.file_size(ec));
        s.last_received_ms = std::max(s.last_received_ms, MtimeMs(file.path()));
      }
      if (s.files == 0) continue;
      s.complete = now_ms - s.last_received_ms >= quiet_period_.count();
      out.push_back(std::move(s));
    }
  }
  std::sort(out.begin(), out.end(), [](const ReceivedSeries& a, const ReceivedSeries& b) {
    return std::tie(a.study_instance_uid, a.series_instance_uid) <
           std::tie(b.study_instance_uid, b.series_instance_uid);
  });
  return out;
}

ApiResult<ReceivedSeries> ReceivedSeriesStore::Find(const std::string& series_uid, int64_t now_ms,
                                                    std::vector<fs::path>* files) const {
  if (!IsDicomUid(series_uid)) {
    return MakeApiError(ApiCode::kInvalidArgument,
                        "series '" + series_uid.substr(0, 80) + "' is not a DICOM UID");
  }
  FRACRECON_API_ASSIGN_OR_RETURN(std::vector<ReceivedSeries> all, List(now_ms));
  for (const ReceivedSeries& s : all) {
    if (s.series_instance_uid != series_uid) continue;
    if (files != nullptr) {
      files->clear();
      std::error_code ec;
      std::lock_guard lock(mutex_);
      for (const auto& file :
           fs::directory_iterator(root_ / s.study_instance_uid / s.series_instance_uid, ec)) {
        if (file.is_regular_file() && file.path().extension() == ".dcm") files->push_back(file.path());
      }
      std::sort(files->begin(), files->end());
    }
    return s;
  }
  return MakeApiError(ApiCode::kNotFound, "no received series " + series_uid);
}

}  // namespace fracrecon::server
