// PyTorch's default initialisation, drawn from our own Rng (so: the same distributions as
// PyTorch, deterministic from a seed, but not the same numbers as torch.manual_seed).
//   Conv1d / Linear weight: kaiming_uniform_(a = sqrt(5))  ==  U(-1/sqrt(fan_in), 1/sqrt(fan_in))
//   Conv1d / Linear bias:   U(-1/sqrt(fan_in), 1/sqrt(fan_in))
//   GRU (all four tensors): U(-1/sqrt(hidden), 1/sqrt(hidden))
#pragma once

#include <cmath>

#include "learning/rng.h"
#include "learning/tensor.h"

namespace learning {

// Fill a parameter with U(-bound, bound), in PyTorch's memory order.
template <typename T>
void init_uniform(Parameter<T>& p, double bound, Rng& rng) {
  T* data = p.value.data();
  for (Eigen::Index i = 0; i < p.value.size(); ++i)
    data[i] = static_cast<T>(rng.uniform(-bound, bound));
}

// kaiming_uniform_(a = sqrt(5)): gain = sqrt(2 / (1 + a^2)) = sqrt(1/3),
// bound = gain * sqrt(3 / fan_in) = 1 / sqrt(fan_in).
template <typename T>
void init_kaiming_uniform_sqrt5(Parameter<T>& weight, int fan_in, Rng& rng) {
  init_uniform(weight, 1.0 / std::sqrt(static_cast<double>(fan_in)), rng);
}

}  // namespace learning
