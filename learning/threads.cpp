#include "learning/threads.h"

#include <Eigen/Core>
#ifdef _OPENMP
#include <omp.h>
#endif

namespace learning {

void set_num_threads(int threads) {
  threads = std::max(1, threads);
#ifdef _OPENMP
  omp_set_num_threads(threads);
#endif
  Eigen::setNbThreads(threads);
}

int num_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

}  // namespace learning
