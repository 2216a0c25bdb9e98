// Tests for memory.h: with RetainFreedMemory, a large block freed and allocated again is
// served from memory the process already has (no page fault per page).

#include "pairdepth/util/memory.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstdlib>

namespace pairdepth {
namespace {

long MinorFaults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

// Allocates, touches every page of and frees a block of `bytes`, `cycles` times; returns the
// page faults per cycle.
double FaultsPerCycle(size_t bytes, int cycles) {
  const long before = MinorFaults();
  for (int c = 0; c < cycles; ++c) {
    volatile char* block = static_cast<volatile char*>(std::malloc(bytes));
    if (block == nullptr) return -1.0;
    for (size_t i = 0; i < bytes; i += 4096) block[i] = static_cast<char>(i);
    std::free(const_cast<char*>(block));
  }
  return static_cast<double>(MinorFaults() - before) / cycles;
}

#if defined(__GLIBC__)
TEST(RetainFreedMemory, LargeBlocksAreReusedWithoutPageFaults) {
#if defined(__SANITIZE_ADDRESS__) || defined(__has_feature)
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer replaces malloc: glibc's thresholds do not apply";
#elif __has_feature(address_sanitizer)
  GTEST_SKIP() << "AddressSanitizer replaces malloc: glibc's thresholds do not apply";
#endif
#endif
  // 48 MiB: above glibc's largest adaptive mmap threshold (32 MiB), so by default every
  // cycle maps fresh zero pages: 12 288 faults per cycle.
  constexpr size_t kBytes = 48u << 20;
  RetainFreedMemory();
  RetainFreedMemory();        // idempotent
  FaultsPerCycle(kBytes, 1);  // the first use faults its pages in once
  const double faults = FaultsPerCycle(kBytes, 10);
  ASSERT_GE(faults, 0.0) << "allocation failed";
  EXPECT_LT(faults, 100.0) << "a freed 48 MiB block was returned to the kernel and faulted "
                              "in again";
}
#endif

}  // namespace
}  // namespace pairdepth
