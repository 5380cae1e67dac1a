// Finite-difference helpers for the gradient tests (double precision).
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>

#include "learning/rng.h"
#include "learning/tensor.h"

namespace learning::testing {

using Matd = Mat<double>;

inline Matd random_matrix(Eigen::Index rows, Eigen::Index cols, Rng& rng, double scale = 1.0) {
  Matd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-scale, scale);
  return m;
}

// Relative error with a floor, so that entries whose gradient is ~0 compare absolutely
// (|difference| < 1e-10 there, about the rounding noise of the finite difference).
inline double relative_error(double analytic, double numeric) {
  const double scale = std::max({std::abs(analytic), std::abs(numeric), 1e-4});
  return std::abs(analytic - numeric) / scale;
}

// Fourth-order central difference of `loss` with respect to *value (the value is restored):
// (-f(+2h) + 8 f(+h) - 8 f(-h) + f(-2h)) / 12h, truncation O(h^4), rounding ~1e-16 / h.
inline double numeric_derivative(double* value, const std::function<double()>& loss,
                                 double step = 1e-5) {
  const double saved = *value;
  auto at = [&](double offset) {
    *value = saved + offset;
    return loss();
  };
  const double d = (-at(2 * step) + 8 * at(step) - 8 * at(-step) + at(-2 * step)) / (12 * step);
  *value = saved;
  return d;
}

// Checks `samples` entries of `values` (spread over the tensor, always including the first and
// last) against their analytic gradients `grads`.
//
// ReLU makes the loss piecewise smooth: a bias moves every position of its channel, and an entry
// whose difference stencil straddles a kink gives a meaningless difference. Such entries are
// recognised (the differences at step h and h/4 disagree by more than their rounding noise,
// 2e-6 relative) and replaced by another sample, so that `samples` smooth entries are checked.
// With thousands of positions per channel a bias sits near some kink fairly often; at most
// 2 * samples + 2 draws may be skipped before the check fails.
inline void check_entries(double* values, const double* grads, Eigen::Index size, int samples,
                          const std::function<double()>& loss, Rng& rng, const std::string& what) {
  int checked = 0, skipped = 0;
  const int max_skipped = 2 * samples + 2;
  for (int s = 0; checked < samples && checked < size && skipped <= max_skipped; ++s) {
    const Eigen::Index i = s == 0   ? 0
                           : s == 1 ? size - 1
                                    : static_cast<Eigen::Index>(rng.below(size));
    const double coarse = numeric_derivative(values + i, loss, 1e-5);
    const double fine = numeric_derivative(values + i, loss, 2.5e-6);
    if (relative_error(coarse, fine) > 2e-6) {
      ++skipped;
      continue;
    }
    EXPECT_LT(relative_error(grads[i], coarse), 1e-6)
        << what << "[" << i << "]: analytic " << grads[i] << ", numeric " << coarse;
    ++checked;
  }
  EXPECT_LE(skipped, max_skipped) << what << ": too many samples at ReLU kinks";
  EXPECT_GE(checked, std::min<Eigen::Index>(samples, size)) << what;
}

// sum(y .* weights): a scalar loss whose dL/dy is `weights`.
inline double weighted_sum(const Matd& y, const Matd& weights) {
  return (y.array() * weights.array()).sum();
}

}  // namespace learning::testing
