#include "learning/threads.h"

namespace learning {

namespace {
int g_threads = 1;
}  // namespace

void set_num_threads(int threads) { g_threads = std::max(1, threads); }

int num_threads() {
#ifdef _OPENMP
  return g_threads;
#else
  return 1;
#endif
}

}  // namespace learning
