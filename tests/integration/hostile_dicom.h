// Byte-level builders for hostile DICOM in tests: little-endian fields and
// sequences nested deeper than any real object, written as raw bytes so that
// no DICOM library (whose parser and writer recurse per level) is involved.
// Used by the hostile-input corpus and by the STOW-RS and C-STORE tests.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace fracrecon::testing::hostile_dicom {

inline uint16_t Le16(const std::string& b, size_t at) {
  return static_cast<uint16_t>(static_cast<unsigned char>(b[at]) | static_cast<unsigned char>(b[at + 1])
                                                                       << 8);
}
inline uint32_t Le32(const std::string& b, size_t at) {
  return Le16(b, at) | static_cast<uint32_t>(Le16(b, at + 2)) << 16;
}
inline void PutLe16(std::string& b, size_t at, uint16_t v) {
  b[at] = static_cast<char>(v & 0xFF);
  b[at + 1] = static_cast<char>(v >> 8);
}
inline void PutLe32(std::string& b, size_t at, uint32_t v) {
  PutLe16(b, at, static_cast<uint16_t>(v & 0xFFFF));
  PutLe16(b, at + 2, static_cast<uint16_t>(v >> 16));
}

inline std::string Tag(uint16_t group, uint16_t element) {
  std::string t(4, '\0');
  PutLe16(t, 0, group);
  PutLe16(t, 2, element);
  return t;
}
inline std::string SequenceHeader(uint16_t group, uint16_t element, uint32_t length) {
  std::string h = Tag(group, element) + "SQ" + std::string(2, '\0') + std::string(4, '\0');
  PutLe32(h, 8, length);
  return h;
}
inline std::string ItemHeader(uint32_t length) {
  std::string h = Tag(0xFFFE, 0xE000) + std::string(4, '\0');
  PutLe32(h, 4, length);
  return h;
}

// (FFFA,FFFA) Digital Signatures Sequence nested `depth` deep, undefined
// lengths, never closed: ~20 bytes a level (explicit VR little endian).
inline std::string NestedUndefined(int depth) {
  std::string out;
  out.reserve(static_cast<size_t>(depth) * 20);
  for (int i = 0; i < depth; ++i) out += SequenceHeader(0xFFFA, 0xFFFA, 0xFFFFFFFFu) + ItemHeader(0xFFFFFFFFu);
  return out;
}
// The same with explicit lengths, built from the inside out, properly closed.
inline std::string NestedDefined(int depth) {
  std::string inner;
  for (int i = 0; i < depth; ++i) {
    const std::string item = ItemHeader(static_cast<uint32_t>(inner.size())) + inner;
    inner = SequenceHeader(0xFFFA, 0xFFFA, static_cast<uint32_t>(item.size())) + item;
  }
  return inner;
}

}  // namespace fracrecon::testing::hostile_dicom
