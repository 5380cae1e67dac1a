#include "learning/losses.h"

#include <cmath>
#include <stdexcept>

namespace learning {

template <typename T>
T mean_cosine(const Mat<T>& prediction, const Mat<T>& target, Mat<T>* d_prediction,
              Mat<T>* d_target, T eps) {
  if (prediction.rows() != target.rows() || prediction.cols() != target.cols() ||
      prediction.cols() == 0)
    throw std::invalid_argument("mean_cosine: prediction and target shapes differ (or are empty)");
  const Eigen::Index batch = prediction.cols();
  const auto norm_p = prediction.colwise().norm().array().max(eps).eval();
  const auto norm_t = target.colwise().norm().array().max(eps).eval();
  const auto dot = (prediction.array() * target.array()).colwise().sum().eval();
  const auto cosine = (dot / (norm_p * norm_t)).eval();
  const T scale = T(1) / static_cast<T>(batch);
  // d cos / d p = t / (|p||t|) - cos p / |p|^2  (and symmetrically for t)
  if (d_prediction) {
    *d_prediction = ((target.array().rowwise() / (norm_p * norm_t)) -
                     prediction.array().rowwise() * (cosine / norm_p.square()))
                        .matrix() *
                    scale;
  }
  if (d_target) {
    *d_target = ((prediction.array().rowwise() / (norm_p * norm_t)) -
                 target.array().rowwise() * (cosine / norm_t.square()))
                    .matrix() *
                scale;
  }
  return cosine.sum() * scale;
}

template <typename T>
T mse(const Mat<T>& prediction, const Mat<T>& target, Mat<T>* d_prediction) {
  if (prediction.rows() != target.rows() || prediction.cols() != target.cols() ||
      prediction.size() == 0)
    throw std::invalid_argument("mse: prediction and target shapes differ (or are empty)");
  const Mat<T> diff = prediction - target;
  const T n = static_cast<T>(prediction.size());
  if (d_prediction) *d_prediction = diff * (T(2) / n);
  return diff.squaredNorm() / n;
}

template <typename T>
T collapse_signal(const Mat<T>& z) {
  if (z.cols() < 2) return T(0);
  const Mat<T> unit = (z.array().rowwise() / z.colwise().norm().array().max(T(1e-12))).matrix();
  const Vec<T> mean = unit.rowwise().mean();
  const Vec<T> std =
      ((unit.colwise() - mean).array().square().rowwise().sum() / static_cast<T>(z.cols())).sqrt();
  return std.mean() * std::sqrt(static_cast<T>(z.rows()));
}

template float mean_cosine(const Mat<float>&, const Mat<float>&, Mat<float>*, Mat<float>*, float);
template double mean_cosine(const Mat<double>&, const Mat<double>&, Mat<double>*, Mat<double>*,
                            double);
template float mse(const Mat<float>&, const Mat<float>&, Mat<float>*);
template double mse(const Mat<double>&, const Mat<double>&, Mat<double>*);
template float collapse_signal(const Mat<float>&);
template double collapse_signal(const Mat<double>&);

}  // namespace learning
