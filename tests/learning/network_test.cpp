// The whole perception network: gradient checks of network + pretraining loss in each target
// mode, shared-frame batches against plain ones, input gradients (sensitivity),
// state_dict names, heads, losses.
#include <gtest/gtest.h>

#include "learning/losses.h"
#include "learning/pretrain.h"
#include "learning/sensitivity.h"
#include "learning/threads.h"
#include "tests/learning/gradcheck.h"

namespace learning {
namespace {

using testing::check_entries;
using testing::Matd;
using testing::random_matrix;
using testing::weighted_sum;

// A smooth random-ish pressure series (taps, frames), so ReLUs see realistic activations.
template <typename T>
Mat<T> wave_series(int frames, uint64_t seed, int taps = 200) {
  Rng rng(seed);
  Mat<T> p(taps, frames);
  const double a = rng.uniform(0.5, 1.5), w = rng.uniform(0.05, 0.2);
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < taps; ++i)
      p(i, t) = static_cast<T>(0.4 + a * std::cos(2 * M_PI * i / taps - w * t) +
                               0.3 * std::sin(4 * M_PI * i / taps + 0.5 * w * t) +
                               0.2 * rng.uniform(-1, 1));
  return p;
}

PerceptionNet<double> make_net(uint64_t seed) {
  PerceptionNet<double> net(PerceptionConfig{}, seed);
  Rng rng(seed + 1);
  net.encoder.standardisation.mean = random_matrix(200, 1, rng, 0.3);
  net.encoder.standardisation.std = (random_matrix(200, 1, rng, 0.5).array() + 1.5).matrix();
  return net;
}

// Checks the accumulated gradient of every tensor of the net against the central difference of
// `loss` on sampled entries.
void check_net_gradients(PerceptionNet<double>& net, const std::function<double()>& loss,
                         uint64_t seed, int samples = 6) {
  Rng rng(seed);
  for (auto& p : net.parameters())
    check_entries(p.param->value.data(), p.param->grad.data(), p.param->size(), samples, loss, rng,
                  p.name);
}

const std::vector<int> kStarts = {0, 2, 3, 7};  // overlapping windows: frames are shared

TEST(GradientCheck, NetworkAndLossStopGradientTargets) {
  PerceptionNet<double> net = make_net(1);
  const Matd series = wave_series<double>(20, 2);
  const auto batch = make_window_batch(series, kStarts, 5, 2);
  net.zero_grad();
  pretrain_forward_backward(net, batch, TargetMode::kStopGradient);
  // Stop-gradient: the targets are constants at the current weights.
  const Matd z0 = net.encoder.infer(batch.frames);
  const int B = batch.batch;
  auto loss = [&] {
    const Matd h = net.hidden_infer(batch);
    double l = 0;
    for (int k = 0; k < 2; ++k) {
      Matd target(z0.rows(), B);
      for (int b = 0; b < B; ++b) target.col(b) = z0.col(batch.target_frame[k * B + b]);
      l -= mean_cosine<double>(net.head_infer("head" + std::to_string(k + 1), h), target, nullptr,
                               nullptr);
    }
    return l;
  };
  check_net_gradients(net, loss, 3);
}

TEST(GradientCheck, NetworkAndLossFullGradientTargets) {
  PerceptionNet<double> net = make_net(4);
  const Matd series = wave_series<double>(20, 5);
  const auto batch = make_window_batch(series, kStarts, 5, 2);
  net.zero_grad();
  const PretrainStats stats = pretrain_forward_backward(net, batch, TargetMode::kFullGradient);
  EXPECT_NEAR(stats.loss, pretrain_evaluate(net, batch, TargetMode::kFullGradient).loss, 1e-12);
  auto loss = [&] { return pretrain_evaluate(net, batch, TargetMode::kFullGradient).loss; };
  check_net_gradients(net, loss, 6);
}

TEST(GradientCheck, NetworkAndLossEmaTargets) {
  PerceptionNet<double> net = make_net(7);
  SpatialEncoder<double> ema = net.encoder;
  PerceptionNet<double> other = make_net(8);
  ema_update(ema, other.encoder, 0.5);  // a target encoder that differs from the online one
  const Matd series = wave_series<double>(20, 9);
  const auto batch = make_window_batch(series, kStarts, 5, 2);
  net.zero_grad();
  pretrain_forward_backward(net, batch, TargetMode::kEma, &ema);
  auto loss = [&] { return pretrain_evaluate(net, batch, TargetMode::kEma, &ema).loss; };
  check_net_gradients(net, loss, 10);
}

TEST(Pretraining, SharedFramesGiveTheSameLossAndGradientsAsPlainBatches) {
  const Matd series = wave_series<double>(60, 11);
  const std::vector<int> starts = {3, 4, 5, 6, 7, 8, 9, 10};
  for (TargetMode mode : {TargetMode::kStopGradient, TargetMode::kFullGradient}) {
    PerceptionNet<double> shared_net = make_net(12), plain_net = make_net(12);
    const auto shared = make_window_batch(series, starts, 30, 2, true);
    const auto plain = make_window_batch(series, starts, 30, 2, false);
    EXPECT_EQ(shared.frames.cols(), 8 + 30 + 2 - 1);
    EXPECT_EQ(plain.frames.cols(), 8 * 32);
    shared_net.zero_grad();
    plain_net.zero_grad();
    const auto a = pretrain_forward_backward(shared_net, shared, mode);
    const auto b = pretrain_forward_backward(plain_net, plain, mode);
    EXPECT_NEAR(a.loss, b.loss, 1e-13);
    auto pa = shared_net.parameters(), pb = plain_net.parameters();
    for (size_t i = 0; i < pa.size(); ++i) {
      const double scale = pb[i].param->grad.cwiseAbs().maxCoeff();
      EXPECT_LT((pa[i].param->grad - pb[i].param->grad).cwiseAbs().maxCoeff(),
                1e-11 * std::max(1.0, scale))
          << pa[i].name << " in mode " << to_string(mode);
    }
  }
}

TEST(GradientCheck, InputGradientOfHiddenIncludesStandardisation) {
  PerceptionNet<double> net = make_net(13);
  const Matd series = wave_series<double>(16, 14);
  auto batch = make_window_batch(series, {0, 1, 4}, 6, 0);
  const Matd h = net.hidden(batch);
  Rng rng(15);
  const Matd weights = random_matrix(h.rows(), h.cols(), rng);
  const Matd d_frames = net.hidden_backward(weights);
  ASSERT_EQ(d_frames.rows(), 200);
  ASSERT_EQ(d_frames.cols(), batch.frames.cols());
  auto loss = [&] { return weighted_sum(net.hidden_infer(batch), weights); };
  check_entries(batch.frames.data(), d_frames.data(), batch.frames.size(), 30, loss, rng,
                "pressure");
}

TEST(Sensitivity, InputJacobianMatchesFiniteDifferences) {
  PerceptionNet<double> net = make_net(16);
  Matd window = wave_series<double>(4, 17);
  const Matd jacobian = input_jacobian(net, window);
  ASSERT_EQ(jacobian.rows(), 64);
  ASSERT_EQ(jacobian.cols(), 4 * 200);
  // Parameter gradients untouched.
  for (auto& p : net.parameters()) EXPECT_EQ(p.param->grad.cwiseAbs().maxCoeff(), 0.0) << p.name;
  Rng rng(18);
  for (int sample = 0; sample < 12; ++sample) {
    const int j = static_cast<int>(rng.below(64)), t = static_cast<int>(rng.below(4)),
              i = static_cast<int>(rng.below(200));
    auto hj = [&] { return net.hidden_infer(stack_windows<double>({window}))(j, 0); };
    const double numeric = testing::numeric_derivative(&window(i, t), hj);
    EXPECT_LT(testing::relative_error(jacobian(j, t * 200 + i), numeric), 1e-6)
        << j << " " << t << " " << i;
  }
  const Vec<double> s = sensitivity_map(net, wave_series<double>(10, 19), {0, 3}, 4);
  EXPECT_EQ(s.size(), 200);
  EXPECT_DOUBLE_EQ(s.maxCoeff(), 1.0);
  EXPECT_GT(s.minCoeff(), 0.0);
}

TEST(Sensitivity, AnEncoderThatReadsOnlyTheFirstTapsPeaksThere) {
  // Last convolution made insensitive: zero weights except the first layer reading taps 0..9.
  PerceptionNet<double> net = make_net(20);
  auto params = net.encoder_parameters();
  // encoder.0.weight [16, 1, 10]: leave; mask the input so only taps 0..9 matter by scaling the
  // standardisation: huge std elsewhere makes those taps' gradients tiny.
  net.encoder.standardisation.std.setConstant(1e6);
  net.encoder.standardisation.std.head(10).setOnes();
  const Vec<double> s = sensitivity_map(net, wave_series<double>(8, 21), {0, 2}, 5);
  Eigen::Index peak;
  s.maxCoeff(&peak);
  EXPECT_LT(peak, 10);
  EXPECT_LT(s.segment(20, 160).maxCoeff(), 1e-4);
}

TEST(PerceptionNet, TrainingPathAgreesWithInference) {
  const Mat<float> series = wave_series<float>(40, 23);
  const int w = 25;
  const PerceptionNet<float> net(PerceptionConfig{}, 22);
  const Mat<float> h_last = net.hidden_infer(make_window_batch(series, {7}, w));
  PerceptionNet<float> same(PerceptionConfig{}, 22);
  const Mat<float> h_train = same.hidden(make_window_batch(series, {7}, w));
  EXPECT_LT((h_train - h_last).cwiseAbs().maxCoeff(), 1e-6f);
}

TEST(PerceptionNet, StateDictNamesFollowThePyTorchTwin) {
  PerceptionNet<float> net;
  net.add_head({"perception", {32, 1}, Activation::kTanh}, 5);
  std::vector<std::string> names;
  for (const auto& p : net.parameters()) names.push_back(p.name);
  const std::vector<std::string> expected = {
      "encoder.0.weight",    "encoder.0.bias",   "encoder.2.weight",    "encoder.2.bias",
      "encoder.4.weight",    "encoder.4.bias",   "encoder.6.weight",    "encoder.6.bias",
      "encoder.8.weight",    "encoder.8.bias",   "gru.weight_ih_l0",    "gru.weight_hh_l0",
      "gru.bias_ih_l0",      "gru.bias_hh_l0",   "head1.weight",        "head1.bias",
      "head2.weight",        "head2.bias",       "perception.0.weight", "perception.0.bias",
      "perception.2.weight", "perception.2.bias"};
  EXPECT_EQ(names, expected);
  EXPECT_EQ(net.parameters()[0].param->shape, (std::vector<int>{16, 1, 10}));
  EXPECT_EQ(net.parameters()[11].param->shape, (std::vector<int>{192, 64}));
  // 14129 encoder + 22272 GRU + 2 * 3250 heads + 32 * 64 + 32 + 33 perception
  EXPECT_EQ(parameter_count(net.parameters()), 14129 + 22272 + 6500 + 2048 + 32 + 33);
  EXPECT_THROW(net.add_head({"gru", {1}}, 1), std::invalid_argument);
  // Same seed, same weights.
  PerceptionNet<float> a(PerceptionConfig{}, 9), b(PerceptionConfig{}, 9),
      c(PerceptionConfig{}, 10);
  EXPECT_EQ(a.gru.weight_hh.value, b.gru.weight_hh.value);
  EXPECT_NE(a.gru.weight_hh.value, c.gru.weight_hh.value);
}

TEST(GradientCheck, PerceptionHeadWithMse) {
  PerceptionNet<double> net = make_net(24);
  net.add_head({"perception", {16, 2}, Activation::kTanh}, 25);
  const Matd series = wave_series<double>(20, 26);
  const auto batch = make_window_batch(series, {0, 5, 9}, 6);
  Rng rng(27);
  const Matd target = random_matrix(2, 3, rng);
  net.zero_grad();
  const Matd h = net.hidden(batch);
  Matd dy;
  const double value = mse(net.head("perception", h), target, &dy);
  net.hidden_backward(net.head_backward("perception", dy));
  auto loss = [&] {
    return mse<double>(net.head_infer("perception", net.hidden_infer(batch)), target);
  };
  EXPECT_NEAR(value, loss(), 1e-14);
  check_net_gradients(net, loss, 28);
}

TEST(Losses, CosineMseAndCollapseSignal) {
  Matd a(2, 2), b(2, 2);
  a << 1, 0, 0, 1;
  b << 2, 0, 0, -3;  // column 0 parallel (cos 1), column 1 anti-parallel (cos -1)
  EXPECT_NEAR(mean_cosine<double>(a, b, nullptr, nullptr), 0.0, 1e-15);
  b << 1, 1, 0, 1;  // cos 1 and cos 45 degrees
  EXPECT_NEAR(mean_cosine<double>(a, b, nullptr, nullptr), (1 + std::sqrt(0.5)) / 2, 1e-15);
  Rng rng(29);
  Matd p = random_matrix(5, 4, rng), q = random_matrix(5, 4, rng), dp, dq;
  mean_cosine(p, q, &dp, &dq);
  auto f = [&] { return mean_cosine<double>(p, q, nullptr, nullptr); };
  check_entries(p.data(), dp.data(), p.size(), 20, f, rng, "cos.prediction");
  check_entries(q.data(), dq.data(), q.size(), 20, f, rng, "cos.target");
  Matd dm;
  EXPECT_NEAR(mse(p, q, &dm), (p - q).squaredNorm() / 20, 1e-15);
  auto g = [&] { return mse<double>(p, q); };
  check_entries(p.data(), dm.data(), p.size(), 20, g, rng, "mse");
  // Collapse: identical columns -> 0; random directions in 50-d -> about 1.
  EXPECT_NEAR(collapse_signal<double>(Matd::Ones(50, 64)), 0.0, 1e-12);
  Matd spread(50, 2000);
  for (Eigen::Index i = 0; i < spread.size(); ++i) spread.data()[i] = rng.normal();
  EXPECT_NEAR(collapse_signal(spread), 1.0, 0.05);
}

TEST(WindowBatch, LayoutAndClearErrors) {
  const Mat<float> series = wave_series<float>(30, 40);
  const auto b = make_window_batch(series, {2, 3}, 4, 2);
  EXPECT_EQ(b.frames.cols(), 7);  // frames 2..8
  // step t of window b at t * B + b; window 1 starts one frame later
  EXPECT_EQ(b.input_frame, (std::vector<int>{0, 1, 1, 2, 2, 3, 3, 4}));
  EXPECT_EQ(b.target_frame, (std::vector<int>{4, 5, 5, 6}));
  EXPECT_EQ(b.frames.col(0), series.col(2));
  try {
    make_window_batch(series, {25}, 4, 2);
    FAIL();
  } catch (const std::out_of_range& e) {
    EXPECT_NE(
        std::string(e.what()).find("window starting at frame 25 needs 6 frames, the series has 30"),
        std::string::npos)
        << e.what();
  }
  PerceptionNet<float> net;
  EXPECT_THROW(net.hidden(make_window_batch(Mat<float>(Mat<float>::Zero(100, 10)), {0}, 4)),
               std::invalid_argument);  // 100 taps, the net expects 200
  EXPECT_THROW(net.head("nope", Mat<float>::Zero(64, 1)), std::invalid_argument);
  EXPECT_THROW(pretrain_forward_backward(net, make_window_batch(series, {0}, 4, 0)),
               std::invalid_argument);
}

TEST(WindowBatch, HorizonSpacesTheTargetsAndKeepsOnlyTheFramesUsed) {
  const Mat<float> series = wave_series<float>(40, 41);
  // window 4 from frame 2 (frames 2..5), horizon 10: targets 15 and 25
  const auto b = make_window_batch(series, {2, 3}, 4, 2, true, 10);
  EXPECT_EQ(b.frames.cols(), 5 + 4);  // inputs 2..6, targets 15, 16, 25, 26
  EXPECT_EQ(b.input_frame, (std::vector<int>{0, 1, 1, 2, 2, 3, 3, 4}));
  ASSERT_EQ(b.target_frame.size(), 4u);
  const int k1w0 = b.target_frame[0], k1w1 = b.target_frame[1];
  const int k2w0 = b.target_frame[2], k2w1 = b.target_frame[3];
  EXPECT_EQ(b.frames.col(k1w0), series.col(15));
  EXPECT_EQ(b.frames.col(k1w1), series.col(16));
  EXPECT_EQ(b.frames.col(k2w0), series.col(25));
  EXPECT_EQ(b.frames.col(k2w1), series.col(26));
  // the plain layout holds the same frames, inputs then targets, time-major
  const auto plain = make_window_batch(series, {2, 3}, 4, 2, false, 10);
  EXPECT_EQ(plain.frames.cols(), 2 * 6);
  EXPECT_EQ(plain.frames.col(plain.target_frame[3]), series.col(26));
  // horizon 1 is the old layout: targets right after the window
  EXPECT_EQ(make_window_batch(series, {2, 3}, 4, 2, true, 1).target_frame,
            (std::vector<int>{4, 5, 5, 6}));
  // a window needs w + horizon * future frames
  EXPECT_NO_THROW(make_window_batch(series, {16}, 4, 2, true, 10));  // last target 39
  EXPECT_THROW(make_window_batch(series, {17}, 4, 2, true, 10), std::out_of_range);
  EXPECT_THROW(make_window_batch(series, {0}, 4, 2, true, 0), std::invalid_argument);
}

TEST(Threads, GradientsAreBitIdenticalForOneAndTwoThreads) {
  const Mat<float> series = wave_series<float>(200, 31);
  std::vector<Mat<float>> grads[2];
  for (int threads : {1, 2}) {
    set_num_threads(threads);
    PerceptionNet<float> net(PerceptionConfig{}, 32);
    net.zero_grad();
    pretrain_forward_backward(net, consecutive_windows(series, 10, 32, 50, 2));
    for (auto& p : net.parameters()) grads[threads - 1].push_back(p.param->grad);
  }
  set_num_threads(2);
  for (size_t i = 0; i < grads[0].size(); ++i) EXPECT_EQ(grads[0][i], grads[1][i]) << i;
}

// A window's hidden state does not depend on the other windows of its batch: the perceive
// stage's probe computes each window's state once, in batches of consecutive windows, and reuses
// it in its training batches (driver/stages/perceive.cpp, FrozenFeatures). To float rounding, not
// to the bit: where a column falls in a product's blocks decides the kernel that sums it.
TEST(PerceptionNet, AWindowsHiddenStateIsTheSameInAnyBatch) {
  const Mat<float> series = wave_series<float>(1200, 41);
  PerceptionNet<float> net(PerceptionConfig{}, 42);
  Rng rng(43);
  std::vector<int> consecutive(256);
  for (int b = 0; b < 256; ++b) consecutive[size_t(b)] = 700 + b;
  const Mat<float> c = net.hidden_infer(make_window_batch(series, consecutive, 100));
  for (int size : {1, 2, 13, 64, 256}) {
    std::vector<int> scattered(static_cast<size_t>(size));
    for (int& s : scattered) s = 700 + static_cast<int>(rng.below(256));
    const Mat<float> s = net.hidden_infer(make_window_batch(series, scattered, 100));
    for (int b = 0; b < size; ++b) {
      const Mat<float> expected = c.col(scattered[size_t(b)] - 700);
      EXPECT_LT((s.col(b) - expected).norm(), 1e-6 * expected.norm())
          << "batch of " << size << ", window " << b;
    }
  }
}

}  // namespace
}  // namespace learning
