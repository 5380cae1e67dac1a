// The libtorch half of bench_learning: the identical network as a torch::nn::Module, trained
// the plain way (every window's frames encoded on their own), on the same synthetic series.
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <chrono>

#include "benchmarks/learning/bench_common.h"

namespace bench {
const float* series_data();
}

namespace {

using Clock = std::chrono::steady_clock;
namespace nn = torch::nn;

nn::Conv1d conv(int in, int out, int kernel, int stride, int padding) {
  return nn::Conv1d(nn::Conv1dOptions(in, out, kernel)
                        .stride(stride)
                        .padding(padding)
                        .padding_mode(torch::kCircular));
}

// The PyTorch twin of learning::PerceptionNet (see docs/learning.md).
struct PerceptionNetImpl : nn::Module {
  PerceptionNetImpl()
      : encoder(register_module(
            "encoder", nn::Sequential(conv(1, 16, 10, 2, 4), nn::ReLU(), conv(16, 32, 8, 2, 3),
                                      nn::ReLU(), conv(32, 32, 7, 1, 3), nn::ReLU(),
                                      conv(32, 16, 5, 1, 2), nn::ReLU(), conv(16, 1, 3, 1, 1)))),
        gru(register_module("gru", nn::GRU(nn::GRUOptions(50, 64).batch_first(true)))),
        head1(register_module("head1", nn::Linear(64, 50))),
        head2(register_module("head2", nn::Linear(64, 50))) {}
  nn::Sequential encoder;
  nn::GRU gru;
  nn::Linear head1, head2;
};
TORCH_MODULE(PerceptionNet);

torch::Tensor series_tensor() {
  // The Eigen (taps, frames) column-major series is a (frames, taps) row-major tensor.
  static torch::Tensor t = torch::from_blob(const_cast<float*>(bench::series_data()),
                                            {bench::kSeriesFrames, 200}, torch::kFloat32);
  return t;
}

struct TorchTrainer {
  PerceptionNet net;
  torch::optim::Adam adam{net->parameters(), torch::optim::AdamOptions(1e-3)};
  // Windows starting at `starts`: (B * (w + 2)) frames, encoded independently.
  void step(const torch::Tensor& starts) {
    const int64_t B = starts.size(0), span = bench::kWindow + bench::kFuture;
    const torch::Tensor index =
        (starts.unsqueeze(1) + torch::arange(span, torch::kLong)).reshape({-1});
    const torch::Tensor frames = series_tensor().index_select(0, index).view({B * span, 1, 200});
    const torch::Tensor z = net->encoder->forward(frames).view({B, span, 50});
    const torch::Tensor h =
        std::get<1>(net->gru->forward(z.narrow(1, 0, bench::kWindow))).squeeze(0);
    const torch::Tensor t1 = z.select(1, bench::kWindow).detach(),
                        t2 = z.select(1, bench::kWindow + 1).detach();
    const torch::Tensor loss = -(torch::cosine_similarity(net->head1->forward(h), t1, 1).mean() +
                                 torch::cosine_similarity(net->head2->forward(h), t2, 1).mean());
    adam.zero_grad();
    loss.backward();
    adam.step();
  }
};

std::string key(const char* what, int batch, int threads) {
  return std::string("torch/") + what + (batch ? "/B" + std::to_string(batch) : "") + "/t" +
         std::to_string(threads);
}

void BM_TorchTrainStep(benchmark::State& state) {
  const int B = static_cast<int>(state.range(0)), threads = static_cast<int>(state.range(1));
  torch::set_num_threads(threads);
  torch::manual_seed(1);
  TorchTrainer trainer;
  const int64_t last_start = bench::kSeriesFrames - bench::kWindow - bench::kFuture;
  trainer.step(torch::randint(last_start, {B}, torch::kLong));
  double seconds = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    trainer.step(torch::randint(last_start, {B}, torch::kLong));
    seconds += std::chrono::duration<double>(Clock::now() - t0).count();
  }
  state.counters["windows/s"] =
      benchmark::Counter(B, benchmark::Counter::kIsIterationInvariantRate);
  const double per_step = seconds / static_cast<double>(state.iterations());
  bench::results()[key("train", B, threads)] = per_step;
  // The plain-way epoch is the same computation in batches of 128 shuffled windows.
  if (B == bench::kEpochBatch)
    bench::results()[key("epoch", 0, threads)] =
        per_step * ((bench::kEpochWindows + bench::kEpochBatch - 1) / bench::kEpochBatch);
}

BENCHMARK(BM_TorchTrainStep)
    ->ArgsProduct({{32, 128}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

}  // namespace
