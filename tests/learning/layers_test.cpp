// Layers on their own: shapes, the circular wrap, a GRU step by hand, and finite-difference
// gradient checks (double) of every layer for its parameters and its input.
#include <gtest/gtest.h>

#include <cmath>

#include "learning/conv1d.h"
#include "learning/gru.h"
#include "learning/linear.h"
#include "learning/relu.h"
#include "learning/sequential.h"
#include "learning/tanh.h"
#include "tests/learning/gradcheck.h"

namespace learning {
namespace {

using testing::check_entries;
using testing::Matd;
using testing::random_matrix;
using testing::weighted_sum;

// Gradient check of a layer: loss = sum(forward(x) .* R).
void check_layer_gradients(Layer<double>& layer, Matd x, uint64_t seed, int samples = 12) {
  Rng rng(seed);
  Matd y;
  layer.forward(x, y);
  const Matd weights = random_matrix(y.rows(), y.cols(), rng);
  for (auto& p : layer.parameters()) p.param->zero_grad();
  Matd dx;
  layer.backward(x, y, weights, dx);
  ASSERT_EQ(dx.rows(), x.rows());
  ASSERT_EQ(dx.cols(), x.cols());
  auto loss = [&] {
    Matd out;
    layer.forward(x, out);
    return weighted_sum(out, weights);
  };
  for (auto& p : layer.parameters())
    check_entries(p.param->value.data(), p.param->grad.data(), p.param->size(), samples, loss, rng,
                  layer.kind() + "." + p.name);
  check_entries(x.data(), dx.data(), x.size(), samples, loss, rng, layer.kind() + ".input");
}

TEST(Conv1d, OutputLengthsOfThePerceptionEncoder) {
  const int kernels[] = {10, 8, 7, 5, 3}, strides[] = {2, 2, 1, 1, 1}, paddings[] = {4, 3, 3, 2, 1};
  const int expected[] = {100, 50, 50, 50, 50};
  int length = 200;
  for (int i = 0; i < 5; ++i) {
    Conv1d<float> conv(1, 1, kernels[i], strides[i], paddings[i], length);
    EXPECT_EQ(conv.output_length(), expected[i]) << "layer " << i;
    Mat<float> x = Mat<float>::Ones(1, 3 * length), y;
    conv.forward(x, y);
    EXPECT_EQ(y.cols(), 3 * expected[i]);
    length = conv.output_length();
  }
}

TEST(Conv1d, CircularWrapCarriesAPulseAtIndexZeroToTheLastOutputs) {
  // Kernel 5, padding 2, stride 1, all-ones weight: output o sums inputs o-2 .. o+2 (mod L).
  const int L = 20;
  Conv1d<double> conv(1, 1, 5, 1, 2, L);
  conv.weight.value.setOnes();
  conv.bias.value.setZero();
  Matd x = Matd::Zero(1, L);
  x(0, 0) = 1.0;
  Matd y;
  conv.forward(x, y);
  ASSERT_EQ(y.cols(), L);
  for (int o = 0; o < L; ++o) {
    const bool reached = o <= 2 || o >= L - 2;
    EXPECT_EQ(y(0, o), reached ? 1.0 : 0.0) << "output " << o;
  }
  // Strided: the first layer's geometry (kernel 10, stride 2, padding 4) on 200 taps: output 99
  // reads positions 194 .. 203 = 194..199, 0..3.
  Conv1d<double> first(1, 1, 10, 2, 4, 200);
  first.weight.value.setOnes();
  first.bias.value.setZero();
  Matd pulse = Matd::Zero(1, 200);
  pulse(0, 0) = 1.0;
  first.forward(pulse, y);
  EXPECT_EQ(y(0, 99), 1.0);
  EXPECT_EQ(y(0, 0), 1.0);  // reads -4 .. 5
  EXPECT_EQ(y(0, 3), 0.0);  // reads 2 .. 11
}

TEST(Conv1d, MatchesDirectSumsWithSeveralChannelsAndFrames) {
  Rng rng(3);
  const int cin = 3, cout = 4, K = 5, S = 2, P = 2, L = 16, F = 7;
  Conv1d<double> conv(cin, cout, K, S, P, L);
  conv.reset_parameters(rng);
  const Matd x = random_matrix(cin, F * L, rng);
  Matd y;
  conv.forward(x, y);
  const int Lo = conv.output_length();
  for (int f = 0; f < F; ++f)
    for (int o = 0; o < cout; ++o)
      for (int j = 0; j < Lo; ++j) {
        double sum = conv.bias.value(o, 0);
        for (int c = 0; c < cin; ++c)
          for (int k = 0; k < K; ++k) {
            const int pos = ((j * S + k - P) % L + L) % L;
            sum += conv.weight.value(o, c * K + k) * x(c, f * L + pos);
          }
        EXPECT_NEAR(y(o, f * Lo + j), sum, 1e-12);
      }
}

TEST(GradientCheck, Conv1dEveryEncoderGeometry) {
  Rng rng(11);
  const int kernels[] = {10, 8, 7, 5, 3}, strides[] = {2, 2, 1, 1, 1}, paddings[] = {4, 3, 3, 2, 1};
  const int channels[] = {1, 3, 4, 4, 2, 1};
  int length = 40;
  for (int i = 0; i < 5; ++i) {
    Conv1d<double> conv(channels[i], channels[i + 1], kernels[i], strides[i], paddings[i], length);
    conv.reset_parameters(rng);
    // 30 frames: more than one chunk and reduction block, so the blocked paths are exercised.
    check_layer_gradients(conv, random_matrix(channels[i], 30 * length, rng), 100 + i);
    length = conv.output_length();
  }
}

TEST(GradientCheck, Linear) {
  Rng rng(12);
  Linear<double> layer(7, 5);
  layer.reset_parameters(rng);
  check_layer_gradients(layer, random_matrix(7, 6, rng), 5);
}

TEST(GradientCheck, ReLU) {
  Rng rng(13);
  ReLU<double> layer;
  check_layer_gradients(layer, random_matrix(5, 8, rng), 6);
}

TEST(GradientCheck, Tanh) {
  Rng rng(14);
  Tanh<double> layer;
  check_layer_gradients(layer, random_matrix(5, 8, rng), 7);
}

TEST(GradientCheck, SequentialOfLinearTanhLinear) {
  Rng rng(15);
  Sequential<double> net;
  net.add<Linear<double>>(6, 8);
  net.add<Tanh<double>>();
  net.add<Linear<double>>(8, 3);
  net.reset_parameters(rng);
  Matd x = random_matrix(6, 4, rng);
  const Matd y = net.forward(x);
  const Matd weights = random_matrix(y.rows(), y.cols(), rng);
  Matd dx = net.backward(weights);
  auto loss = [&] {
    Matd out;
    net.infer(x, out);
    return weighted_sum(out, weights);
  };
  for (auto& p : net.parameters())
    check_entries(p.param->value.data(), p.param->grad.data(), p.param->size(), 10, loss, rng,
                  p.name);
  check_entries(x.data(), dx.data(), x.size(), 10, loss, rng, "input");
  EXPECT_EQ(net.parameters()[2].name, "2.weight");
}

TEST(GRU, OneStepMatchesTheEquationsByHand) {
  // Input 1, hidden 1: every gate is a scalar, so the equations can be evaluated by hand.
  GRU<double> gru(1, 1);
  // rows r, z, n
  gru.weight_ih.value << 0.5, -0.3, 0.8;
  gru.weight_hh.value << 0.2, 0.4, -0.6;
  gru.bias_ih.value << 0.1, 0.2, -0.1;
  gru.bias_hh.value << -0.2, 0.05, 0.3;
  const double x = 0.7, h = -0.4;
  const double r = 1 / (1 + std::exp(-(0.5 * x + 0.1 + 0.2 * h - 0.2)));
  const double z = 1 / (1 + std::exp(-(-0.3 * x + 0.2 + 0.4 * h + 0.05)));
  const double n = std::tanh(0.8 * x - 0.1 + r * (-0.6 * h + 0.3));  // b_hn inside r * (...)
  const double expected = (1 - z) * n + z * h;

  Matd hidden(1, 1);
  hidden(0, 0) = h;
  Matd input(1, 1);
  input(0, 0) = x;
  gru.step(input, hidden);
  EXPECT_NEAR(hidden(0, 0), expected, 1e-15);

  Matd h0(1, 1);
  h0(0, 0) = h;
  const Matd out = gru.forward(input, 1, &h0);
  EXPECT_NEAR(out(0, 0), expected, 1e-15);
  // A value computed once with these numbers, so the test fails if the equations change.
  EXPECT_NEAR(expected, 0.14950532457, 1e-10);
}

TEST(GradientCheck, GRUParametersInputsAndInitialState) {
  Rng rng(16);
  const int I = 4, H = 5, steps = 6, B = 3;
  GRU<double> gru(I, H);
  gru.reset_parameters(rng);
  Matd x = random_matrix(I, steps * B, rng);
  Matd h0 = random_matrix(H, B, rng, 0.5);
  const Matd out = gru.forward(x, steps, &h0);
  const Matd weights = random_matrix(H, B, rng);
  Matd dh0;
  const Matd dx = gru.backward(weights, &dh0);
  auto loss = [&] {
    Matd h = h0;
    for (int t = 0; t < steps; ++t) gru.step(Matd(x.middleCols(t * B, B)), h);
    return weighted_sum(h, weights);
  };
  for (auto& p : gru.parameters())
    check_entries(p.param->value.data(), p.param->grad.data(), p.param->size(), 15, loss, rng,
                  p.name);
  check_entries(x.data(), dx.data(), x.size(), 15, loss, rng, "x");
  check_entries(h0.data(), dh0.data(), h0.size(), 15, loss, rng, "h0");
}

TEST(Init, PyTorchDefaultBoundsAndDeterminism) {
  Rng a(42), b(42), c(43);
  Conv1d<float> conv_a(16, 32, 8, 2, 3, 100), conv_b(16, 32, 8, 2, 3, 100),
      conv_c(16, 32, 8, 2, 3, 100);
  conv_a.reset_parameters(a);
  conv_b.reset_parameters(b);
  conv_c.reset_parameters(c);
  EXPECT_EQ(conv_a.weight.value, conv_b.weight.value);
  EXPECT_NE(conv_a.weight.value, conv_c.weight.value);
  const float bound = 1.0f / std::sqrt(16.0f * 8.0f);
  EXPECT_LE(conv_a.weight.value.cwiseAbs().maxCoeff(), bound);
  EXPECT_GT(conv_a.weight.value.cwiseAbs().maxCoeff(), 0.95f * bound);  // fills the interval
  EXPECT_LE(conv_a.bias.value.cwiseAbs().maxCoeff(), bound);
  GRU<float> gru(50, 64);
  gru.reset_parameters(a);
  EXPECT_LE(gru.weight_hh.value.cwiseAbs().maxCoeff(), 0.125f);
  EXPECT_GT(gru.weight_hh.value.cwiseAbs().maxCoeff(), 0.12f);
  // Uniform: mean near 0, variance bound^2 / 3.
  const double var = gru.weight_ih.value.cast<double>().array().square().mean();
  EXPECT_NEAR(var, 0.125 * 0.125 / 3, 0.0005);
}

}  // namespace
}  // namespace learning
