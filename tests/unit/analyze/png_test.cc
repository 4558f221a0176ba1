#include "engine/analyze/png.h"

#include <gtest/gtest.h>
#include <zlib.h>

namespace fracrecon::analyze {
namespace {

uint32_t U32(const std::vector<uint8_t>& b, size_t at) {
  return (uint32_t{b[at]} << 24) | (uint32_t{b[at + 1]} << 16) | (uint32_t{b[at + 2]} << 8) | b[at + 3];
}

std::vector<uint8_t> Bytes(std::string_view s) { return {s.begin(), s.end()}; }

TEST(Base64, MatchesTheRfc4648Vectors) {
  EXPECT_EQ(Base64(Bytes("")), "");
  EXPECT_EQ(Base64(Bytes("f")), "Zg==");
  EXPECT_EQ(Base64(Bytes("fo")), "Zm8=");
  EXPECT_EQ(Base64(Bytes("foo")), "Zm9v");
  EXPECT_EQ(Base64(Bytes("foob")), "Zm9vYg==");
  EXPECT_EQ(Base64(Bytes("fooba")), "Zm9vYmE=");
  EXPECT_EQ(Base64(Bytes("foobar")), "Zm9vYmFy");
  EXPECT_EQ(Base64(std::vector<uint8_t>{0xff, 0xfe, 0x00}), "//4A");
}

TEST(Png, ChunksHaveValidCrcsAndThePixelsInflateBack) {
  RgbImage image{3, 2, {}};
  for (int i = 0; i < 18; ++i) image.rgb.push_back(static_cast<uint8_t>(i * 13));
  auto png = EncodePng(image);
  ASSERT_TRUE(png.ok()) << png.error().ToString();
  const std::vector<uint8_t>& b = *png;
  const std::vector<uint8_t> signature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  ASSERT_GT(b.size(), 8u);
  EXPECT_TRUE(std::equal(signature.begin(), signature.end(), b.begin()));

  std::vector<std::string> types;
  std::vector<uint8_t> idat;
  size_t at = 8;
  while (at + 12 <= b.size()) {
    const uint32_t length = U32(b, at);
    ASSERT_LE(at + 12 + length, b.size());
    const std::string type(b.begin() + static_cast<long>(at) + 4, b.begin() + static_cast<long>(at) + 8);
    types.push_back(type);
    const uLong crc = crc32(0L, b.data() + at + 4, 4 + length);
    EXPECT_EQ(U32(b, at + 8 + length), static_cast<uint32_t>(crc)) << type;
    if (type == "IHDR") {
      EXPECT_EQ(U32(b, at + 8), 3u);
      EXPECT_EQ(U32(b, at + 12), 2u);
      EXPECT_EQ(b[at + 16], 8);  // bit depth
      EXPECT_EQ(b[at + 17], 2);  // truecolour
    }
    if (type == "IDAT")
      idat.insert(idat.end(), b.begin() + static_cast<long>(at) + 8,
                  b.begin() + static_cast<long>(at + 8 + length));
    at += 12 + length;
  }
  EXPECT_EQ(at, b.size());
  EXPECT_EQ(types, (std::vector<std::string>{"IHDR", "IDAT", "IEND"}));

  std::vector<uint8_t> raw(2 * (1 + 9));
  uLongf raw_size = raw.size();
  ASSERT_EQ(uncompress(raw.data(), &raw_size, idat.data(), idat.size()), Z_OK);
  ASSERT_EQ(raw_size, raw.size());
  for (int y = 0; y < 2; ++y) {
    EXPECT_EQ(raw[static_cast<size_t>(y) * 10], 0) << "filter type";
    for (int i = 0; i < 9; ++i)
      EXPECT_EQ(raw[static_cast<size_t>(y) * 10 + 1 + static_cast<size_t>(i)],
                image.rgb[static_cast<size_t>(y * 9 + i)]);
  }
}

TEST(Png, DataUriAndBadImages) {
  RgbImage image{1, 1, {1, 2, 3}};
  auto uri = PngDataUri(image);
  ASSERT_TRUE(uri.ok());
  EXPECT_EQ(uri->rfind("data:image/png;base64,iVBORw0KGgo", 0), 0u);  // the base64 of the PNG signature
  EXPECT_FALSE(EncodePng(RgbImage{2, 2, {1, 2, 3}}).ok());
  EXPECT_FALSE(EncodePng(RgbImage{}).ok());
}

}  // namespace
}  // namespace fracrecon::analyze
