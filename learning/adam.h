// Adam with PyTorch's semantics (torch.optim.Adam, single-tensor path, amsgrad off):
//   g = grad + weight_decay * p                      (L2 decay; AdamW-style decoupled optional)
//   m = beta1 m + (1 - beta1) g;   v = beta2 v + (1 - beta2) g^2
//   p -= (lr / (1 - beta1^t)) * m / (sqrt(v) / sqrt(1 - beta2^t) + eps)
// in the parameters' scalar type, with the same operation order as PyTorch. Learning rate and
// weight decay are per parameter group. The optimiser state serialises exactly (JSON numbers
// written with round-trip precision), keyed by parameter name.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "learning/tensor.h"

namespace learning {

template <typename T>
struct ParamGroup {
  NamedParameters<T> params;
  double lr = 1e-3;
  double weight_decay = 0.0;
};

struct AdamOptions {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  bool decoupled_weight_decay = false;  // true: AdamW's p *= 1 - lr * weight_decay
};

template <typename T>
class Adam {
 public:
  explicit Adam(std::vector<ParamGroup<T>> groups, AdamOptions options = {});

  // One update of every parameter from its accumulated gradient.
  void step();
  void zero_grad();

  double lr(size_t group) const { return groups_.at(group).lr; }
  void set_lr(size_t group, double lr) { groups_.at(group).lr = lr; }
  // All parameters of all groups, in order.
  NamedParameters<T> parameters() const;
  const AdamOptions& options() const { return options_; }

  // The parameters' values and the moments, to undo a step exactly (PPO's KL guard).
  struct Snapshot;
  Snapshot snapshot() const;
  void restore(const Snapshot& snapshot);

  // Exact state for checkpoints: per-group lr / weight decay, per-parameter step, m and v.
  nlohmann::json state_to_json() const;
  // Restores a state written by state_to_json for the same parameter names and shapes; throws
  // naming the first tensor that does not match.
  void state_from_json(const nlohmann::json& state);

 private:
  struct Moments {
    int64_t step = 0;
    RowMat<T> m, v;
  };
  std::vector<ParamGroup<T>> groups_;
  std::vector<std::vector<Moments>> moments_;  // [group][param]
  AdamOptions options_;

 public:
  struct Snapshot {
    std::vector<RowMat<T>> values;              // every parameter's, in parameters() order
    std::vector<std::vector<Moments>> moments;  // [group][param]
  };
};

// Scales all gradients so that their global L2 norm is at most max_norm, as
// torch.nn.utils.clip_grad_norm_ (coefficient max_norm / (norm + 1e-6), capped at 1).
// Returns the norm before clipping.
template <typename T>
double clip_grad_norm(const NamedParameters<T>& params, double max_norm);

}  // namespace learning
