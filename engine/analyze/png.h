// PNG encoding of an RgbImage (8-bit truecolour, no interlace, filter 0) and
// base64 data: URIs, for images embedded in report.html. Written over zlib's
// deflate and crc32: the format needs only four chunks, and this keeps VTK's
// image writers (and their pipeline types) out of the analysis module.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "engine/analyze/raster.h"
#include "engine/core/result.h"

namespace fracrecon::analyze {

// The PNG file bytes (signature, IHDR, IDAT, IEND). kInvalidArgument for an
// empty or inconsistent image, kResourceExhausted if deflate fails.
Result<std::vector<uint8_t>> EncodePng(const RgbImage& image);
// RFC 4648 base64 with padding.
std::string Base64(std::span<const uint8_t> bytes);
// "data:image/png;base64,...".
Result<std::string> PngDataUri(const RgbImage& image);

}  // namespace fracrecon::analyze
