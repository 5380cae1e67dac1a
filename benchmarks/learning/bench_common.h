// Shared by the two halves of bench_learning (ours, libtorch): the benchmark geometry and the
// table the summary is printed from.
#pragma once

#include <map>
#include <string>

namespace bench {

constexpr int kWindow = 100;          // w: a 10-unit window at 10 Hz
constexpr int kFuture = 2;            // z_{t+1}, z_{t+2}
constexpr int kEpochWindows = 50000;  // the 5,000-unit set at 10 Hz
constexpr int kEpochBatch = 128;      // windows per batch in the epoch
constexpr int kSeriesFrames = kEpochWindows + kWindow + kFuture;

// Seconds per iteration of each measured case, keyed "ours/train/B32/t1" etc.
std::map<std::string, double>& results();

}  // namespace bench
