// Large allocations on transparent huge pages.
//
// Segmenting a 512 x 512 x 300 CT allocates and first touches several
// volumes of 78-312 MB each (masks, the smoothed CT, distance maps, labels),
// in fracrecon's own code and inside ITK. glibc serves every such block with
// a fresh mmap, so each first touch takes one page fault per 4 KiB page. On
// this project's reference machine (2 cores, a VM) those faults took about a
// quarter of the segmentation's wall time (perf: kernel page-fault entry 13 %,
// memset of new vectors 7 %).
//
// Where the executable links large_allocations.cc, the global operator new
// (and with it new[], the nothrow forms and every std::allocator) gives
// blocks of at least kLargeAllocationBytes 2 MiB-aligned and marked
// MADV_HUGEPAGE, so the kernel backs them with 2 MiB pages: one fault per
// 2 MiB. The kernel's transparent-huge-page mode decides (Debian's default,
// "madvise", honours the mark; "never" ignores it); smaller blocks are plain
// malloc. Decision 0086 gives the measured effect and why this and not the
// GLIBC_TUNABLES=glibc.malloc.hugetlb=1 environment setting.
//
// Not linked into sanitizer or fuzzing builds: ASan must keep its own
// operator new to check new/delete pairs.
#pragma once

#include <cstddef>

namespace fracrecon {

inline constexpr std::size_t kLargeAllocationBytes = std::size_t{8} << 20;  // 8 MiB
inline constexpr std::size_t kHugePageBytes = std::size_t{2} << 20;         // x86-64 / arm64 THP size

}  // namespace fracrecon
