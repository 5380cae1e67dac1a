// Learning end to end on a synthetic travelling pressure wave round the circumference,
// p_i(t) = cos(2 pi i / 200 - omega t) + noise: pretraining drives the loss down and the
// prediction cosine above 0.9 without collapsing, and a perception head regresses the phase.
#include <gtest/gtest.h>

#include <cmath>

#include "learning/adam.h"
#include "learning/losses.h"
#include "learning/pretrain.h"

namespace learning {
namespace {

constexpr double kOmega = 2 * M_PI / 60;  // one revolution every 60 frames (6 time units at 10 Hz)
constexpr int kWindow = 20;

Mat<float> travelling_wave(int frames, uint64_t seed, double noise = 0.1) {
  Rng rng(seed);
  Mat<float> p(200, frames);
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < 200; ++i)
      p(i, t) =
          static_cast<float>(std::cos(2 * M_PI * i / 200 - kOmega * t) + noise * rng.normal());
  return p;
}

TEST(Learning, PretrainingOnATravellingWavePredictsTheNextFrames) {
  const Mat<float> train = travelling_wave(3000, 1), test = travelling_wave(600, 2);
  PerceptionNet<float> net(PerceptionConfig{}, 3);
  net.encoder.standardisation = Standardisation<float>::fit(train);
  Adam<float> adam({{net.parameters(), 1e-3, 0.0}});
  Rng rng(4);
  const int B = 32;
  const auto test_batch = consecutive_windows(test, 100, 128, kWindow, 2);
  const PretrainStats before = pretrain_evaluate(net, test_batch);
  double first_train_loss = 0, last_train_loss = 0;
  for (int step = 0; step < 150; ++step) {
    const int start = static_cast<int>(rng.below(train.cols() - (B + kWindow + 2)));
    adam.zero_grad();
    const PretrainStats s =
        pretrain_forward_backward(net, consecutive_windows(train, start, B, kWindow, 2));
    clip_grad_norm(net.parameters(), 5.0);
    adam.step();
    if (step == 0) first_train_loss = s.loss;
    last_train_loss = s.loss;
  }
  const PretrainStats after = pretrain_evaluate(net, test_batch);
  std::printf(
      "pretraining: test loss %.4f -> %.4f (train %.4f -> %.4f), cos1 %.4f, cos2 %.4f, collapse "
      "%.3f -> %.3f\n",
      before.loss, after.loss, first_train_loss, last_train_loss, after.cosine1, after.cosine2,
      before.collapse, after.collapse);
  EXPECT_LT(after.loss, before.loss - 0.2);
  EXPECT_GT(after.cosine1, 0.9);
  EXPECT_GT(after.cosine2, 0.9);
  // Not by collapse: normalised z spread across the batch (a constant z reads 0). The wave has one
  // degree of freedom (its phase), so z lies on a loop and reads well below 1; at init z hardly
  // depends on the frame (0.08).
  EXPECT_GT(after.collapse, 0.15);
  EXPECT_GT(after.collapse, 2 * before.collapse);
}

TEST(Learning, PerceptionHeadRegressesThePhaseOfTheWave) {
  const Mat<float> train = travelling_wave(3000, 5), test = travelling_wave(600, 6);
  PerceptionConfig config;
  config.heads = {{"phase", {32, 2}, Activation::kTanh}};
  PerceptionNet<float> net(config, 7);
  net.encoder.standardisation = Standardisation<float>::fit(train);
  Adam<float> adam({{net.parameters(), 2e-3, 0.0}});
  // Target: (cos, sin) of the wave's phase at the window's last frame.
  auto targets = [](const std::vector<int>& starts) {
    Mat<float> y(2, static_cast<Eigen::Index>(starts.size()));
    for (size_t b = 0; b < starts.size(); ++b) {
      const double phase = kOmega * (starts[b] + kWindow - 1);
      y(0, static_cast<Eigen::Index>(b)) = static_cast<float>(std::cos(phase));
      y(1, static_cast<Eigen::Index>(b)) = static_cast<float>(std::sin(phase));
    }
    return y;
  };
  Rng rng(8);
  auto random_starts = [&](int count, int frames) {
    std::vector<int> starts(static_cast<size_t>(count));
    for (int& s : starts) s = static_cast<int>(rng.below(frames - kWindow));
    return starts;
  };
  const std::vector<int> test_starts = random_starts(200, static_cast<int>(test.cols()));
  const auto test_batch = make_window_batch(test, test_starts, kWindow);
  const Mat<float> test_y = targets(test_starts);
  const double before = mse<float>(net.head_infer("phase", net.hidden_infer(test_batch)), test_y);
  for (int step = 0; step < 250; ++step) {
    // 32 neighbouring windows at a random place: 51 distinct frames to encode, not 640.
    const int first = static_cast<int>(rng.below(train.cols() - 32 - kWindow));
    std::vector<int> starts(32);
    for (int b = 0; b < 32; ++b) starts[static_cast<size_t>(b)] = first + b;
    adam.zero_grad();
    const Mat<float> h = net.hidden(make_window_batch(train, starts, kWindow));
    Mat<float> dy;
    mse(net.head("phase", h), targets(starts), &dy);
    net.hidden_backward(net.head_backward("phase", dy));
    adam.step();
  }
  const double after = mse<float>(net.head_infer("phase", net.hidden_infer(test_batch)), test_y);
  std::printf("phase regression: test MSE %.3e -> %.3e\n", before, after);
  EXPECT_LT(after, 0.02);
  EXPECT_LT(after, before / 10);
}

}  // namespace
}  // namespace learning
