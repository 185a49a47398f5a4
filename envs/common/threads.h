// One worker-thread setting for every thread pool in the process.
#pragma once

namespace mimicpool {

// Caps TBB's parallelism and OpenBLAS's pool at `threads` (<= 0: the number of cores). LibTorch's
// intra-op pool is sized by the trainer from the same number (trainer/ owns torch). Returns the count
// in force. Call once, early in main, before any pool starts work.
int ConfigureThreads(int threads);

// Resizes OpenBLAS's pool only. Multi-threaded OpenBLAS GEMMs are not bitwise reproducible for every
// shape (the distillation's 1049-input student differed in the 7th digit between two -j2 runs), so the
// trainer's deterministic mode keeps BLAS on one thread.
void SetBlasThreads(int threads);

// Threads in force after ConfigureThreads (1 before it is called).
int ConfiguredThreads();

}  // namespace mimicpool
