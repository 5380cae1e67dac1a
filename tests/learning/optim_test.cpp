// Adam against hand-computed steps, weight decay, parameter groups, gradient clipping, and the
// exact optimiser state round trip that checkpoints rely on.
#include <gtest/gtest.h>

#include <cmath>

#include "learning/adam.h"
#include "learning/pretrain.h"
#include "learning/state_dict.h"

namespace learning {
namespace {

Parameter<double> vector_parameter(std::initializer_list<double> values) {
  Parameter<double> p({static_cast<int>(values.size())});
  int i = 0;
  for (double v : values) p.value(i++, 0) = v;
  return p;
}

TEST(Adam, TwoStepsMatchTheHandComputedValues) {
  Parameter<double> p = vector_parameter({1.0, -2.0});
  Adam<double> adam({{{{"p", &p}}, 0.1, 0.0}});
  p.grad << 0.5, -1.0;
  adam.step();
  // Step 1: m = 0.1 g, v = 0.001 g^2, both bias-corrected back to g and g^2:
  // p -= 0.1 * g / (|g| + 1e-8).
  EXPECT_NEAR(p.value(0, 0), 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), 1e-15);
  EXPECT_NEAR(p.value(1, 0), -2.0 + 0.1 * 1.0 / (1.0 + 1e-8), 1e-15);
  p.grad << 0.2, 0.4;
  adam.step();
  // Step 2: m = 0.9 m1 + 0.1 g2, v = 0.999 v1 + 0.001 g2^2, corrections 1 - 0.9^2, 1 - 0.999^2.
  const double m0 = 0.9 * 0.05 + 0.1 * 0.2, v0 = 0.999 * 0.00025 + 0.001 * 0.04;
  const double m1 = 0.9 * -0.1 + 0.1 * 0.4, v1 = 0.999 * 0.001 + 0.001 * 0.16;
  const double c1 = 1 - 0.81, c2 = std::sqrt(1 - 0.998001);
  const double p0 = 1.0 - 0.1 * 0.5 / (0.5 + 1e-8), p1 = -2.0 + 0.1 * 1.0 / (1.0 + 1e-8);
  EXPECT_NEAR(p.value(0, 0), p0 - 0.1 / c1 * m0 / (std::sqrt(v0) / c2 + 1e-8), 1e-15);
  EXPECT_NEAR(p.value(1, 0), p1 - 0.1 / c1 * m1 / (std::sqrt(v1) / c2 + 1e-8), 1e-15);
  // The same numbers evaluated independently (Python, double).
  EXPECT_NEAR(p.value(0, 0), 0.8101424839029282, 1e-12);
  EXPECT_NEAR(p.value(1, 0), -1.865439416662626, 1e-12);
}

TEST(Adam, WeightDecayIsL2ByDefaultAndDecoupledOnRequest) {
  Parameter<double> a = vector_parameter({2.0}), b = vector_parameter({2.0});
  Adam<double> l2({{{{"a", &a}}, 0.01, 0.5}});
  Adam<double> decoupled({{{{"b", &b}}, 0.01, 0.5}}, AdamOptions{0.9, 0.999, 1e-8, true});
  a.grad << 0.0;
  b.grad << 0.0;
  l2.step();
  decoupled.step();
  // L2: g = 0 + 0.5 * 2 = 1 -> p -= 0.01 * 1 / (1 + eps).
  EXPECT_NEAR(a.value(0, 0), 2.0 - 0.01 / (1 + 1e-8), 1e-15);
  // Decoupled: p *= 1 - 0.01 * 0.5, then a zero-gradient Adam step (no change).
  EXPECT_NEAR(b.value(0, 0), 2.0 * (1 - 0.005), 1e-15);
}

TEST(Adam, LearningRatePerGroup) {
  Parameter<double> slow = vector_parameter({0.0}), fast = vector_parameter({0.0});
  Adam<double> adam({{{{"slow", &slow}}, 1e-4, 0.0}, {{{"fast", &fast}}, 1e-3, 0.0}});
  slow.grad << 1.0;
  fast.grad << 1.0;
  adam.step();
  EXPECT_NEAR(slow.value(0, 0), -1e-4 / (1 + 1e-8), 1e-18);
  EXPECT_NEAR(fast.value(0, 0), -1e-3 / (1 + 1e-8), 1e-18);
  adam.set_lr(1, 0.5);
  EXPECT_EQ(adam.lr(1), 0.5);
}

TEST(ClipGradNorm, ScalesToMaxNormAndReportsTheNorm) {
  Parameter<double> a = vector_parameter({0, 0}), b = vector_parameter({0});
  a.grad << 3.0, 0.0;
  b.grad << 4.0;
  const NamedParameters<double> params = {{"a", &a}, {"b", &b}};
  EXPECT_DOUBLE_EQ(clip_grad_norm(params, 10.0), 5.0);
  EXPECT_EQ(a.grad(0, 0), 3.0);  // under the limit: untouched
  EXPECT_DOUBLE_EQ(clip_grad_norm(params, 1.0), 5.0);
  EXPECT_NEAR(a.grad(0, 0), 3.0 / (5.0 + 1e-6), 1e-15);
  EXPECT_NEAR(b.grad(0, 0), 4.0 / (5.0 + 1e-6), 1e-15);
}

// Train a few steps, save parameters + optimiser state through JSON text, restore into fresh
// objects and continue: the continuation must equal the uninterrupted run bit for bit.
TEST(Adam, StateRoundTripResumesBitIdentically) {
  Mat<float> series(200, 80);
  for (int t = 0; t < 80; ++t)
    for (int i = 0; i < 200; ++i) series(i, t) = std::cos(2.0f * float(M_PI) * i / 200 - 0.1f * t);
  auto train = [&](PerceptionNet<float>& net, Adam<float>& adam, int from, int to) {
    for (int step = from; step < to; ++step) {
      adam.zero_grad();
      pretrain_forward_backward(net, consecutive_windows(series, step * 3, 8, 20, 2));
      clip_grad_norm(adam.parameters(), 1.0);
      adam.step();
    }
  };
  auto groups = [](PerceptionNet<float>& net) {
    return std::vector<ParamGroup<float>>{{net.perception_parameters(), 1e-3, 1e-4},
                                          {net.head_parameters("head1"), 2e-3, 0.0},
                                          {net.head_parameters("head2"), 2e-3, 0.0}};
  };
  PerceptionNet<float> straight(PerceptionConfig{}, 3);
  Adam<float> straight_adam(groups(straight));
  train(straight, straight_adam, 0, 6);

  PerceptionNet<float> first(PerceptionConfig{}, 3);
  Adam<float> first_adam(groups(first));
  train(first, first_adam, 0, 3);
  const std::string weights_text = state_dict_to_json(first.parameters(), first.meta()).dump();
  const std::string adam_text = first_adam.state_to_json().dump();

  PerceptionNet<float> resumed(PerceptionConfig{},
                               99);  // other init: everything must come from the files
  load_state_dict(nlohmann::json::parse(weights_text), resumed.parameters(), "checkpoint");
  Adam<float> resumed_adam(groups(resumed));
  resumed_adam.state_from_json(nlohmann::json::parse(adam_text));
  train(resumed, resumed_adam, 3, 6);

  auto a = straight.parameters(), b = resumed.parameters();
  for (size_t i = 0; i < a.size(); ++i)
    EXPECT_EQ(a[i].param->value, b[i].param->value) << a[i].name;
  EXPECT_EQ(straight_adam.state_to_json().dump(), resumed_adam.state_to_json().dump());
}

TEST(Rng, StateRoundTripThroughJsonContinuesTheSameStream) {
  Rng a(5);
  for (int i = 0; i < 3; ++i) a.normal();  // leaves a spare normal pending
  Rng b(0);
  rng_from_json(nlohmann::json::parse(rng_to_json(a).dump()), b);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(a.normal(), b.normal());
  EXPECT_EQ(a.next_u64(), b.next_u64());
}

TEST(Adam, StateFromJsonNamesAMissingTensor) {
  Parameter<double> p = vector_parameter({1.0});
  Adam<double> adam({{{{"p", &p}}, 0.1, 0.0}});
  nlohmann::json state = adam.state_to_json();
  state["groups"][0]["params"]["q"] = state["groups"][0]["params"]["p"];
  state["groups"][0]["params"].erase("p");
  try {
    adam.state_from_json(state);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing tensor 'p'"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace learning
