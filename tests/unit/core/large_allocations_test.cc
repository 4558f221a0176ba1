#include "engine/core/large_allocations.h"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace fracrecon {
namespace {

#ifdef FRACRECON_LARGE_ALLOCATIONS

// The VmFlags of the mapping of /proc/self/smaps that holds `address`
// (empty when none does).
std::string VmFlagsAt(const void* address) {
  const auto a = reinterpret_cast<std::uintptr_t>(address);
  std::ifstream smaps("/proc/self/smaps");
  std::string line;
  bool inside = false;
  while (std::getline(smaps, line)) {
    std::uintptr_t lo = 0, hi = 0;
    char dash = 0;
    std::istringstream range(line);
    if (range >> std::hex >> lo >> dash >> hi && dash == '-') {
      inside = lo <= a && a < hi;
    } else if (inside && line.rfind("VmFlags:", 0) == 0) {
      return line;
    }
  }
  return {};
}

TEST(LargeAllocations, AVolumeSizedBlockStartsOnAHugePage) {
  const std::vector<float> volume(kLargeAllocationBytes / sizeof(float) + 1, 0.0f);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(volume.data()) % kHugePageBytes, 0u);
  // Below the threshold a block is plain malloc: 16-byte aligned, no more is promised.
  const std::vector<float> small(1000, 0.0f);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(small.data()) % alignof(std::max_align_t), 0u);
}

TEST(LargeAllocations, AVolumeSizedBlockIsMarkedForHugePages) {
  if (!std::filesystem::exists("/sys/kernel/mm/transparent_hugepage/enabled")) {
    GTEST_SKIP() << "this kernel has no transparent huge pages";
  }
  const std::vector<uint8_t> mask(kLargeAllocationBytes, 1);
  const std::string flags = VmFlagsAt(mask.data());
  ASSERT_FALSE(flags.empty()) << "no mapping in /proc/self/smaps holds the block";
  EXPECT_NE((flags + " ").find(" hg "), std::string::npos) << flags;
}

TEST(LargeAllocations, AnImpossibleBlockThrowsOrIsNullAsTheStandardSays) {
  const std::size_t impossible = std::numeric_limits<std::size_t>::max() / 2;
  EXPECT_THROW(static_cast<void>(::operator new(impossible)), std::bad_alloc);
  EXPECT_EQ(::operator new(impossible, std::nothrow), nullptr);
  // The new-handler is called before giving up (here it gives up itself).
  static int calls = 0;
  const std::new_handler previous = std::set_new_handler([] {
    ++calls;
    std::set_new_handler(nullptr);
  });
  EXPECT_THROW(static_cast<void>(::operator new(impossible)), std::bad_alloc);
  std::set_new_handler(previous);
  EXPECT_EQ(calls, 1);
}

#else

TEST(LargeAllocations, NotLinkedInThisBuild) {
  GTEST_SKIP() << "sanitizer build: ASan's operator new is kept";
}

#endif

}  // namespace
}  // namespace fracrecon
