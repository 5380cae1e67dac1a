// Losses and diagnostics. Every function returns the loss and, when asked, its gradient.
#pragma once

#include "learning/tensor.h"

namespace learning {

// Mean over the batch of cos(prediction_b, target_b) for (features, batch) matrices, with
// torch.nn.functional.cosine_similarity's guard: each norm is clamped to at least eps.
// Writes d(mean cosine)/d(prediction) and d(...)/d(target) where the pointers are not null.
template <typename T>
T mean_cosine(const Mat<T>& prediction, const Mat<T>& target, Mat<T>* d_prediction,
              Mat<T>* d_target, T eps = T(1e-8));

// Mean squared error over all entries (torch.nn.MSELoss(reduction="mean")), gradient optional.
template <typename T>
T mse(const Mat<T>& prediction, const Mat<T>& target, Mat<T>* d_prediction = nullptr);

// Collapse signal: the spread of the L2-normalised features across a batch,
// sqrt(d) * mean over features of the std over the batch of z_b / |z_b| (z: (d, batch)).
// About 1 for features spread over the sphere, 0 for a collapsed representation
// (SimSiam's std of normalised outputs, scaled by sqrt(d) so that healthy reads as 1).
template <typename T>
T collapse_signal(const Mat<T>& z);

}  // namespace learning
