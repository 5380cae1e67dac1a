// The self-supervised pretraining objective of docs/paper.md section 4:
//   L = -( mean_b cos(z_{t+1}, zhat_{t+1}) + mean_b cos(z_{t+2}, zhat_{t+2}) ),
// zhat_{t+k} = head{k}(h_t). Targets come from the online encoder through stop-gradient
// (default, SimSiam), from the online encoder with full gradient, or from an EMA copy of the
// encoder (SPR/BYOL; the EMA copy is updated by ema_update after each optimiser step).
#pragma once

#include "learning/perception_net.h"

namespace learning {

enum class TargetMode { kStopGradient, kFullGradient, kEma };
std::string to_string(TargetMode mode);
TargetMode target_mode_from_string(const std::string& name);

struct PretrainStats {
  double loss = 0;      // -(cosine1 + cosine2), in [-2, 2]
  double cosine1 = 0;   // mean cos(z_{t+1}, zhat_{t+1})
  double cosine2 = 0;   // mean cos(z_{t+2}, zhat_{t+2})
  double collapse = 0;  // collapse_signal of the targets (see losses.h)
  // The persistence forecast zhat_{t+k} = z_t (the window's last frame through the target
  // encoder): what the task scores without learning any dynamics. pretrain_evaluate only.
  double persistence1 = 0;  // mean cos(z_{t+1}, z_t)
  double persistence2 = 0;  // mean cos(z_{t+2}, z_t)
};

// Forward and backward of the pretraining loss on a batch with batch.future == number of
// prediction heads ("head1", "head2", ...). Accumulates gradients into the net (call zero_grad
// before, an optimiser step after). `ema_target` is required for TargetMode::kEma.
template <typename T>
PretrainStats pretrain_forward_backward(PerceptionNet<T>& net, const WindowBatch<T>& batch,
                                        TargetMode mode = TargetMode::kStopGradient,
                                        const SpatialEncoder<T>* ema_target = nullptr);

// The loss without gradients (validation), with the persistence forecast's cosines beside it.
// Does not touch the training caches.
template <typename T>
PretrainStats pretrain_evaluate(const PerceptionNet<T>& net, const WindowBatch<T>& batch,
                                TargetMode mode = TargetMode::kStopGradient,
                                const SpatialEncoder<T>* ema_target = nullptr);

// target <- decay * target + (1 - decay) * online, for every encoder tensor; the
// standardisation is copied.
template <typename T>
void ema_update(SpatialEncoder<T>& target, SpatialEncoder<T>& online, double decay);

}  // namespace learning
