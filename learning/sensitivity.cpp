#include "learning/sensitivity.h"

#include <stdexcept>

namespace learning {

template <typename T>
Mat<T> input_jacobian(PerceptionNet<T>& net, const Mat<T>& window_frames) {
  const int hidden = net.config().hidden;
  const int taps = static_cast<int>(window_frames.rows());
  const int w = static_cast<int>(window_frames.cols());
  // Keep the caller's parameter gradients.
  NamedParameters<T> params = net.perception_parameters();
  std::vector<RowMat<T>> saved;
  for (const auto& p : params) saved.push_back(p.param->grad);

  // One copy of the window per component of h; its own frames so gradients do not mix.
  const std::vector<Mat<T>> copies(static_cast<size_t>(hidden), window_frames);
  const WindowBatch<T> batch = stack_windows(copies);
  net.hidden(batch);
  const Mat<T> d_frames = net.hidden_backward(Mat<T>::Identity(hidden, hidden));
  for (size_t i = 0; i < params.size(); ++i) params[i].param->grad = saved[i];

  // d_frames column t * hidden + j is d h_j / d p_t (taps values).
  Mat<T> jacobian(hidden, static_cast<Eigen::Index>(w) * taps);
  for (int t = 0; t < w; ++t)
    for (int j = 0; j < hidden; ++j)
      jacobian.row(j).segment(static_cast<Eigen::Index>(t) * taps, taps) =
          d_frames.col(static_cast<Eigen::Index>(t) * hidden + j).transpose();
  return jacobian;
}

template <typename T>
Vec<T> sensitivity_map(PerceptionNet<T>& net, const Mat<T>& series, const std::vector<int>& starts,
                       int window) {
  if (starts.empty()) throw std::invalid_argument("sensitivity_map: no windows");
  const Eigen::Index taps = series.rows();
  Vec<T> s = Vec<T>::Zero(taps);
  for (int start : starts) {
    if (start < 0 || start + window > series.cols())
      throw std::out_of_range("sensitivity_map: window starting at " + std::to_string(start) +
                              " is outside the series");
    const Mat<T> j = input_jacobian(net, Mat<T>(series.middleCols(start, window)));
    for (int t = 0; t < window; ++t)
      s += j.middleCols(static_cast<Eigen::Index>(t) * taps, taps).colwise().norm().transpose();
  }
  s /= static_cast<T>(starts.size());
  const T peak = s.maxCoeff();
  if (peak > T(0)) s /= peak;
  return s;
}

template Mat<float> input_jacobian(PerceptionNet<float>&, const Mat<float>&);
template Mat<double> input_jacobian(PerceptionNet<double>&, const Mat<double>&);
template Vec<float> sensitivity_map(PerceptionNet<float>&, const Mat<float>&,
                                    const std::vector<int>&, int);
template Vec<double> sensitivity_map(PerceptionNet<double>&, const Mat<double>&,
                                     const std::vector<int>&, int);

}  // namespace learning
