// The structure guard of dicom_structure.h: counts item tags, walks the data
// set when there are many, inflates deflated data sets in a stream.
#include "engine/io/dicom_structure.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <vector>

namespace fracrecon::io {
namespace {

namespace fs = std::filesystem;

constexpr uint32_t kUndefined = 0xFFFFFFFFu;
constexpr uint64_t kNoEnd = ~uint64_t{0};
constexpr char kDeflateUid[] = "1.2.840.10008.1.2.1.99";
constexpr char kImplicitUid[] = "1.2.840.10008.1.2";
constexpr char kBigEndianUid[] = "1.2.840.10008.1.2.2";

enum class Encoding { kExplicitLittle, kImplicitLittle, kExplicitBig };

// Counts item tags (FFFE,E000) in either byte order across chunk boundaries.
class ItemTagCounter {
 public:
  void Feed(const unsigned char* data, size_t n) {
    for (size_t i = 0; i < n; ++i) {
      window_ = (window_ << 8) | data[i];
      if (++seen_ >= 4 && (window_ == 0xFEFF00E0u || window_ == 0xFFFEE000u)) ++count_;
    }
  }
  int64_t count() const { return count_; }

 private:
  uint32_t window_ = 0;
  int64_t seen_ = 0;
  int64_t count_ = 0;
};

// Sequential reads with skips; every read is bounds-checked against the size.
class Reader {
 public:
  explicit Reader(const fs::path& file) : in_(file, std::ios::binary) {
    std::error_code ec;
    size_ = fs::file_size(file, ec);
    if (ec) size_ = 0;
  }
  bool good() const { return static_cast<bool>(in_); }
  uint64_t size() const { return size_; }
  uint64_t pos() const { return pos_; }
  bool Read(void* out, size_t n) {
    if (pos_ + n > size_) return false;
    in_.read(static_cast<char*>(out), static_cast<std::streamsize>(n));
    if (in_.gcount() != static_cast<std::streamsize>(n)) return false;
    pos_ += n;
    return true;
  }
  bool Seek(uint64_t to) {
    if (to > size_) return false;
    in_.clear();
    in_.seekg(static_cast<std::streamoff>(to));
    pos_ = to;
    return static_cast<bool>(in_);
  }

 private:
  std::ifstream in_;
  uint64_t size_ = 0;
  uint64_t pos_ = 0;
};

// The same over bytes in memory (an inflated data set).
class MemoryReader {
 public:
  explicit MemoryReader(const std::vector<unsigned char>& bytes) : bytes_(bytes) {}
  bool good() const { return true; }
  uint64_t size() const { return bytes_.size(); }
  uint64_t pos() const { return pos_; }
  bool Read(void* out, size_t n) {
    if (pos_ + n > bytes_.size()) return false;
    std::memcpy(out, bytes_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool Seek(uint64_t to) {
    if (to > bytes_.size()) return false;
    pos_ = to;
    return true;
  }

 private:
  const std::vector<unsigned char>& bytes_;
  uint64_t pos_ = 0;
};

uint16_t U16(const unsigned char* b, bool big) {
  return big ? uint16_t(b[0] << 8 | b[1]) : uint16_t(b[1] << 8 | b[0]);
}
uint32_t U32(const unsigned char* b, bool big) {
  return big ? uint32_t(b[0]) << 24 | uint32_t(b[1]) << 16 | uint32_t(b[2]) << 8 | b[3]
             : uint32_t(b[3]) << 24 | uint32_t(b[2]) << 16 | uint32_t(b[1]) << 8 | b[0];
}
bool IsVr(const unsigned char* v) { return v[0] >= 'A' && v[0] <= 'Z' && v[1] >= 'A' && v[1] <= 'Z'; }
bool HasLongLength(const unsigned char* v) {
  static constexpr std::array<const char*, 13> kLong = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                                        "SV", "UC", "UN", "UR", "UT", "UV"};
  return std::any_of(kLong.begin(), kLong.end(),
                     [&](const char* vr) { return v[0] == vr[0] && v[1] == vr[1]; });
}

std::string Hex4(uint16_t v) {
  char text[8];
  std::snprintf(text, sizeof text, "%04X", static_cast<unsigned>(v));
  return text;
}

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

// Where the data set starts and how it is encoded, from the preamble and the
// file meta group (always explicit little endian), else guessed from the first
// element as DCMTK does for bare data sets.
struct Start {
  bool known = false;
  uint64_t offset = 0;
  Encoding encoding = Encoding::kExplicitLittle;
  bool deflated = false;
  // A Part-10 file whose group 0002 is not explicit VR little endian as
  // PS3.10 7.1 requires: why ("" when it parsed, or the file is no Part 10).
  std::string meta_error;
};

Start FindStart(Reader& in) {
  Start start;
  unsigned char head[132] = {};
  const bool part10 = in.Read(head, sizeof head) && std::memcmp(head + 128, "DICM", 4) == 0;
  std::string syntax;
  if (part10) {
    while (true) {
      const uint64_t at = in.pos();
      unsigned char e[8];
      if (!in.Read(e, 8)) {
        start.meta_error = "file meta information (group 0002) cut short at byte " + std::to_string(at);
        return start;
      }
      if (U16(e, false) != 0x0002) {
        in.Seek(at);
        break;
      }
      uint32_t length = U16(e + 6, false);
      if (!IsVr(e + 4)) {
        start.meta_error = "malformed file meta information: element (0002," + Hex4(U16(e + 2, false)) +
                           ") at byte " + std::to_string(at) +
                           " has no valid VR (group 0002 must be explicit VR little endian)";
        return start;
      }
      if (HasLongLength(e + 4)) {
        unsigned char l[4];
        if (!in.Read(l, 4)) {
          start.meta_error = "file meta information (group 0002) cut short at byte " + std::to_string(at);
          return start;
        }
        length = U32(l, false);
      }
      if (length == kUndefined || in.pos() + length > in.size()) {
        start.meta_error = "malformed file meta information: element (0002," + Hex4(U16(e + 2, false)) +
                           ") at byte " + std::to_string(at) + " declares " + std::to_string(length) +
                           " bytes, past the end of the file";
        return start;
      }
      if (U16(e + 2, false) == 0x0010 && length <= 64) {
        std::string value(length, '\0');
        if (!in.Read(value.data(), length)) return start;
        syntax = Trim(value);
      } else if (!in.Seek(in.pos() + length)) {
        return start;
      }
    }
    start.offset = in.pos();
  } else {
    in.Seek(0);
  }
  unsigned char first[6] = {};
  const bool have_first = in.Read(first, sizeof first);
  in.Seek(start.offset);
  if (!syntax.empty()) {
    start.deflated = syntax == kDeflateUid;
    start.encoding = syntax == kImplicitUid    ? Encoding::kImplicitLittle
                     : syntax == kBigEndianUid ? Encoding::kExplicitBig
                                               : Encoding::kExplicitLittle;
  } else if (have_first) {
    // No syntax named: byte order from a plausible low group, VR or not.
    const bool big = U16(first, false) > 0x00FF && U16(first, true) <= 0x00FF;
    start.encoding = IsVr(first + 4) ? (big ? Encoding::kExplicitBig : Encoding::kExplicitLittle)
                                     : Encoding::kImplicitLittle;
  }
  start.known = true;
  return start;
}

enum class FrameKind { kDataset, kSequence, kPixelSequence };
struct Frame {
  FrameKind kind;
  uint64_t end;  // kNoEnd: undefined length, ends at a delimiter
  Encoding encoding;
  bool speculative;  // an implicit-VR value that begins like a sequence
};

// The deepest sequence nesting of the data set, or an error when the walk
// cannot follow it. Stops early (fine) at the end of the file or at a value
// that runs past its container: DCMTK stops reading there as well.
// `strict`: a value that runs past its container or the end is refused too
// (for inflated data, which DCMTK reads into memory at the declared length).
// `lazy_pixel_data`: pixel data past the end is left to the slice reader
// (true for a file on disk, false for inflated data).
template <typename In>
StructureCheck Walk(In& in, Encoding encoding, bool strict, bool lazy_pixel_data) {
  std::vector<Frame> frames{{FrameKind::kDataset, in.size(), encoding, false}};
  int depth = 0;
  const auto malformed = [&]() -> bool {
    // Inside a speculative sequence, the value was not one: skip it whole.
    for (size_t i = frames.size(); i-- > 0;) {
      if (frames[i].speculative) {
        const uint64_t end = frames[i].end;
        frames.resize(i);
        depth = static_cast<int>(std::count_if(frames.begin(), frames.end(),
                                               [](const Frame& f) { return f.kind != FrameKind::kDataset; }));
        return in.Seek(end);
      }
    }
    return false;
  };
  while (!frames.empty()) {
    const Frame frame = frames.back();
    const uint64_t at = in.pos();
    if (frame.end != kNoEnd && at >= frame.end) {
      frames.pop_back();
      if (frame.kind != FrameKind::kDataset) --depth;
      continue;
    }
    const bool big = frame.encoding == Encoding::kExplicitBig;
    unsigned char tag[4];
    if (!in.Read(tag, 4)) return {};  // end of file: DCMTK stops here too
    const uint16_t group = U16(tag, big);
    const uint16_t element = U16(tag + 2, big);
    if (group == 0xFFFE) {
      unsigned char l[4];
      if (!in.Read(l, 4)) return {};
      const uint32_t length = U32(l, big);
      const uint64_t value_end = length == kUndefined ? kNoEnd : in.pos() + length;
      if (element == 0xE000 && frame.kind == FrameKind::kSequence) {
        frames.push_back({FrameKind::kDataset, value_end, frame.encoding, false});
      } else if (element == 0xE000 && frame.kind == FrameKind::kPixelSequence && length != kUndefined) {
        if (!in.Seek(value_end)) return {};
      } else if (element == 0xE00D && frame.kind == FrameKind::kDataset && frame.end == kNoEnd &&
                 frames.size() > 1) {
        frames.pop_back();
      } else if (element == 0xE0DD && frame.kind != FrameKind::kDataset && frame.end == kNoEnd) {
        frames.pop_back();
        --depth;
      } else if (!malformed()) {
        return {false, "item or delimitation tag (FFFE," + Hex4(element) + ") out of place at byte " +
                           std::to_string(at)};
      }
      continue;
    }
    if (frame.kind != FrameKind::kDataset) {
      if (malformed()) continue;
      return {false, "element found where a sequence item was expected, at byte " + std::to_string(at)};
    }
    uint32_t length = 0;
    bool sequence = false;
    Encoding contents = frame.encoding;
    bool speculative = false;
    const bool pixel_data = group == 0x7FE0 && element == 0x0010;
    if (frame.encoding == Encoding::kImplicitLittle) {
      unsigned char l[4];
      if (!in.Read(l, 4)) return {};
      length = U32(l, false);
      if (length == kUndefined) {
        sequence = true;
      } else if (!pixel_data && length >= 8) {
        // The dictionary decides in DCMTK; a value that starts with an item
        // tag may be a sequence: walk it, and skip it if it is not one.
        unsigned char peek[4];
        if (!in.Read(peek, 4)) return {};
        in.Seek(in.pos() - 4);
        sequence = speculative = U16(peek, false) == 0xFFFE && U16(peek + 2, false) == 0xE000;
      }
    } else {
      unsigned char vr[2];
      if (!in.Read(vr, 2)) return {};
      if (!IsVr(vr)) {
        if (malformed()) continue;
        return {false, "no valid VR at byte " + std::to_string(at + 4)};
      }
      if (HasLongLength(vr)) {
        unsigned char l[6];
        if (!in.Read(l, 6)) return {};
        length = U32(l + 2, big);
      } else {
        unsigned char l[2];
        if (!in.Read(l, 2)) return {};
        length = U16(l, big);
      }
      const bool sq = vr[0] == 'S' && vr[1] == 'Q';
      const bool un = vr[0] == 'U' && vr[1] == 'N';
      sequence = sq || length == kUndefined;
      if (un && length == kUndefined) contents = Encoding::kImplicitLittle;  // CP-246
    }
    const uint64_t value_end = length == kUndefined ? kNoEnd : in.pos() + length;
    if (value_end != kNoEnd && (value_end > in.size() || (frame.end != kNoEnd && value_end > frame.end))) {
      if (malformed()) continue;
      // Pixel data in a file is read only after its length is checked against
      // Rows x Columns and the file (dicom_slice.cc), which names the file as
      // truncated; the other long values are what DCMTK loads lazily. In an
      // inflated data set nothing is lazy: DCMTK allocates every declared
      // length, pixel data too (a 1.5 KiB file declaring 3.4 GB of it, found
      // by fuzz_dicom_series).
      if (strict && (!pixel_data || !lazy_pixel_data)) {
        return {false, "element (" + Hex4(group) + "," + Hex4(element) + ") at byte " + std::to_string(at) +
                           " declares " + std::to_string(length) + " bytes, past the end of its data"};
      }
      return {};  // runs past its container: DCMTK reports that itself
    }
    if (sequence) {
      const FrameKind kind =
          pixel_data && length == kUndefined ? FrameKind::kPixelSequence : FrameKind::kSequence;
      frames.push_back({kind, value_end, contents, speculative});
      if (++depth > kMaxSequenceDepth) {
        return {false, "sequences nested more than " + std::to_string(kMaxSequenceDepth) + " deep (at byte " +
                           std::to_string(at) + ")"};
      }
    } else if (!in.Seek(value_end)) {
      return {};
    }
  }
  return {};
}

// Inflates the deflated data set from `offset`, counting item tags; refuses
// when it inflates beyond kMaxInflatedBytes.
StructureCheck CheckDeflated(const fs::path& file, uint64_t offset) {
  std::ifstream in(file, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(offset));
  z_stream z{};
  if (inflateInit2(&z, -MAX_WBITS) != Z_OK) return {};
  std::vector<unsigned char> input(1 << 16), output(1 << 16), data;
  int64_t inflated = 0;
  int rc = Z_OK;
  while (rc == Z_OK) {
    in.read(reinterpret_cast<char*>(input.data()), static_cast<std::streamsize>(input.size()));
    z.next_in = input.data();
    z.avail_in = static_cast<uInt>(in.gcount());
    if (z.avail_in == 0) break;
    do {
      z.next_out = output.data();
      z.avail_out = static_cast<uInt>(output.size());
      rc = inflate(&z, Z_NO_FLUSH);
      if (rc == Z_BUF_ERROR && z.avail_in == 0) rc = Z_OK;  // no progress without more input: read on
      const size_t produced = output.size() - z.avail_out;
      data.insert(data.end(), output.begin(), output.begin() + static_cast<std::ptrdiff_t>(produced));
      inflated += static_cast<int64_t>(produced);
      if (inflated > kMaxInflatedBytes) {
        inflateEnd(&z);
        return {false, "deflated data set inflates to more than " + std::to_string(kMaxInflatedBytes >> 20) +
                           " MiB"};
      }
    } while (rc == Z_OK && z.avail_out == 0);
  }
  const std::string zlib_message = z.msg != nullptr ? z.msg : "";
  inflateEnd(&z);
  // Corrupt deflate data is refused with zlib's reason rather than walked as
  // far as it inflated (perhaps nothing): what DCMTK would make of the rest is
  // not what was checked. A stream that merely stops (a truncated file) is
  // walked as far as it goes.
  if (rc != Z_OK && rc != Z_STREAM_END) {
    return {false, "deflated data set does not inflate (zlib: " + (zlib_message.empty() ? std::to_string(rc) : zlib_message) +
                       ") after " + std::to_string(inflated) + " bytes"};
  }
  // DCMTK holds an inflated data set in memory, every value at its declared
  // length: walk it all, refusing lengths past the end.
  MemoryReader reader(data);
  return Walk(reader, Encoding::kExplicitLittle, true, false);
}

}  // namespace

StructureCheck CheckDicomStructure(const fs::path& file) {
  Reader in(file);
  if (!in.good()) return {};
  const Start start = FindStart(in);
  // DCMTK reads such meta information on tolerantly and out of step, and then
  // loads values at whatever lengths it finds there (a 1.2 KiB file had it
  // allocate 3.7 GB while loading; found by fuzz_dicom_series).
  if (!start.meta_error.empty()) return {false, start.meta_error};
  if (start.known && start.deflated) return CheckDeflated(file, start.offset);
  // Item tags anywhere: a file without meta information is refused only when
  // it could nest deeply (DCMTK reads the rest itself).
  {
    std::ifstream raw(file, std::ios::binary);
    ItemTagCounter counter;
    std::vector<unsigned char> chunk(1 << 16);
    while (raw) {
      raw.read(reinterpret_cast<char*>(chunk.data()), static_cast<std::streamsize>(chunk.size()));
      counter.Feed(chunk.data(), static_cast<size_t>(raw.gcount()));
    }
    if (!start.known) {
      if (counter.count() <= kMaxSequenceDepth) return {};
      return {false, "malformed file meta information (group 0002)"};
    }
  }
  if (!in.Seek(start.offset)) return {};
  // Every file is walked, strictly: DCMTK leaves a long value on disk and
  // allocates its declared length when it is read, so one element declaring
  // more bytes than the file holds (a 1 KiB file with a 4 GiB DS value, found
  // by fuzz_dicom_series) would allocate gigabytes before failing.
  return Walk(in, start.encoding, true, true);
}

}  // namespace fracrecon::io
