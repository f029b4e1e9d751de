#pragma once

// The process's allocator policy. A calibration process solves again and again
// (after every accepted view, every rig instant): each Ceres solve allocates its
// Jacobian and workspace (about 1.2 MB for a rig of 2 cameras x 40 instants) and
// frees them at the end. glibc's defaults give such memory back to the kernel
// (trimming the heap, unmapping large blocks), and the next solve maps it in
// again page by page: about 290 minor faults, 3 of a 10 ms solve. Kept instead,
// the next solve reuses it: the resident size stays at its peak (a few tens of
// MB at most beside the frame buffers), the solve is 30 % faster.
//
// keepFreedMemory() raises glibc's trim and mmap thresholds so freed blocks stay
// in the heap for reuse (mallopt(3): fixed thresholds also turn off their dynamic
// adjustment). Called once at the start of calibd and of the benchmarks that
// measure its solves; a no-op where the C library is not glibc.
namespace calibd {

void keepFreedMemory();

} // namespace calibd
