// A diagonal Gaussian with a given (scheduled, not learned) standard deviation: what the PPO
// policy needs. Means and actions are (action_dim, batch) matrices, std a vector (action_dim).
#pragma once

#include <cmath>

#include "learning/rng.h"
#include "learning/tensor.h"

namespace learning {

template <typename T>
struct DiagonalGaussian {
  // log N(action; mean, diag(std^2)) per column: (1, batch).
  static Mat<T> log_prob(const Mat<T>& mean, const Vec<T>& std, const Mat<T>& action) {
    const auto z = ((action - mean).array().colwise() / std.array());
    const T constant = std.array().log().sum() +
                       T(0.5) * static_cast<T>(mean.rows()) * static_cast<T>(std::log(2.0 * M_PI));
    return ((T(-0.5) * z.square().colwise().sum()) - constant).matrix();
  }
  // d log_prob / d mean = (action - mean) / std^2, (action_dim, batch).
  static Mat<T> d_log_prob_d_mean(const Mat<T>& mean, const Vec<T>& std, const Mat<T>& action) {
    return ((action - mean).array().colwise() / std.array().square()).matrix();
  }
  // Entropy of the distribution (the same for every column): sum_i 0.5 + 0.5 log(2 pi) + log std_i.
  static T entropy(const Vec<T>& std) {
    return (T(0.5) + T(0.5) * static_cast<T>(std::log(2.0 * M_PI)) + std.array().log()).sum();
  }
  // mean + std * standard normal draws, (action_dim, batch).
  static Mat<T> sample(const Mat<T>& mean, const Vec<T>& std, Rng& rng) {
    Mat<T> out(mean.rows(), mean.cols());
    for (Eigen::Index c = 0; c < mean.cols(); ++c)
      for (Eigen::Index r = 0; r < mean.rows(); ++r)
        out(r, c) = mean(r, c) + std(r) * static_cast<T>(rng.normal());
    return out;
  }
};

}  // namespace learning
