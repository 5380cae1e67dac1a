// Proximal Policy Optimisation (Schulman et al. 2017) for the drag-reduction task of
// docs/paper.md section 6, in one place: hyper-parameters, the action distribution, GAE, the
// clipped surrogate, the value loss and the minibatch update. Nothing here knows about OpenFOAM: a
// state is a window of raw pressure frames (taps, w), an action a point of [-1, 1]^2, a reward a
// number.
//
//   policy network = perception layers (encoder + GRU) + one Linear "policy" head, tanh -> mean (2)
//   value network  = its own perception layers         + one Linear "value"  head -> V (1)
//
// The action is drawn from a normal distribution with the mean from the policy network and a
// standard deviation that follows a schedule over the episodes (not learned), then clipped into
// [-1, 1]. The log-probability is that of the clipped ("censored") normal: an action on a bound
// carries the probability mass of the whole tail beyond it. The mean itself is kept inside the
// range by a tanh: a mean far beyond a bound would clip every draw to the bound, and the policy
// would stop learning (every action alike, no advantage, no gradient).
//
// Episodes are consecutive stretches of one continuing simulation, so the end of an episode is a
// time limit, not a terminal state: GAE bootstraps from the value of the state after the last
// action.
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "learning/adam.h"
#include "learning/perception_net.h"
#include "learning/rng.h"
#include "learning/tensor.h"
#include "learning/window_batch.h"

namespace learning {

// ---- Hyper-parameters (the paper's values where it gives them) ----
struct PpoHyperParameters {
  double gamma = 0.99;       // discount per action
  double gae_lambda = 0.95;  // GAE lambda
  double clip = 0.2;         // surrogate clipping epsilon
  int epochs = 10;           // passes over each rollout per update
  int minibatch = 10;        // transitions per gradient step (<= 0: the whole rollout)
  bool normalise_advantages = true;
  double policy_lr = 1e-4;  // paper
  double value_lr = 1e-3;   // paper
  double max_grad_norm = 0.5;
  // The KL guard: after every policy step the approx KL of the whole rollout against the policy
  // that collected it is measured; a step that takes it past 1.5 x this is undone (parameters and
  // optimiser state) and the policy's update ends there. 0 = off (every epoch runs). Keeps the
  // trust region when a small rollout would otherwise be fitted many times over, which matters
  // more as the action std falls: the same step moves the policy further in KL.
  double target_kl = 0.0;
  // The value net's own passes over the rollout, after the policy's (0: it steps beside the
  // policy on the same minibatches, every epoch, as before the guard existed).
  int value_epochs = 0;
  // true: the perception layers are fine-tuned by PPO (the paper's sensitivity maps change
  // during RL, so they were trained); false: frozen, only the Linear heads learn.
  bool train_perception = true;
};

// ---- The action distribution: a normal clipped into [-1, 1] per dimension ----
struct ClippedNormal {
  // log-probability of `action` (already in [-1, 1]; a value on a bound is a clipped draw) under
  // N(mean, std^2) clipped to [-1, 1], summed over dimensions; and d/d mean per dimension.
  static double log_prob(const Vec<float>& mean, double std, const Vec<float>& action,
                         Vec<float>* d_mean = nullptr);
  // mean + std * N(0, 1), clipped into [-1, 1].
  static Vec<float> sample(const Vec<float>& mean, double std, Rng& rng);
};

// Standard deviation of the action distribution after `episode` completed episodes: from
// `start` to `end` over `episodes` episodes (exponential = geometric interpolation, linear =
// straight line), then held at `end`.
struct StdSchedule {
  double start = 0.5;
  double end = 0.05;
  int episodes = 100;
  bool exponential = true;
  double at(int episode) const;
};

// ---- Advantages ----
struct Advantages {
  std::vector<double> advantages, returns;
};
// GAE over one trajectory of T transitions: delta_t = r_t + gamma V_{t+1} - V_t,
// A_t = delta_t + gamma lambda A_{t+1}, V_T = bootstrap_value; returns = A + V.
Advantages compute_gae(const std::vector<double>& rewards, const std::vector<double>& values,
                       double bootstrap_value, double gamma, double lambda);
// (x - mean) / (std + 1e-8), std the population standard deviation (CleanRL's normalisation).
std::vector<double> normalise(const std::vector<double>& x);

// ---- Losses ----
struct SurrogateLoss {
  double loss = 0;             // mean over the batch of max(-A r, -A clip(r, 1-e, 1+e))
  std::vector<double> d_logp;  // d loss / d new log-probability, per transition
  double clip_fraction = 0;    // share of transitions with |r - 1| > e
  double approx_kl = 0;        // mean of (r - 1) - log r, an unbiased estimate of KL(old||new)
};
SurrogateLoss clipped_surrogate(const std::vector<double>& new_logp,
                                const std::vector<double>& old_logp,
                                const std::vector<double>& advantages, double clip);

// 0.5 mean (V - R)^2 and d/dV.
double value_loss(const std::vector<double>& values, const std::vector<double>& returns,
                  std::vector<double>* d_values);

// ---- Rollouts and the agent ----
struct Transition {
  Mat<float> window;  // state: raw pressures (taps, w), oldest frame first
  Vec<float> action;  // in [-1, 1]^2, as executed
  int step = 0;       // index of the action in its episode (diagnostics: advantage vs step)
  double log_prob = 0, value = 0, reward = 0;
  double advantage = 0, ret = 0;  // filled by finish_trajectory
};

// Fills advantage and ret of the transitions of one trajectory (the caller normalises across the
// merged rollout inside update()).
void finish_trajectory(std::vector<Transition>& trajectory, double bootstrap_value, double gamma,
                       double lambda);

struct ActionChoice {
  Vec<float> mean;    // policy mean
  Vec<float> action;  // clipped draw
  double log_prob = 0;
  double value = 0;
};

struct UpdateStats {
  double policy_loss = 0, value_loss = 0;
  // Of the whole rollout under the updated policy against the one that collected it: the
  // approx KL and the clip fraction after the update, and the KL after each epoch.
  double approx_kl = 0, clip_fraction = 0;
  std::vector<double> approx_kl_epochs;
  // The mean over the policy's steps of the KL its minibatch measured before the step (what the
  // campaigns' logs called approx_kl: smaller than the update's own KL).
  double approx_kl_before_steps = 0;
  int policy_steps = 0;     // policy steps kept
  bool kl_stopped = false;  // the guard undid a step and ended the policy's update
  double policy_grad_norm = 0, value_grad_norm = 0;
  int gradient_steps = 0;
  int epochs = 0;  // epochs run (fewer than hp.epochs when KL early stopping ended the update)
  // Of the rollout as collected: 1 - Var(returns - values) / Var(returns) (1 = the value net
  // predicts the returns, <= 0 = no better than their mean), and the Pearson correlation of the
  // advantages with the step index (near +-1: the advantages rank steps, not actions).
  double explained_variance = 0, advantage_step_correlation = 0;
};

// 1 - Var(target - prediction) / Var(target); 0 where the target has no variance.
double explained_variance(const std::vector<double>& prediction, const std::vector<double>& target);
// Pearson correlation of x and y; 0 where either has no variance.
double correlation(const std::vector<double>& x, const std::vector<double>& y);

// The mean action of a policy network (its "policy" head, tanh) for one window: what the agent
// draws around in training and acts by in evaluation.
Vec<float> policy_mean(const PerceptionNet<float>& policy, const Mat<float>& window);

class PpoAgent {
 public:
  static constexpr const char* kPolicyHead = "policy";
  static constexpr const char* kValueHead = "value";
  static constexpr int kActionSize = 2;

  // Both networks with the perception layers of `config` (its pretraining heads are dropped),
  // initialised from `seed`; then, for the pretrained agent, encoder + GRU of both taken from
  // the state_dict `pretrained` (a `driver pretrain` encoder file, named `source` in errors).
  // The input standardisation is given (the same for pretrained and baseline agents).
  PpoAgent(const PerceptionConfig& config, const Standardisation<float>& standardisation,
           const nlohmann::json* pretrained, const std::string& source,
           const PpoHyperParameters& hp, uint64_t seed);

  ActionChoice act(const Mat<float>& window, double std, Rng& rng) const;
  double value(const Mat<float>& window) const;
  Vec<float> policy_mean(const Mat<float>& window) const;

  // `epochs` passes over the merged rollout (advantages normalised over it), minibatches in an
  // order drawn from rng.
  UpdateStats update(const std::vector<Transition>& rollout, double std, Rng& rng);

  // The clipped surrogate of `batch` under the current policy (advantages given per transition,
  // already normalised) and, with `backward`, its gradient accumulated into the grads of the
  // policy's trainable parameters (the head; with train_perception the perception layers too):
  // surrogate -> clipped normal -> tanh -> head -> perception, the chain update() steps on.
  SurrogateLoss policy_loss(const std::vector<const Transition*>& batch,
                            const std::vector<double>& advantages, double std, bool backward);
  // The trainable parameters of the policy network, in the optimiser's order.
  NamedParameters<float> policy_trainable() { return trainable(*policy_, kPolicyHead); }

  PerceptionNet<float>& policy() { return *policy_; }
  PerceptionNet<float>& value_net() { return *value_; }

  // Networks and optimiser states, exactly (checkpoints resume bit-identically).
  nlohmann::json state_to_json();
  void state_from_json(const nlohmann::json& j, const std::string& source);

 private:
  NamedParameters<float> trainable(PerceptionNet<float>& net, const char* head);
  // policy_loss on windows already stacked (update() stacks each minibatch once, for both nets).
  SurrogateLoss policy_loss(const std::vector<const Transition*>& batch,
                            const WindowBatch<float>& input, const std::vector<double>& advantages,
                            double std, bool backward);
  PpoHyperParameters hp_;
  std::unique_ptr<PerceptionNet<float>> policy_, value_;
  std::unique_ptr<Adam<float>> policy_adam_, value_adam_;
};

}  // namespace learning
