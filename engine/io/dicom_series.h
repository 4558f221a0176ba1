// DICOM series ingest: a directory tree of DICOM files -> one CT Volume (int16 HU)
// with exact voxel <-> LPS geometry. DCMTK does the parsing and most decoding;
// JPEG 2000 frames are decoded with OpenJPEG (docs/decisions/0002-jpeg2000-openjpeg.md).
//
// Two entry points:
//   ScanDicomDirectory: what a directory holds (for `fracrecon inspect` and for
//     choosing a series); reads headers only, never pixel data.
//   ReadDicomSeries: loads one series as a Volume, or returns an Error that names
//     the file and the problem.
//
// Thread-safe: no global mutable state apart from the one-time registration of
// DCMTK's decoders (std::call_once).
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/core/result.h"
#include "engine/core/volume.h"

namespace fracrecon::io {

// One series as found in a directory, from its headers.
struct SeriesSummary {
  std::string series_instance_uid;   // empty when blanked by de-identification
  std::string study_instance_uid;    // empty when blanked
  std::string modality;              // (0008,0060), e.g. "CT", "MR", "CR"
  std::string description;           // SeriesDescription (0008,103E)
  int series_number = 0;             // (0020,0011), 0 when absent
  std::string transfer_syntax_uid;   // of the first file; "" when unknown
  std::string transfer_syntax_name;  // human name, e.g. "JPEG 2000 (Lossless Only)"
  int slices = 0;                    // number of image files in the series
  // Columns, Rows, slices (i.e. Volume size x, y, z); 0 where unknown.
  std::array<int, 3> dimensions{0, 0, 0};
  // Column spacing (x), row spacing (y), slice spacing from positions (z).
  // Zero where unknown (z stays 0 for a single slice).
  Eigen::Vector3d spacing_mm = Eigen::Vector3d::Zero();
  // ImageOrientationPatient of the first slice: row cosine then column cosine.
  std::array<double, 6> orientation{0, 0, 0, 0, 0, 0};
  // Why this series would not load as a volume (wrong modality, one slice,
  // gaps, tilt, truncated file, ...); empty when it looks loadable. These are
  // header checks: pixel data that fails to decode is found only by ReadDicomSeries.
  std::vector<std::string> problems;
  std::vector<std::string> files;  // the series' files, sorted along the normal when possible
};

struct DirectoryScan {
  std::vector<SeriesSummary> series;  // ordered by modality, description, series number, UID
  int files_seen = 0;                 // regular files under the directory
  int dicom_files = 0;                // files DCMTK parsed that hold an image
  int skipped_non_dicom = 0;          // not DICOM, or DICOM that DCMTK cannot parse
  int skipped_non_image = 0;          // DICOM without pixel data (DICOMDIR, SR, ...)
  std::vector<std::string> warnings;  // e.g. "skipped 3 non-DICOM file(s): a, b, c"
};

// Scans `dir` recursively. Errors: the directory does not exist (kNotFound),
// is a file (kInvalidArgument) or cannot be listed (kIo). An empty directory
// or one without DICOM is a valid scan with no series (ReadDicomSeries turns
// that into an error).
Result<DirectoryScan> ScanDicomDirectory(const std::filesystem::path& dir);

struct SeriesReadOptions {
  // The series to load; empty = the only CT series in the directory. A series
  // whose SeriesInstanceUID is blank can only be loaded this way.
  std::string series_instance_uid = {};
  // Memory guard, checked from the headers before any voxel is allocated:
  // Columns * Rows * slices must not exceed this (default 512 Mi voxels = 1 GiB).
  int64_t max_voxels = 1024LL * 1024 * 1024 / 2;
  // Relative tolerance on slice spacing: every gap between consecutive slice
  // positions must be within this fraction of the (lower) median gap, else
  // "missing slices" (larger) or "irregular slice spacing" (smaller).
  // Range (0, 0.5).
  double spacing_tolerance = 0.05;
  // Tolerance on direction cosines between slices, and on the in-plane drift
  // of slice positions per mm along the normal (plus 0.005 mm for DS
  // rounding) before the stack counts as tilted. Unitless, range (0, 0.1).
  double orientation_tolerance = 1e-3;
  // Every file must be a DICOM image: a file that is not DICOM, cannot be
  // parsed or holds no image fails the read (kFormat, naming it and why)
  // instead of being skipped with a warning. For uploaded series, where each
  // file was sent as a slice.
  bool reject_other_files = false;
};

struct LoadedSeries {
  Volume volume;                      // int16 HU; geometry per engine/core/image_geometry.h
  SeriesSummary summary;              // of the loaded series
  std::vector<std::string> warnings;  // blank UIDs, HU clamped, skipped files, ...
};

// Loads one series from `dir` (recursively). The volume's k axis runs along
// the slice normal (row cosine x column cosine), in increasing position;
// origin = ImagePositionPatient of the first slice in that order; spacing z is
// the slice gap from positions (not SliceThickness).
// Errors (message names the directory or file and the problem):
//   kNotFound       no such directory; empty directory; no DICOM images;
//                   requested UID absent (the message lists what is there)
//   kInvalidArgument several CT series and no choice (the message lists each
//                   with UID, description and slice count); `dir` is a file;
//                   options out of range
//   kUnsupported    not CT, or no CT series (modality named); a transfer syntax
//                   nobody decodes; a multi-frame or colour image
//   kInconsistent   one slice only; missing or duplicate slices; orientation,
//                   size or pixel spacing differing between slices; gantry tilt
//   kFormat         missing required tags; truncated or undecodable pixel data;
//                   Rows x Columns larger than the native pixel data; with
//                   reject_other_files, a file that is not a DICOM image
//   kResourceExhausted  more voxels than options.max_voxels
Result<LoadedSeries> ReadDicomSeries(const std::filesystem::path& dir, const SeriesReadOptions& options = {});

}  // namespace fracrecon::io
