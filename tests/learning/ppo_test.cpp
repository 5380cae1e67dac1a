// PPO's pieces against hand-computed values (GAE, the clipped surrogate), the clipped-normal
// action distribution against its definition and finite differences, the std schedule, and an
// agent that learns a one-step task, with a checkpoint that resumes bit-identically.
#include "learning/ppo.h"

#include <gtest/gtest.h>

#include <cmath>

namespace learning {
namespace {

TEST(Gae, MatchesTheHandComputedRecursion) {
  // gamma 0.9, lambda 0.8, bootstrap V_3 = 0.3:
  //   delta_2 = -1 + 0.9*0.3 - 0.1 = -0.83                A_2 = -0.83
  //   delta_1 =  0 + 0.9*0.1 - 0.2 = -0.11                A_1 = -0.11 + 0.72*A_2 = -0.7076
  //   delta_0 =  1 + 0.9*0.2 - 0.5 =  0.68                A_0 =  0.68 + 0.72*A_1 = 0.170528
  const Advantages a = compute_gae({1, 0, -1}, {0.5, 0.2, 0.1}, 0.3, 0.9, 0.8);
  ASSERT_EQ(a.advantages.size(), 3u);
  EXPECT_NEAR(a.advantages[2], -0.83, 1e-12);
  EXPECT_NEAR(a.advantages[1], -0.7076, 1e-12);
  EXPECT_NEAR(a.advantages[0], 0.170528, 1e-12);
  EXPECT_NEAR(a.returns[0], 0.670528, 1e-12);
  EXPECT_NEAR(a.returns[1], -0.5076, 1e-12);
  EXPECT_NEAR(a.returns[2], -0.73, 1e-12);
  // lambda = 1: advantages are discounted returns minus values.
  const Advantages mc = compute_gae({1, 1}, {0, 0}, 0, 0.5, 1.0);
  EXPECT_NEAR(mc.advantages[0], 1.5, 1e-12);
}

TEST(ClippedSurrogate, MatchesTheHandComputedLossGradientAndDiagnostics) {
  // clip 0.2; ratios 1.5, 0.9, 0.7; advantages 1, -2, 0.5.
  //   k=0: max(-1.5, -1.2) = -1.2 (clipped: no gradient)
  //   k=1: max( 1.8,  1.8) =  1.8 (inside the range: gradient -A r / 3 = 0.6)
  //   k=2: max(-0.35, -0.4) = -0.35 (unclipped wins: gradient -0.5*0.7/3)
  const SurrogateLoss s = clipped_surrogate({std::log(1.5), std::log(0.9), std::log(0.7)},
                                            {0, 0, 0}, {1, -2, 0.5}, 0.2);
  EXPECT_NEAR(s.loss, (-1.2 + 1.8 - 0.35) / 3, 1e-12);
  EXPECT_NEAR(s.d_logp[0], 0.0, 1e-15);
  EXPECT_NEAR(s.d_logp[1], 0.6, 1e-12);
  EXPECT_NEAR(s.d_logp[2], -0.35 / 3, 1e-12);
  EXPECT_NEAR(s.clip_fraction, 2.0 / 3, 1e-12);
  const double kl = ((0.5 - std::log(1.5)) + (-0.1 - std::log(0.9)) + (-0.3 - std::log(0.7))) / 3;
  EXPECT_NEAR(s.approx_kl, kl, 1e-12);

  // The gradient is that of the loss: finite differences in each log-probability.
  const std::vector<double> old = {0.1, -0.2, 0.05, 0.0}, adv = {0.7, -1.1, 0.4, -0.3};
  std::vector<double> logp = {0.15, -0.1, 0.0, -0.05};
  const SurrogateLoss g = clipped_surrogate(logp, old, adv, 0.2);
  for (size_t k = 0; k < logp.size(); ++k) {
    std::vector<double> up = logp, down = logp;
    up[k] += 1e-6, down[k] -= 1e-6;
    const double fd =
        (clipped_surrogate(up, old, adv, 0.2).loss - clipped_surrogate(down, old, adv, 0.2).loss) /
        2e-6;
    EXPECT_NEAR(g.d_logp[k], fd, 1e-7) << "transition " << k;
  }
}

TEST(ValueLoss, IsHalfTheMeanSquaredError) {
  std::vector<double> d;
  EXPECT_NEAR(value_loss({1, 2}, {0, 4}, &d), 0.5 * (1 + 4) / 2, 1e-15);
  EXPECT_NEAR(d[0], 0.5, 1e-15);
  EXPECT_NEAR(d[1], -1.0, 1e-15);
}

Vec<float> vec2(float a, float b) {
  Vec<float> v(2);
  v << a, b;
  return v;
}

TEST(ClippedNormal, InteriorIsTheNormalDensityAndBoundsCarryTheTailMass) {
  const Vec<float> mean = vec2(0.2f, -0.5f);
  const double std = 0.3;
  const Vec<float> inside = vec2(0.5f, -0.4f);
  const double z0 = (0.5 - 0.2f) / std, z1 = (-0.4 + 0.5f) / std;
  const double expected = -0.5 * (z0 * z0 + z1 * z1) - 2 * std::log(std) - std::log(2 * M_PI);
  EXPECT_NEAR(ClippedNormal::log_prob(mean, std, inside), expected, 1e-6);

  // P(draw >= 1) for mean 0.9, std 0.5 is Q(0.2) = 0.42074; P(draw <= -1) for mean -0.6 is
  // Q(0.8) = 0.21186. Both from the samples too.
  const Vec<float> m = vec2(0.9f, -0.6f);
  const double lp = ClippedNormal::log_prob(m, 0.5, vec2(1.0f, -1.0f));
  EXPECT_NEAR(std::exp(lp), 0.42074 * 0.21186, 2e-4);
  Rng rng(3);
  int upper = 0, lower = 0;
  const int n = 20000;
  for (int k = 0; k < n; ++k) {
    const Vec<float> a = ClippedNormal::sample(m, 0.5, rng);
    EXPECT_LE(a.maxCoeff(), 1.0f);
    EXPECT_GE(a.minCoeff(), -1.0f);
    upper += a(0) == 1.0f;
    lower += a(1) == -1.0f;
  }
  EXPECT_NEAR(double(upper) / n, 0.42074, 0.015);
  EXPECT_NEAR(double(lower) / n, 0.21186, 0.015);
}

TEST(ClippedNormal, GradientWithRespectToTheMeanMatchesFiniteDifferences) {
  const double std = 0.4;
  for (const Vec<float>& action : {vec2(0.3f, -0.7f), vec2(1.0f, -1.0f), vec2(-1.0f, 0.9f)}) {
    const Vec<float> mean = vec2(0.25f, -0.35f);
    Vec<float> grad;
    ClippedNormal::log_prob(mean, std, action, &grad);
    for (int j = 0; j < 2; ++j) {
      Vec<float> up = mean, down = mean;
      up(j) += 1e-3f, down(j) -= 1e-3f;
      const double fd =
          (ClippedNormal::log_prob(up, std, action) - ClippedNormal::log_prob(down, std, action)) /
          double(up(j) - down(j));
      EXPECT_NEAR(grad(j), fd, 2e-3 * std::max(1.0, std::abs(fd)))
          << "action " << action.transpose() << " dimension " << j;
    }
  }
}

TEST(StdSchedule, FallsFromStartToEndThenHolds) {
  StdSchedule s;
  s.start = 0.8, s.end = 0.08, s.episodes = 50;
  EXPECT_DOUBLE_EQ(s.at(0), 0.8);
  EXPECT_NEAR(s.at(25), std::sqrt(0.8 * 0.08), 1e-12);  // geometric midpoint
  EXPECT_DOUBLE_EQ(s.at(50), 0.08);
  EXPECT_DOUBLE_EQ(s.at(500), 0.08);
  for (int e = 1; e <= 50; ++e) EXPECT_LT(s.at(e), s.at(e - 1));
  s.exponential = false;
  EXPECT_NEAR(s.at(25), 0.44, 1e-12);
}

// A one-step task: the state's first tap carries a number c in {-0.5, 0.5}; the reward is
// -(a_0 - c)^2 - (a_1 + 0.3)^2. A policy that reads the state earns about -std^2 * 2.
PerceptionConfig small_config() {
  PerceptionConfig c;
  c.taps = 200;
  return c;
}

Mat<float> state_with(double c, Rng& rng) {
  Mat<float> w(200, 4);
  for (int t = 0; t < 4; ++t)
    for (int i = 0; i < 200; ++i)
      w(i, t) = float(c * std::cos(2 * M_PI * i / 200.0) + 0.05 * rng.normal());
  return w;
}

double train_bandit(PpoAgent& agent, int updates, uint64_t seed, std::vector<double>* curve) {
  Rng rng(seed);
  double last = 0;
  for (int u = 0; u < updates; ++u) {
    std::vector<Transition> rollout;
    double total = 0;
    for (int k = 0; k < 16; ++k) {
      const double c = (k % 2 == 0) ? 0.5 : -0.5;
      Transition t;
      t.window = state_with(c, rng);
      const ActionChoice choice = agent.act(t.window, 0.2, rng);
      t.action = choice.action;
      t.log_prob = choice.log_prob;
      t.value = choice.value;
      t.reward = -std::pow(choice.action(0) - c, 2) - std::pow(choice.action(1) + 0.3, 2);
      total += t.reward;
      std::vector<Transition> one = {t};
      finish_trajectory(one, 0.0, 0.99, 0.95);  // one-step episodes
      rollout.push_back(one[0]);
    }
    agent.update(rollout, 0.2, rng);
    last = total / 16;
    if (curve) curve->push_back(last);
  }
  return last;
}

TEST(PpoAgent, LearnsAStateDependentActionAndResumesBitIdentically) {
  PpoHyperParameters hp;
  hp.policy_lr = 3e-3, hp.value_lr = 3e-3, hp.epochs = 4, hp.minibatch = 8;
  const Standardisation<float> identity = Standardisation<float>::identity(200);
  PpoAgent agent(small_config(), identity, nullptr, "", hp, 11);
  std::vector<double> curve;
  train_bandit(agent, 60, 5, &curve);
  double early = 0, late = 0;
  for (int k = 0; k < 5; ++k)
    early += curve[size_t(k)] / 5, late += curve[curve.size() - 1 - size_t(k)] / 5;
  // Random initial means cost about 0.25 + 0.09 + noise; the optimum is -2 * 0.2^2 = -0.08.
  EXPECT_GT(late, early + 0.1) << "early " << early << " late " << late;
  EXPECT_GT(late, -0.16) << "late mean reward " << late;
  Rng probe(99);
  EXPECT_NEAR(agent.policy_mean(state_with(0.5, probe))(0), 0.5, 0.2);
  EXPECT_NEAR(agent.policy_mean(state_with(-0.5, probe))(0), -0.5, 0.2);

  // A checkpoint taken now continues exactly like the original.
  const nlohmann::json state = agent.state_to_json();
  PpoAgent copy(small_config(), identity, nullptr, "", hp, 12345);
  copy.state_from_json(state, "checkpoint");
  std::vector<double> a, b;
  train_bandit(agent, 3, 77, &a);
  train_bandit(copy, 3, 77, &b);
  EXPECT_EQ(a, b);
}

// The policy update's gradient, the whole chain (clipped surrogate -> clipped normal -> tanh ->
// policy head -> GRU -> encoder), against central differences of the same loss, in both
// train_perception modes. Float networks: step 2e-3, fourth-order differences, tolerance 3% with
// a floor of 1e-3 (float rounding of an O(1) loss is ~1e-7 / h; a larger step lets the ratio of
// the action on the bound, whose log-probability is steep in the mean, cross the clip edge).
// Old log-probabilities are the current ones shifted by up to +-0.05, so every ratio lies inside
// the clip range and the loss is smooth where it is differenced; one action sits on a bound (the
// censored tail's gradient).
void expect_policy_gradient_matches_finite_differences(bool train_perception) {
  PpoHyperParameters hp;
  hp.train_perception = train_perception;
  PerceptionConfig config;
  config.taps = 200;
  const Standardisation<float> identity = Standardisation<float>::identity(200);
  PpoAgent agent(config, identity, nullptr, "", hp, 5);
  // Means away from 0, so that the tanh's derivative (1 - mean^2 ~ 0.5) is part of what is checked.
  for (const NamedParameter<float>& p : agent.policy().head_parameters(PpoAgent::kPolicyHead))
    if (p.name == "policy.bias") p.param->value(0, 0) = 0.8f, p.param->value(1, 0) = -0.7f;
  Rng rng(21);
  std::vector<Transition> transitions(6);
  std::vector<double> advantages;
  for (size_t k = 0; k < transitions.size(); ++k) {
    Transition& t = transitions[k];
    t.window = state_with(k % 2 ? 0.5 : -0.5, rng);
    const ActionChoice choice = agent.act(t.window, 0.3, rng);
    t.action = choice.action;
    if (k == 0) t.action(0) = 1.0f;  // a clipped draw: the tail mass beyond the bound
    t.log_prob = ClippedNormal::log_prob(choice.mean, 0.3, t.action) + rng.uniform(-0.05, 0.05);
    advantages.push_back(rng.uniform(-1, 1));
  }
  std::vector<const Transition*> batch;
  for (const Transition& t : transitions) batch.push_back(&t);

  const NamedParameters<float> trainable = agent.policy_trainable();
  for (const NamedParameter<float>& p : trainable) p.param->zero_grad();
  agent.policy_loss(batch, advantages, 0.3, /*backward=*/true);
  auto loss = [&] { return agent.policy_loss(batch, advantages, 0.3, false).loss; };

  int checked = 0, perception_checked = 0;
  for (const NamedParameter<float>& p : trainable) {
    const bool perception = p.name.rfind("policy", 0) != 0;
    // Every entry of the head, a few of each perception tensor.
    const Eigen::Index stride = perception ? std::max<Eigen::Index>(1, p.param->size() / 3) : 1;
    for (Eigen::Index i = 0; i < p.param->size(); i += stride) {
      float* value = p.param->value.data() + i;
      const float saved = *value;
      auto at = [&](float offset) {
        *value = saved + offset;
        return loss();
      };
      const float h = 2e-3f;
      const double numeric = (-at(2 * h) + 8 * at(h) - 8 * at(-h) + at(-2 * h)) / (12 * double(h));
      *value = saved;
      const double analytic = p.param->grad.data()[i];
      EXPECT_NEAR(analytic, numeric,
                  0.03 * std::max({std::abs(analytic), std::abs(numeric), 1e-3 / 0.03}))
          << p.name << "[" << i << "]";
      ++checked, perception_checked += perception;
    }
  }
  EXPECT_GT(checked, 10);
  if (train_perception)
    EXPECT_GT(perception_checked, 5);
  else
    EXPECT_EQ(perception_checked, 0) << "frozen perception layers must not be trainable";
}

TEST(PpoAgent, PolicyGradientMatchesFiniteDifferencesThroughThePerceptionLayers) {
  expect_policy_gradient_matches_finite_differences(true);
}

TEST(PpoAgent, PolicyGradientMatchesFiniteDifferencesWithFrozenPerception) {
  expect_policy_gradient_matches_finite_differences(false);
}

// train_perception false: an update moves the heads and leaves every perception parameter of both
// networks exactly as it was.
TEST(PpoAgent, FrozenPerceptionLayersStayUnchangedByAnUpdate) {
  PpoHyperParameters hp;
  hp.train_perception = false;
  const Standardisation<float> identity = Standardisation<float>::identity(200);
  PpoAgent agent(small_config(), identity, nullptr, "", hp, 3);
  std::vector<RowMat<float>> before, heads_before;
  for (PerceptionNet<float>* net : {&agent.policy(), &agent.value_net()})
    for (const NamedParameter<float>& p : net->perception_parameters())
      before.push_back(p.param->value);
  for (const NamedParameter<float>& p : agent.policy().head_parameters(PpoAgent::kPolicyHead))
    heads_before.push_back(p.param->value);
  train_bandit(agent, 3, 8, nullptr);
  size_t k = 0;
  for (PerceptionNet<float>* net : {&agent.policy(), &agent.value_net()})
    for (const NamedParameter<float>& p : net->perception_parameters())
      EXPECT_TRUE(p.param->value == before[k++]) << p.name;
  k = 0;
  bool head_moved = false;
  for (const NamedParameter<float>& p : agent.policy().head_parameters(PpoAgent::kPolicyHead))
    head_moved = head_moved || !(p.param->value == heads_before[k++]);
  EXPECT_TRUE(head_moved) << "the policy head did not learn";
}

}  // namespace
}  // namespace learning
