// The job as the service core sees it: plain data, persisted by a JobStore as
// one record. A job is a state machine over the pipeline's stages (stages.h);
// each stage's state is part of the record so that a restarted server resumes
// an interrupted job from its last finished stage.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "server/core/api_error.h"

namespace fracrecon::server {

enum class JobState { kCreated, kQueued, kRunning, kSucceeded, kFailed, kCancelled };
enum class StageState { kPending, kRunning, kDone, kFailed, kCancelled };
enum class SeriesRole { kFractured, kIntact };

std::string_view JobStateName(JobState state);    // "created", "queued", ...
std::string_view StageStateName(StageState state);
std::string_view SeriesRoleName(SeriesRole role);  // "fractured" | "intact"
std::optional<JobState> JobStateFromName(std::string_view name);
std::optional<SeriesRole> SeriesRoleFromName(std::string_view name);
bool IsTerminal(JobState state);

// Segment stage parameters (engine/segment/segment.h); nullopt keeps the
// engine default.
struct SegmentParameters {
  std::optional<double> smoothing_sigma_mm;
  std::optional<double> sensitivity;  // (0, 1]
  std::optional<double> min_seed_mm3;
  std::optional<double> min_fragment_mm3;
  std::optional<double> max_region_mm3;
  std::optional<double> merge_density_fraction;
  std::optional<double> merge_contact_ratio;
  std::optional<int> boundary_passes;
};

struct JobParameters {
  SegmentParameters segment = {};
};
// Range checks on the parameters; kInvalidArgument naming the field.
ApiStatus ValidateParameters(const JobParameters& parameters);

struct JobFailure {
  std::string code = {};   // canonical name, e.g. "UNIMPLEMENTED"
  std::string stage = {};
  std::string message = {};
  bool empty() const { return code.empty(); }
};

struct StageRecord {
  std::string name = {};
  StageState state = StageState::kPending;
  double progress = 0.0;
  std::string message = {};
  int64_t start_ms = 0;  // unix epoch milliseconds; 0 = not started
  int64_t end_ms = 0;
  JobFailure error = {};
};

struct SeriesRecord {
  SeriesRole role = SeriesRole::kFractured;
  bool committed = false;
  int files = 0;
  int64_t bytes = 0;
  std::string series_instance_uid = {};
  std::array<int, 3> dimensions{0, 0, 0};
  std::array<double, 3> spacing_mm{0, 0, 0};
  std::vector<std::string> warnings = {};
};

struct JobRecord {
  std::string id = {};
  std::string owner = {};       // the principal that created it (caller.h); "" in records before ownership
  std::string request_id = {};  // unique per owner
  std::string display_name = {};
  JobState state = JobState::kCreated;
  JobParameters parameters = {};
  std::vector<StageRecord> stages = {};
  std::vector<SeriesRecord> series = {};  // at most one per role
  int64_t create_ms = 0;
  int64_t update_ms = 0;
  JobFailure error = {};
  bool cancel_requested = false;

  const SeriesRecord* FindSeries(SeriesRole role) const;
  SeriesRecord& SeriesFor(SeriesRole role);  // adds an empty one if absent
  // The running stage, else the first not done; "" when all are done.
  std::string CurrentStage() const;
  double Progress() const;  // mean of stage progress
};

// The record as JSON (the store's column format); FromJson refuses a record
// that does not parse (kDataLoss: a corrupted row).
std::string JobToJson(const JobRecord& job);
ApiResult<JobRecord> JobFromJson(std::string_view json);

int64_t NowMs();

}  // namespace fracrecon::server
