// Replacement global operator new / delete (see large_allocations.h). Only
// the single-object forms are replaced: the standard library's array and
// nothrow forms call these. The sized delete is defined too, as GCC asks,
// since free() needs no size.
#include "engine/core/large_allocations.h"

#include <sys/mman.h>

#include <cstdlib>
#include <new>

namespace {

void* AllocateBytes(std::size_t bytes) {
  using fracrecon::kHugePageBytes;
  if (bytes < fracrecon::kLargeAllocationBytes) return std::malloc(bytes == 0 ? 1 : bytes);
  // Whole huge pages, aligned, so no 2 MiB extent of the block is shared
  // with another allocation. free() releases it like any other block.
  const std::size_t rounded = (bytes + kHugePageBytes - 1) / kHugePageBytes * kHugePageBytes;
  void* block = std::aligned_alloc(kHugePageBytes, rounded);
  // A refused advice (a kernel without THP) leaves ordinary pages: the block
  // is still valid, so the result is deliberately ignored.
  if (block != nullptr) static_cast<void>(madvise(block, rounded, MADV_HUGEPAGE));
  return block;
}

}  // namespace

void* operator new(std::size_t bytes) {
  for (;;) {
    if (void* block = AllocateBytes(bytes)) return block;
    const std::new_handler handler = std::get_new_handler();
    if (handler == nullptr) throw std::bad_alloc();
    handler();
  }
}

void operator delete(void* block) noexcept { std::free(block); }

void operator delete(void* block, std::size_t /*bytes*/) noexcept { std::free(block); }
