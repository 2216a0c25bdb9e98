#pragma once
// Process-wide allocator settings.

namespace pairdepth {

// Keeps memory that the program frees for its next allocations instead of handing it back
// to the kernel (glibc malloc; a no-op elsewhere). Image code allocates and frees buffers
// of megabytes all the time (SIFT's scale space alone is ~30 of them per frame); by default
// glibc serves such blocks with fresh mmap()s or trims them off its heaps on free, so every
// reuse costs a page fault per 4 KiB. On the 2-core machine this made up a third of the
// CPU time of `pairdepth align` (4.2 million faults on one 30 s pair, 1.6 million with
// this), and three quarters of a UNet forward pass at 640×480, whose 20–40 MB activations
// were re-mapped every pass (bench_unet --glibc-default-malloc: 714 against 166 ms/frame).
// InitProcess (process.h) calls it; libraries do not. The peak memory is unchanged;
// the process just stays at its peak until it exits. Idempotent and thread-safe; takes effect for
// the allocations that follow it.
void RetainFreedMemory();

}  // namespace pairdepth
