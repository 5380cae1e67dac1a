// bench_learning: the learning module's speed, and libtorch's on the identical network when
// built with it (see CMakeLists.txt). One run prints, for 1 and 2 threads:
//   train step   forward + backward + Adam on B = 32 and 128 random windows of w = 100 (windows/s)
//   epoch        one pretraining epoch over 50,000 windows: ours in batches of 128 neighbouring
//                windows (each frame encoded once per batch), libtorch batching windows the plain
//                way; the time per batch is measured and multiplied by the 391 batches
// and a summary table with the ratios ours / libtorch.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "benchmarks/learning/bench_common.h"
#include "learning/adam.h"
#include "learning/pretrain.h"
#include "learning/threads.h"

namespace bench {

std::map<std::string, double>& results() {
  static std::map<std::string, double> table;
  return table;
}

// A travelling wave with noise, (taps, frames), shared with the libtorch half.
const learning::Mat<float>& series() {
  static const learning::Mat<float> data = [] {
    learning::Rng rng(1);
    learning::Mat<float> p(200, kSeriesFrames);
    for (int t = 0; t < kSeriesFrames; ++t)
      for (int i = 0; i < 200; ++i)
        p(i, t) =
            static_cast<float>(std::cos(2 * M_PI * i / 200 - 0.1 * t) + 0.1 * rng.uniform(-1, 1));
    return p;
  }();
  return data;
}

const float* series_data() { return series().data(); }

}  // namespace bench

namespace {

using Clock = std::chrono::steady_clock;
using learning::Mat;

std::string key(const char* what, int batch, int threads) {
  return std::string("ours/") + what + (batch ? "/B" + std::to_string(batch) : "") + "/t" +
         std::to_string(threads);
}

struct Trainer {
  learning::PerceptionNet<float> net{learning::PerceptionConfig{}, 1};
  learning::Adam<float> adam{{{net.parameters(), 1e-3, 0.0}}};
  void step(const learning::WindowBatch<float>& batch) {
    adam.zero_grad();
    learning::pretrain_forward_backward(net, batch);
    adam.step();
  }
};

void BM_OursTrainStep(benchmark::State& state) {
  const int B = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  learning::set_num_threads(threads);
  Trainer trainer;
  learning::Rng rng(2);
  const int last_start = bench::kSeriesFrames - bench::kWindow - bench::kFuture;
  auto random_batch = [&] {
    std::vector<int> starts(static_cast<size_t>(B));
    for (int& s : starts) s = static_cast<int>(rng.below(static_cast<uint64_t>(last_start)));
    return learning::make_window_batch(bench::series(), starts, bench::kWindow, bench::kFuture);
  };
  trainer.step(random_batch());  // warm-up: allocations
  double seconds = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    trainer.step(random_batch());
    seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }
  state.counters["windows/s"] =
      benchmark::Counter(B, benchmark::Counter::kIsIterationInvariantRate);
  bench::results()[key("train", B, threads)] = seconds / static_cast<double>(state.iterations());
}

void BM_OursEpochBatch(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  learning::set_num_threads(threads);
  Trainer trainer;
  learning::Rng rng(3);
  const int batches = (bench::kEpochWindows + bench::kEpochBatch - 1) / bench::kEpochBatch;
  auto batch_at = [&](int index) {
    return learning::consecutive_windows(bench::series(), index * bench::kEpochBatch,
                                         bench::kEpochBatch, bench::kWindow, bench::kFuture);
  };
  trainer.step(batch_at(0));
  double seconds = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    trainer.step(batch_at(static_cast<int>(rng.below(static_cast<uint64_t>(batches - 1)))));
    seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }
  const double per_batch = seconds / static_cast<double>(state.iterations());
  state.counters["epoch_s"] = per_batch * batches;
  bench::results()[key("epoch", 0, threads)] = per_batch * batches;
}

BENCHMARK(BM_OursTrainStep)
    ->ArgsProduct({{32, 128}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK(BM_OursEpochBatch)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

double get(const std::string& k) {
  auto it = bench::results().find(k);
  return it == bench::results().end() ? NAN : it->second;
}

void print_summary() {
  const bool torch = bench::results().count("torch/train/B32/t1") > 0;
  std::printf("\n=== summary (w = %d; epoch = %d windows, batches of %d) ===\n", bench::kWindow,
              bench::kEpochWindows, bench::kEpochBatch);
  std::printf("%-34s %8s %12s %12s %10s\n", "figure", "threads", "ours", "libtorch", "ratio");
  for (int t : {1, 2}) {
    for (int B : {32, 128}) {
      const std::string k = "/train/B" + std::to_string(B) + "/t" + std::to_string(t);
      const double ours = B / get("ours" + k), theirs = B / get("torch" + k);
      std::printf("%-34s %8d %12.1f %12.1f %10.2f\n",
                  ("train step B=" + std::to_string(B) + " (windows/s)").c_str(), t, ours,
                  torch ? theirs : NAN, torch ? ours / theirs : NAN);
    }
    const std::string e = "/epoch/t" + std::to_string(t);
    std::printf("%-34s %8d %12.1f %12.1f %10.2f\n", "epoch of 50,000 windows (s)", t,
                get("ours" + e), get("torch" + e), get("torch" + e) / get("ours" + e));
  }
  std::printf(
      "ratio = ours / libtorch in throughput (libtorch time / our time): > 1 means faster.\n");
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  bench::series();  // build the data before timing
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  print_summary();
  return 0;
}
