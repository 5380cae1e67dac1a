// Threading of the learning module.
//
// Work is split into a FIXED number of blocks (kReductionBlocks), independent of the thread
// count; each block accumulates its own partial parameter gradient and the partials are summed in
// block order. Results are therefore bit-identical for 1, 2 or 8 threads, which is what lets a
// checkpoint written by a 2-thread run resume bit-identically on 1 thread.
#pragma once

#include <algorithm>

namespace learning {

// Threads of the module's parallel loops (OpenMP; Eigen's own GEMM threading is off, see
// blocked_gemm.h). Default 1: the solver usually runs beside the learner, and an oversubscribed
// OpenMP barrier waits for a descheduled thread at every parallel region. Set 2 (or more) when
// the cores are free, e.g. for offline pretraining. Only this module's loops are affected; other
// OpenMP users in the process keep their settings. Without OpenMP, always 1.
void set_num_threads(int threads);
int num_threads();

constexpr int kReductionBlocks = 8;

// Half-open range [begin, end) of block `block` when n items are split into `blocks` blocks.
inline void block_range(int n, int blocks, int block, int& begin, int& end) {
  const int base = n / blocks, extra = n % blocks;
  begin = block * base + std::min(block, extra);
  end = begin + base + (block < extra ? 1 : 0);
}

}  // namespace learning
