// Matrix products split into a fixed number of column blocks and run on the module's threads.
// The split does not depend on the thread count, so results are bit-identical for any number of
// threads (Eigen's own OpenMP GEMM is switched off with EIGEN_DONT_PARALLELIZE because its
// blocking sizes, and therefore its rounding, change with the thread count).
#pragma once

#include <vector>

#include "learning/tensor.h"
#include "learning/threads.h"

namespace learning {

// Below this many multiply-adds a product runs on the calling thread (waking threads costs more).
constexpr double kParallelWork = 4e6;

// c = a * b, the columns of b (and c) in kReductionBlocks blocks.
template <typename T, typename A, typename B>
void blocked_product(const A& a, const B& b, Mat<T>& c) {
  c.resize(a.rows(), b.cols());
  const int n = static_cast<int>(b.cols());
  const int blocks = std::min(kReductionBlocks, std::max(1, n));
  const int threads = num_threads();
  const bool parallel =
      threads > 1 && double(a.rows()) * double(a.cols()) * double(n) > kParallelWork;
#pragma omp parallel for schedule(static) num_threads(threads) if (parallel)
  for (int i = 0; i < blocks; ++i) {
    int begin, end;
    block_range(n, blocks, i, begin, end);
    if (end > begin)
      c.middleCols(begin, end - begin).noalias() = a * b.middleCols(begin, end - begin);
  }
}

// c += a * b^T = sum over column blocks of a_i * b_i^T, the partial products added in block order.
template <typename T, typename A, typename B, typename C>
void blocked_add_product_transposed(const A& a, const B& b, C&& c) {
  const int n = static_cast<int>(a.cols());
  const int blocks = std::min(kReductionBlocks, std::max(1, n));
  const int threads = num_threads();
  const bool parallel =
      threads > 1 && double(a.rows()) * double(b.rows()) * double(n) > kParallelWork;
  std::vector<Mat<T>> partial(static_cast<size_t>(blocks));
#pragma omp parallel for schedule(static) num_threads(threads) if (parallel)
  for (int i = 0; i < blocks; ++i) {
    int begin, end;
    block_range(n, blocks, i, begin, end);
    partial[static_cast<size_t>(i)].noalias() =
        a.middleCols(begin, end - begin) * b.middleCols(begin, end - begin).transpose();
  }
  for (const auto& p : partial) c += p;
}

}  // namespace learning
