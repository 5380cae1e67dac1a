#include "learning/ppo.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <stdexcept>

#include "learning/state_dict.h"
#include "learning/window_batch.h"

namespace learning {

namespace {

constexpr double kLogSqrt2Pi = 0.91893853320467274178;  // log sqrt(2 pi)

// log of the standard normal upper tail Q(z) = P(Z > z), accurate far into the tail.
double log_upper_tail(double z) { return std::log(0.5 * std::erfc(z / std::sqrt(2.0))); }

}  // namespace

// ---- ClippedNormal ----------------------------------------------------------------------------

double ClippedNormal::log_prob(const Vec<float>& mean, double std, const Vec<float>& action,
                               Vec<float>* d_mean) {
  if (!(std > 0)) throw std::invalid_argument("ClippedNormal: std must be > 0");
  double total = 0;
  if (d_mean) d_mean->resize(mean.size());
  for (Eigen::Index j = 0; j < mean.size(); ++j) {
    const double mu = mean(j), a = action(j);
    double lp, grad;
    if (a >= 1.0) {
      // P(u >= 1) = Q((1 - mu) / std); d log Q(z) / d mu = phi(z) / (std Q(z)).
      const double z = (1.0 - mu) / std;
      lp = log_upper_tail(z);
      grad = std::exp(-0.5 * z * z - kLogSqrt2Pi - lp) / std;
    } else if (a <= -1.0) {
      // P(u <= -1) = Q((mu + 1) / std); d/d mu = -phi(z) / (std Q(z)).
      const double z = (mu + 1.0) / std;
      lp = log_upper_tail(z);
      grad = -std::exp(-0.5 * z * z - kLogSqrt2Pi - lp) / std;
    } else {
      const double z = (a - mu) / std;
      lp = -0.5 * z * z - std::log(std) - kLogSqrt2Pi;
      grad = z / std;
    }
    total += lp;
    if (d_mean) (*d_mean)(j) = static_cast<float>(grad);
  }
  return total;
}

Vec<float> ClippedNormal::sample(const Vec<float>& mean, double std, Rng& rng) {
  Vec<float> out(mean.size());
  for (Eigen::Index j = 0; j < mean.size(); ++j)
    out(j) = static_cast<float>(std::clamp(mean(j) + std * rng.normal(), -1.0, 1.0));
  return out;
}

double StdSchedule::at(int episode) const {
  if (episodes <= 0 || episode >= episodes) return end;
  const double f = std::max(0, episode) / static_cast<double>(episodes);
  return exponential ? start * std::pow(end / start, f) : start + (end - start) * f;
}

// ---- Advantages ---------------------------------------------------------------------------------

Advantages compute_gae(const std::vector<double>& rewards, const std::vector<double>& values,
                       double bootstrap_value, double gamma, double lambda) {
  if (rewards.size() != values.size())
    throw std::invalid_argument("compute_gae: rewards and values differ in length");
  const size_t n = rewards.size();
  Advantages out;
  out.advantages.assign(n, 0.0);
  out.returns.assign(n, 0.0);
  double next_advantage = 0, next_value = bootstrap_value;
  for (size_t k = n; k-- > 0;) {
    const double delta = rewards[k] + gamma * next_value - values[k];
    next_advantage = delta + gamma * lambda * next_advantage;
    out.advantages[k] = next_advantage;
    out.returns[k] = next_advantage + values[k];
    next_value = values[k];
  }
  return out;
}

std::vector<double> normalise(const std::vector<double>& x) {
  if (x.empty()) return x;
  const double mean = std::accumulate(x.begin(), x.end(), 0.0) / double(x.size());
  double var = 0;
  for (double v : x) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / double(x.size()));
  std::vector<double> out(x.size());
  for (size_t k = 0; k < x.size(); ++k) out[k] = (x[k] - mean) / (sd + 1e-8);
  return out;
}

double explained_variance(const std::vector<double>& prediction,
                          const std::vector<double>& target) {
  if (prediction.size() != target.size() || target.empty()) return 0.0;
  auto variance = [](const std::vector<double>& x) {
    const double mean = std::accumulate(x.begin(), x.end(), 0.0) / double(x.size());
    double v = 0;
    for (double e : x) v += (e - mean) * (e - mean);
    return v / double(x.size());
  };
  std::vector<double> residual(target.size());
  for (size_t k = 0; k < target.size(); ++k) residual[k] = target[k] - prediction[k];
  const double total = variance(target);
  return total > 0 ? 1.0 - variance(residual) / total : 0.0;
}

double correlation(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size() || x.size() < 2) return 0.0;
  const double n = double(x.size());
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / n;
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t k = 0; k < x.size(); ++k) {
    sxy += (x[k] - mx) * (y[k] - my), sxx += (x[k] - mx) * (x[k] - mx);
    syy += (y[k] - my) * (y[k] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0.0;
}

// ---- Losses -------------------------------------------------------------------------------------

SurrogateLoss clipped_surrogate(const std::vector<double>& new_logp,
                                const std::vector<double>& old_logp,
                                const std::vector<double>& advantages, double clip) {
  const size_t n = new_logp.size();
  if (old_logp.size() != n || advantages.size() != n)
    throw std::invalid_argument("clipped_surrogate: inputs differ in length");
  SurrogateLoss out;
  out.d_logp.assign(n, 0.0);
  if (n == 0) return out;
  for (size_t k = 0; k < n; ++k) {
    const double log_ratio = new_logp[k] - old_logp[k];
    const double ratio = std::exp(log_ratio);
    const double a = advantages[k];
    const double unclipped = -a * ratio;
    const double clipped = -a * std::clamp(ratio, 1.0 - clip, 1.0 + clip);
    out.loss += std::max(unclipped, clipped);
    // The gradient flows only through the unclipped term, and only where it is the maximum
    // (the clipped term is constant outside [1-e, 1+e] and equal to it inside).
    if (unclipped >= clipped) out.d_logp[k] = -a * ratio / double(n);
    if (std::abs(ratio - 1.0) > clip) out.clip_fraction += 1;
    out.approx_kl += (ratio - 1.0) - log_ratio;
  }
  out.loss /= double(n);
  out.clip_fraction /= double(n);
  out.approx_kl /= double(n);
  return out;
}

double value_loss(const std::vector<double>& values, const std::vector<double>& returns,
                  std::vector<double>* d_values) {
  const size_t n = values.size();
  if (returns.size() != n) throw std::invalid_argument("value_loss: inputs differ in length");
  double loss = 0;
  if (d_values) d_values->assign(n, 0.0);
  for (size_t k = 0; k < n; ++k) {
    const double e = values[k] - returns[k];
    loss += 0.5 * e * e;
    if (d_values) (*d_values)[k] = e / double(n);
  }
  return n ? loss / double(n) : 0.0;
}

void finish_trajectory(std::vector<Transition>& trajectory, double bootstrap_value, double gamma,
                       double lambda) {
  std::vector<double> rewards, values;
  for (const Transition& t : trajectory) rewards.push_back(t.reward), values.push_back(t.value);
  const Advantages a = compute_gae(rewards, values, bootstrap_value, gamma, lambda);
  for (size_t k = 0; k < trajectory.size(); ++k) {
    trajectory[k].advantage = a.advantages[k];
    trajectory[k].ret = a.returns[k];
  }
}

// ---- PpoAgent -----------------------------------------------------------------------------------

PpoAgent::PpoAgent(const PerceptionConfig& config, const Standardisation<float>& standardisation,
                   const nlohmann::json* pretrained, const std::string& source,
                   const PpoHyperParameters& hp, uint64_t seed)
    : hp_(hp) {
  PerceptionConfig layers = config;
  layers.heads.clear();
  // Different streams for the two networks: their random layers should not start identical.
  policy_ = std::make_unique<PerceptionNet<float>>(layers, seed);
  value_ = std::make_unique<PerceptionNet<float>>(layers, seed ^ 0x9E3779B97F4A7C15ULL);
  policy_->add_head({kPolicyHead, {kActionSize}, Activation::kReLU}, seed + 1);
  value_->add_head({kValueHead, {1}, Activation::kReLU}, seed + 2);
  for (PerceptionNet<float>* net : {policy_.get(), value_.get()}) {
    if (pretrained) {
      LoadOptions options;
      options.only = {"encoder", "gru"};
      options.standardisation = false;
      load_net_json(*pretrained, *net, source, options);
    }
    net->encoder.standardisation = standardisation;
  }
  policy_adam_ = std::make_unique<Adam<float>>(
      std::vector<ParamGroup<float>>{{trainable(*policy_, kPolicyHead), hp_.policy_lr, 0.0}});
  value_adam_ = std::make_unique<Adam<float>>(
      std::vector<ParamGroup<float>>{{trainable(*value_, kValueHead), hp_.value_lr, 0.0}});
}

NamedParameters<float> PpoAgent::trainable(PerceptionNet<float>& net, const char* head) {
  NamedParameters<float> params;
  if (hp_.train_perception) params = net.perception_parameters();
  for (auto& p : net.head_parameters(head)) params.push_back(p);
  return params;
}

Vec<float> policy_mean(const PerceptionNet<float>& policy, const Mat<float>& window) {
  const WindowBatch<float> batch = stack_windows<float>({window});
  return policy.head_infer(PpoAgent::kPolicyHead, policy.hidden_infer(batch)).col(0).array().tanh();
}

Vec<float> PpoAgent::policy_mean(const Mat<float>& window) const {
  return learning::policy_mean(*policy_, window);
}

double PpoAgent::value(const Mat<float>& window) const {
  const WindowBatch<float> batch = stack_windows<float>({window});
  return value_->head_infer(kValueHead, value_->hidden_infer(batch))(0, 0);
}

ActionChoice PpoAgent::act(const Mat<float>& window, double std, Rng& rng) const {
  ActionChoice out;
  out.mean = policy_mean(window);
  out.action = ClippedNormal::sample(out.mean, std, rng);
  out.log_prob = ClippedNormal::log_prob(out.mean, std, out.action);
  out.value = value(window);
  return out;
}

UpdateStats PpoAgent::update(const std::vector<Transition>& rollout, double std, Rng& rng) {
  UpdateStats stats;
  const int n = static_cast<int>(rollout.size());
  if (n == 0) return stats;
  std::vector<double> advantages(rollout.size()), values(rollout.size()),
      returns_all(rollout.size()), steps(rollout.size());
  for (size_t k = 0; k < rollout.size(); ++k) {
    advantages[k] = rollout[k].advantage, values[k] = rollout[k].value;
    returns_all[k] = rollout[k].ret, steps[k] = rollout[k].step;
  }
  stats.explained_variance = explained_variance(values, returns_all);
  stats.advantage_step_correlation = correlation(advantages, steps);
  if (hp_.normalise_advantages && n > 1) advantages = normalise(advantages);
  const int minibatch = hp_.minibatch > 0 ? std::min(hp_.minibatch, n) : n;
  const double inf = std::numeric_limits<double>::infinity();
  const double max_norm = hp_.max_grad_norm > 0 ? hp_.max_grad_norm : inf;

  // The whole rollout, stacked once: the KL of the policy is measured on all of it.
  std::vector<const Transition*> everyone;
  std::vector<Mat<float>> every_window;
  for (const Transition& t : rollout) everyone.push_back(&t), every_window.push_back(t.window);
  const WindowBatch<float> whole = stack_windows(every_window);
  const auto whole_rollout = [&] {
    return policy_loss(everyone, whole, advantages, std, /*backward=*/false);
  };
  const bool guard = hp_.target_kl > 0;
  const bool value_beside_policy = hp_.value_epochs <= 0;

  std::vector<int> order(rollout.size());
  // Minibatches of `order` (a fresh shuffle per epoch, with the module's own generator).
  const auto shuffle = [&] {
    std::iota(order.begin(), order.end(), 0);
    for (int k = n - 1; k > 0; --k)  // Fisher-Yates
      std::swap(order[size_t(k)], order[size_t(rng.below(uint64_t(k) + 1))]);
  };
  struct Minibatch {
    std::vector<const Transition*> members;
    std::vector<double> advantages, returns;
    WindowBatch<float> input;
  };
  const auto minibatch_at = [&](int first) {
    Minibatch mb;
    std::vector<Mat<float>> windows;
    for (int i = first; i < first + minibatch; ++i) {
      const Transition& t = rollout[size_t(order[size_t(i)])];
      mb.members.push_back(&t);
      windows.push_back(t.window);
      mb.advantages.push_back(advantages[size_t(order[size_t(i)])]);
      mb.returns.push_back(t.ret);
    }
    mb.input = stack_windows(windows);
    return mb;
  };
  int value_steps = 0;
  // Value: regression on the GAE returns.
  const auto value_step = [&](const Minibatch& mb) {
    const int B = mb.input.batch;
    value_adam_->zero_grad();
    const Mat<float> hv =
        hp_.train_perception ? value_->hidden(mb.input) : value_->hidden_infer(mb.input);
    const Mat<float> v = value_->head(kValueHead, hv);
    std::vector<double> predicted(static_cast<size_t>(B)), d_values;
    for (int b = 0; b < B; ++b) predicted[size_t(b)] = v(0, b);
    stats.value_loss += value_loss(predicted, mb.returns, &d_values);
    Mat<float> dv(1, B);
    for (int b = 0; b < B; ++b) dv(0, b) = static_cast<float>(d_values[size_t(b)]);
    const Mat<float> dhv = value_->head_backward(kValueHead, dv);
    if (hp_.train_perception) value_->hidden_backward(dhv);
    stats.value_grad_norm += clip_grad_norm(value_adam_->parameters(), max_norm);
    value_adam_->step();
    value_->clear_cache();
    ++value_steps;
  };

  for (int epoch = 0; epoch < hp_.epochs; ++epoch) {
    if (stats.kl_stopped && !value_beside_policy) break;
    shuffle();
    for (int first = 0; first + minibatch <= n; first += minibatch) {
      const Minibatch mb = minibatch_at(first);
      if (!stats.kl_stopped) {
        // Policy: clipped surrogate on the log-probability of the executed actions.
        std::optional<Adam<float>::Snapshot> before;
        if (guard) before = policy_adam_->snapshot();
        policy_adam_->zero_grad();
        const SurrogateLoss surrogate =
            policy_loss(mb.members, mb.input, mb.advantages, std, /*backward=*/true);
        const double grad_norm = clip_grad_norm(policy_adam_->parameters(), max_norm);
        policy_adam_->step();
        if (guard && whole_rollout().approx_kl > 1.5 * hp_.target_kl) {
          policy_adam_->restore(*before);
          stats.kl_stopped = true;
        } else {
          stats.policy_loss += surrogate.loss;
          stats.approx_kl_before_steps += surrogate.approx_kl;
          stats.policy_grad_norm += grad_norm;
          ++stats.policy_steps;
        }
      }
      if (value_beside_policy) value_step(mb);
      ++stats.gradient_steps;
    }
    ++stats.epochs;
    stats.approx_kl_epochs.push_back(whole_rollout().approx_kl);
  }
  for (int epoch = 0; !value_beside_policy && epoch < hp_.value_epochs; ++epoch) {
    shuffle();
    for (int first = 0; first + minibatch <= n; first += minibatch) value_step(minibatch_at(first));
  }
  const SurrogateLoss after = whole_rollout();
  stats.approx_kl = after.approx_kl;
  stats.clip_fraction = after.clip_fraction;
  if (stats.policy_steps > 0) {
    const double s = stats.policy_steps;
    stats.policy_loss /= s, stats.approx_kl_before_steps /= s, stats.policy_grad_norm /= s;
  }
  if (value_steps > 0) stats.value_loss /= value_steps, stats.value_grad_norm /= value_steps;
  return stats;
}

SurrogateLoss PpoAgent::policy_loss(const std::vector<const Transition*>& batch,
                                    const std::vector<double>& advantages, double std,
                                    bool backward) {
  std::vector<Mat<float>> windows;
  for (const Transition* t : batch) windows.push_back(t->window);
  return policy_loss(batch, stack_windows(windows), advantages, std, backward);
}

SurrogateLoss PpoAgent::policy_loss(const std::vector<const Transition*>& batch,
                                    const WindowBatch<float>& input,
                                    const std::vector<double>& advantages, double std,
                                    bool backward) {
  std::vector<double> old_logp;
  for (const Transition* t : batch) old_logp.push_back(t->log_prob);
  const int B = input.batch;
  const bool through_perception = backward && hp_.train_perception;
  const Mat<float> h = through_perception ? policy_->hidden(input) : policy_->hidden_infer(input);
  const Mat<float> mean = backward ? policy_->head(kPolicyHead, h).array().tanh().matrix()
                                   : policy_->head_infer(kPolicyHead, h).array().tanh().matrix();
  std::vector<double> new_logp(static_cast<size_t>(B));
  std::vector<Vec<float>> d_mean(static_cast<size_t>(B));
  for (int b = 0; b < B; ++b)
    new_logp[size_t(b)] =
        ClippedNormal::log_prob(mean.col(b), std, batch[size_t(b)]->action, &d_mean[size_t(b)]);
  const SurrogateLoss surrogate = clipped_surrogate(new_logp, old_logp, advantages, hp_.clip);
  if (backward) {
    Mat<float> d_mean_batch(mean.rows(), B);
    for (int b = 0; b < B; ++b)
      d_mean_batch.col(b) = d_mean[size_t(b)] * static_cast<float>(surrogate.d_logp[size_t(b)]);
    // Through the tanh that keeps the mean inside the action range.
    const Mat<float> d_head = (d_mean_batch.array() * (1.0f - mean.array().square())).matrix();
    const Mat<float> dh = policy_->head_backward(kPolicyHead, d_head);
    if (hp_.train_perception) policy_->hidden_backward(dh);
    policy_->clear_cache();
  }
  return surrogate;
}

nlohmann::json PpoAgent::state_to_json() {
  return {{"policy", net_to_json(*policy_)},
          {"value", net_to_json(*value_)},
          {"policy_adam", policy_adam_->state_to_json()},
          {"value_adam", value_adam_->state_to_json()}};
}

void PpoAgent::state_from_json(const nlohmann::json& j, const std::string& source) {
  load_net_json(j.at("policy"), *policy_, source + " (policy)");
  load_net_json(j.at("value"), *value_, source + " (value)");
  policy_adam_->state_from_json(j.at("policy_adam"));
  value_adam_->state_from_json(j.at("value_adam"));
}

}  // namespace learning
