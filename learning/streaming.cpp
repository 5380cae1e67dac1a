#include "learning/streaming.h"

#include <stdexcept>

namespace learning {

template <typename T>
StreamingPerception<T>::StreamingPerception(const PerceptionNet<T>& net, int window)
    : net_(net), window_(window) {
  if (window < 1) throw std::invalid_argument("StreamingPerception: window must be >= 1");
  reset();
}

template <typename T>
void StreamingPerception<T>::reset() {
  frames_seen_ = 0;
  carried_ = Vec<T>::Zero(net_.config().hidden);
  z_ring_ = Mat<T>::Zero(net_.encoder.latent_size(), window_);
  p_ring_ = Mat<T>::Zero(net_.encoder.taps(), window_);
}

template <typename T>
const Vec<T>& StreamingPerception<T>::push(const Vec<T>& pressures) {
  const Mat<T> z = net_.encoder.infer(pressures);
  const auto slot = static_cast<Eigen::Index>(frames_seen_ % window_);
  z_ring_.col(slot) = z.col(0);
  p_ring_.col(slot) = pressures;
  ++frames_seen_;
  Mat<T> h = carried_;
  net_.gru.step(z, h);
  carried_ = h.col(0);
  return carried_;
}

template <typename T>
Vec<T> StreamingPerception<T>::window_hidden() const {
  if (frames_seen_ < window_)
    throw std::logic_error("StreamingPerception::window_hidden: only " +
                           std::to_string(frames_seen_) + " of " + std::to_string(window_) +
                           " frames pushed");
  Mat<T> h = Mat<T>::Zero(net_.config().hidden, 1);
  for (int t = 0; t < window_; ++t) {
    const auto slot = static_cast<Eigen::Index>((frames_seen_ + t) % window_);
    net_.gru.step(Mat<T>(z_ring_.col(slot)), h);
  }
  return h.col(0);
}

template <typename T>
Mat<T> StreamingPerception<T>::window_frames() const {
  Mat<T> out(p_ring_.rows(), window_);
  for (int t = 0; t < window_; ++t)
    out.col(t) = p_ring_.col(static_cast<Eigen::Index>((frames_seen_ + t) % window_));
  return out;
}

template class StreamingPerception<float>;
template class StreamingPerception<double>;

}  // namespace learning
