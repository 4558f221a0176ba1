// Internal to engine/io: what the ingest knows about one DICOM file from its
// header, and the geometry of a stack of such slices. Plain data; the DCMTK
// adapter that fills SliceHeader lives in dicom_slice.cc.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "engine/core/image_geometry.h"
#include "engine/core/result.h"

namespace fracrecon::io::internal {

struct SliceHeader {
  std::filesystem::path file;
  std::string series_instance_uid;
  std::string study_instance_uid;
  std::string sop_instance_uid;
  std::string frame_of_reference_uid;
  std::string sop_class_uid;  // SOPClassUID, else MediaStorageSOPClassUID
  std::string modality;
  std::string description;
  int series_number = 0;
  std::optional<int> instance_number;
  std::string transfer_syntax_uid;
  std::string transfer_syntax_name;
  int rows = 0;
  int columns = 0;
  int frames = 1;
  int samples_per_pixel = 1;
  int bits_allocated = 0;
  int bits_stored = 0;
  int high_bit = -1;  // -1: absent, taken as bits_stored - 1
  int pixel_representation = 0;
  std::string photometric;
  // (0028,0030) PixelSpacing: row spacing (between rows), column spacing.
  std::optional<std::array<double, 2>> pixel_spacing_mm;
  std::optional<Eigen::Vector3d> position_mm;        // (0020,0032)
  std::optional<std::array<double, 6>> orientation;  // (0020,0037)
  double rescale_slope = 1.0;
  double rescale_intercept = 0.0;
  std::optional<double> gantry_tilt_deg;  // (0018,1120)
  bool has_pixel_data = false;
  // The declared length of native (not encapsulated) PixelData, from the
  // header; nullopt when encapsulated or absent.
  std::optional<uint32_t> native_pixel_bytes;
  // Set when DCMTK stopped before the end of the file (e.g. truncated pixel
  // data); the header fields above are what could be read.
  std::string read_error;
};

enum class FileKind {
  kImage,       // DICOM with pixel data (or at least an image pixel module)
  kNonImage,    // DICOM without an image: DICOMDIR, structured report, ...
  kNotDicom,    // not a DICOM file at all
  kUnreadable,  // looks like DICOM, but DCMTK could not parse its header
};

struct ClassifiedFile {
  FileKind kind = FileKind::kNotDicom;
  SliceHeader header;  // filled for kImage
  std::string reason;  // for kNonImage / kUnreadable
};

// Reads the header of one file (pixel data is left on disk).
ClassifiedFile ReadSliceHeader(const std::filesystem::path& file);

struct StackOptions {
  double spacing_tolerance = 0.05;
  double orientation_tolerance = 1e-3;
};

struct StackGeometry {
  ImageGeometry geometry;
  std::vector<size_t> order;  // indices into the slices, along the normal
  std::vector<std::string> warnings;
};

// Checks that the slices form one regular, untilted stack and returns its
// geometry. Errors name the file(s) and the problem.
Result<StackGeometry> AnalyzeStack(const std::vector<SliceHeader>& slices, const StackOptions& options);

// The median gap between slice positions along the slice normal, or 0 when it
// cannot be computed (fewer than two slices, no orientation).
double MedianSliceGap(const std::vector<SliceHeader>& slices);

}  // namespace fracrecon::io::internal
