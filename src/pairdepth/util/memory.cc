#include "pairdepth/util/memory.h"

#include <mutex>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace pairdepth {

void RetainFreedMemory() {
#if defined(__GLIBC__)
  static std::once_flag once;
  std::call_once(once, [] {
    // Setting these turns off glibc's adaptive thresholds (which stop growing at 32 MiB and
    // then mmap/munmap every larger block). Blocks up to 256 MiB come from the heaps; up to
    // 1 GiB of free memory at a heap's top stays there; heaps grow 64 MiB at a time and keep
    // that much when they shrink, so per-thread heaps are not unmapped and remapped.
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    mallopt(M_TOP_PAD, 64 << 20);
  });
#endif
}

}  // namespace pairdepth
