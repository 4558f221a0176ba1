// A guard run on every file before DCMTK parses it: by engine/io's slice
// reader, and by the service's DICOM receivers (STOW-RS, C-STORE) on each
// received instance.
// DCMTK's parser recurses once per nested sequence and item, with no limit, so
// a few hundred kilobytes of nested undefined-length sequences overflow the
// stack of any thread that reads them (found by the service's hostile-input
// test); a deflated data set is inflated without a limit. This check bounds
// both without trusting any length in the file:
//   - every nesting level needs an item tag (FFFE,E000) in the data set bytes,
//     so a file with at most kMaxSequenceDepth of them is safe as it is;
//   - otherwise the data set is walked (iteratively, values skipped, never
//     loaded) and its deepest sequence nesting measured; a structure the walk
//     cannot follow is refused rather than handed to DCMTK;
//   - a deflated data set (which DCMTK inflates into memory, allocating every
//     value at its declared length) is inflated, up to kMaxInflatedBytes, and
//     walked whole, refusing any length past the end of its data (found by
//     fuzz_dicom_series: a 1 KiB file made DCMTK allocate and clear 4 GiB).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

namespace fracrecon::io {

// Deeper than any real image object (CT uses 1-3 levels; structured reports a
// dozen); far below what overflows a 1 MiB thread stack in DCMTK.
inline constexpr int kMaxSequenceDepth = 64;
// A CT slice is at most a few MiB; the inflated data set is held while walked.
inline constexpr int64_t kMaxInflatedBytes = int64_t{64} << 20;

struct StructureCheck {
  bool ok = true;
  std::string reason;  // when !ok: what is wrong, e.g. "sequences nested 10000 deep (at most 64)"
};

// Reads `file` (a Part 10 file or a bare data set) and decides whether DCMTK
// may parse it. I/O errors answer ok (DCMTK will report them itself).
StructureCheck CheckDicomStructure(const std::filesystem::path& file);

}  // namespace fracrecon::io
