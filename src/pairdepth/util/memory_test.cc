// Tests for memory.h: with RetainFreedMemory, a large block freed and allocated again is
// served from memory the process already has (no page fault per page).

#include "pairdepth/util/memory.h"

#include <gtest/gtest.h>

#include "pairdepth/util/testing.h"

namespace pairdepth {
namespace {

#if defined(__GLIBC__)
TEST(RetainFreedMemory, LargeBlocksAreReusedWithoutPageFaults) {
  if (MallocReplacedBySanitizer()) {
    GTEST_SKIP() << "AddressSanitizer replaces malloc: glibc's thresholds do not apply";
  }
  // 48 MiB: above glibc's largest adaptive mmap threshold (32 MiB), so by default every
  // cycle maps fresh zero pages: 12 288 faults per cycle.
  constexpr size_t kBytes = 48u << 20;
  const double before = PageFaultsPerMallocCycle(kBytes, 2);
  EXPECT_GT(before, 10000.0) << "glibc's defaults should map and fault a 48 MiB block anew";
  RetainFreedMemory();
  RetainFreedMemory();                  // idempotent
  PageFaultsPerMallocCycle(kBytes, 1);  // the first use faults its pages in once
  const double faults = PageFaultsPerMallocCycle(kBytes, 10);
  ASSERT_GE(faults, 0.0) << "allocation failed";
  EXPECT_LT(faults, 100.0) << "a freed 48 MiB block was returned to the kernel and faulted "
                              "in again";
}
#endif

}  // namespace
}  // namespace pairdepth
