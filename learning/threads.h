// Threading of the learning module.
//
// Work is split into a FIXED number of blocks (kReductionBlocks), independent of the thread
// count; each block accumulates its own partial parameter gradient and the partials are summed in
// block order. Results are therefore bit-identical for 1, 2 or 8 threads, which is what lets a
// checkpoint written by a 2-thread run resume bit-identically on 1 thread.
#pragma once

#include <algorithm>

namespace learning {

// Sets the threads used by the module's own parallel loops and by Eigen's GEMM.
// Default: OpenMP's default (all cores). Without OpenMP this is a no-op.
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
