// Gradients of the dynamic feature h_t with respect to the raw input pressures (docs/paper.md
// section 7).
#pragma once

#include <vector>

#include "learning/perception_net.h"

namespace learning {

// Jacobian d h_t / d p of one window: window_frames (taps, w) raw pressures ->
// (hidden, w * taps), entry (j, tau * taps + i) = d h_j / d p_{tau, i}. Runs one batched
// backward with the identity as dL/dh (one window copy per component of h). Parameter
// gradients of the net are left as they were.
template <typename T>
Mat<T> input_jacobian(PerceptionNet<T>& net, const Mat<T>& window_frames);

// S_i = mean over windows of sum_tau || d h_t / d p_{tau, i} ||_2 (the Frobenius norm of the
// hidden-size vector), normalised to max 1. Windows: starts in a (taps, T) series, w frames each.
template <typename T>
Vec<T> sensitivity_map(PerceptionNet<T>& net, const Mat<T>& series, const std::vector<int>& starts,
                       int window);

}  // namespace learning
