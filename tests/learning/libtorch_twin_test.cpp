// Built only where libtorch is installed (not in CI): the PyTorch twin, as libtorch modules,
// loads a weights file by its state_dict names and reproduces h and a head of the C++ network.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "learning/state_dict.h"

namespace learning {
namespace {

namespace nn = torch::nn;

nn::Conv1d conv(int in, int out, int kernel, int stride, int padding) {
  return nn::Conv1d(nn::Conv1dOptions(in, out, kernel)
                        .stride(stride)
                        .padding(padding)
                        .padding_mode(torch::kCircular));
}

// Copies every named parameter of `module` from the state_dict JSON entry "prefix" + name.
void load(nn::Module& module, const nlohmann::json& j, const std::string& prefix) {
  for (auto& kv : module.named_parameters()) {
    const auto& entry = j.at(prefix + kv.key());
    auto data = entry.at("data").get<std::vector<float>>();
    const auto shape = entry.at("shape").get<std::vector<int64_t>>();
    kv.value().copy_(torch::from_blob(data.data(), shape).clone());
  }
}

TEST(LibtorchTwin, LoadsTheWeightsFileAndReproducesTheNetwork) {
  PerceptionNet<float> net(PerceptionConfig{}, 5);
  net.encoder.standardisation.mean.setConstant(0.2f);
  net.encoder.standardisation.std.setConstant(1.5f);
  const std::string file = ::testing::TempDir() + "perceptfoam-twin.json";
  save_weights(file, net);
  const nlohmann::json j = read_json_file(file);

  torch::NoGradGuard no_grad;
  nn::Sequential encoder(conv(1, 16, 10, 2, 4), nn::ReLU(), conv(16, 32, 8, 2, 3), nn::ReLU(),
                         conv(32, 32, 7, 1, 3), nn::ReLU(), conv(32, 16, 5, 1, 2), nn::ReLU(),
                         conv(16, 1, 3, 1, 1));
  nn::GRU gru(nn::GRUOptions(50, 64).batch_first(true));
  nn::Linear head1(64, 50);
  load(*encoder, j, "encoder.");
  load(*gru, j, "gru.");
  load(*head1, j, "head1.");

  Rng rng(1);
  const int B = 3, w = 12;
  Mat<float> series(200, 40);
  for (Eigen::Index i = 0; i < series.size(); ++i)
    series.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  const std::vector<int> starts = {0, 5, 9};
  const Mat<float> h = net.hidden_infer(make_window_batch(series, starts, w));
  const Mat<float> y = net.head_infer("head1", h);

  const torch::Tensor frames = torch::from_blob(series.data(), {40, 200}).clone();
  std::vector<torch::Tensor> windows;
  for (int s : starts) windows.push_back(frames.narrow(0, s, w));
  const torch::Tensor p = torch::stack(windows);  // (B, w, 200)
  const torch::Tensor z =
      encoder->forward(((p - 0.2f) / 1.5f).reshape({B * w, 1, 200})).view({B, w, 50});
  const torch::Tensor h_torch = std::get<1>(gru->forward(z)).squeeze(0);
  const torch::Tensor y_torch = head1->forward(h_torch);
  for (int b = 0; b < B; ++b) {
    for (int k = 0; k < 64; ++k) EXPECT_NEAR(h_torch[b][k].item<float>(), h(k, b), 1e-6f);
    for (int k = 0; k < 50; ++k) EXPECT_NEAR(y_torch[b][k].item<float>(), y(k, b), 1e-6f);
  }
}

}  // namespace
}  // namespace learning
