#include "learning/gru.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "learning/blocked_gemm.h"
#include "learning/init.h"

namespace learning {

namespace {
template <typename Derived>
auto sigmoid(const Eigen::ArrayBase<Derived>& a) {
  using T = typename Derived::Scalar;
  return (T(1) + (-a).exp()).inverse();
}
}  // namespace

template <typename T>
GRU<T>::GRU(int input_size, int hidden_size)
    : weight_ih({3 * hidden_size, input_size}),
      weight_hh({3 * hidden_size, hidden_size}),
      bias_ih({3 * hidden_size}),
      bias_hh({3 * hidden_size}),
      input_size_(input_size),
      hidden_size_(hidden_size) {}

template <typename T>
void GRU<T>::reset_parameters(Rng& rng) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(hidden_size_));
  init_uniform(weight_ih, bound, rng);
  init_uniform(weight_hh, bound, rng);
  init_uniform(bias_ih, bound, rng);
  init_uniform(bias_hh, bound, rng);
}

template <typename T>
void GRU<T>::clear_cache() {
  steps_ = batch_ = 0;
  x_seq_.resize(0, 0);
  h_all_.resize(0, 0);
  gates_.resize(0, 0);
  hn_.resize(0, 0);
}

template <typename T>
Mat<T> GRU<T>::forward(const Mat<T>& x_seq, int steps, const Mat<T>* h0) {
  const int H = hidden_size_;
  if (steps < 1 || x_seq.rows() != input_size_ || x_seq.cols() % steps != 0)
    throw std::invalid_argument("GRU::forward: input is " + std::to_string(x_seq.rows()) + " x " +
                                std::to_string(x_seq.cols()) + ", expected " +
                                std::to_string(input_size_) + " x (" + std::to_string(steps) +
                                " * batch)");
  steps_ = steps;
  batch_ = static_cast<int>(x_seq.cols() / steps);
  const Eigen::Index B = batch_;
  x_seq_ = x_seq;
  // Input projections of every step at once; the recurrence reuses this buffer for the gates.
  blocked_product<T>(weight_ih.value, x_seq, gates_);
  gates_.colwise() += bias_ih.value.col(0);
  hn_.resize(H, steps * B);
  h_all_.resize(H, (steps + 1) * B);
  if (h0) {
    if (h0->rows() != H || h0->cols() != B)
      throw std::invalid_argument("GRU::forward: bad h0 shape");
    h_all_.leftCols(B) = *h0;
  } else {
    h_all_.leftCols(B).setZero();
  }
  Mat<T> gh(3 * H, B);
  for (int t = 0; t < steps; ++t) {
    const auto h = h_all_.middleCols(t * B, B);
    gh.noalias() = weight_hh.value * h;
    gh.colwise() += bias_hh.value.col(0);
    auto g = gates_.middleCols(t * B, B);
    // g holds the input projections; overwrite it with r, z, n.
    g.topRows(2 * H) = sigmoid((g.topRows(2 * H) + gh.topRows(2 * H)).array()).matrix();
    hn_.middleCols(t * B, B) = gh.bottomRows(H);
    g.bottomRows(H) =
        (g.bottomRows(H).array() + g.topRows(H).array() * gh.bottomRows(H).array()).tanh().matrix();
    const auto z = g.middleRows(H, H).array();
    const auto n = g.bottomRows(H).array();
    h_all_.middleCols((t + 1) * B, B) = (n + z * (h.array() - n)).matrix();
  }
  return h_all_.rightCols(B);
}

template <typename T>
Mat<T> GRU<T>::backward(const Mat<T>& dh_last, Mat<T>* dh0) {
  const int H = hidden_size_;
  const Eigen::Index B = batch_;
  if (steps_ == 0) throw std::logic_error("GRU::backward called without a training forward");
  if (dh_last.rows() != H || dh_last.cols() != B)
    throw std::invalid_argument("GRU::backward: gradient shape does not match the output");
  Mat<T> d_gates_x(3 * H, steps_ * B);  // dL/d(pre-activations from the input side)
  Mat<T> d_gates_h(3 * H, steps_ * B);  // dL/d(pre-activations from the hidden side)
  Mat<T> dh = dh_last;
  for (int t = steps_ - 1; t >= 0; --t) {
    const auto g = gates_.middleCols(t * B, B);
    const auto r = g.topRows(H).array();
    const auto z = g.middleRows(H, H).array();
    const auto n = g.bottomRows(H).array();
    const auto h_prev = h_all_.middleCols(t * B, B).array();
    const auto hn = hn_.middleCols(t * B, B).array();
    auto dgx = d_gates_x.middleCols(t * B, B);
    auto dgh = d_gates_h.middleCols(t * B, B);
    const auto dha = dh.array();
    // h' = (1 - z) n + z h_prev
    dgx.bottomRows(H) = (dha * (T(1) - z) * (T(1) - n.square())).matrix();        // d n_pre
    dgx.topRows(H) = (dgx.bottomRows(H).array() * hn * r * (T(1) - r)).matrix();  // d r_pre
    dgx.middleRows(H, H) = (dha * (h_prev - n) * z * (T(1) - z)).matrix();        // d z_pre
    dgh.topRows(2 * H) = dgx.topRows(2 * H);
    dgh.bottomRows(H) = (dgx.bottomRows(H).array() * r).matrix();
    Mat<T> dh_prev = (dha * z).matrix();
    dh_prev.noalias() += weight_hh.value.transpose() * dgh;
    dh.swap(dh_prev);
  }
  blocked_add_product_transposed<T>(d_gates_x, x_seq_, weight_ih.grad);
  add_row_sums<T>(d_gates_x, bias_ih.grad.col(0));
  blocked_add_product_transposed<T>(d_gates_h, h_all_.leftCols(steps_ * B), weight_hh.grad);
  add_row_sums<T>(d_gates_h, bias_hh.grad.col(0));
  if (dh0) *dh0 = dh;
  Mat<T> dx;
  blocked_product<T>(weight_ih.value.transpose(), d_gates_x, dx);
  return dx;
}

template <typename T>
void GRU<T>::step(const Mat<T>& x, Mat<T>& h) const {
  const int H = hidden_size_;
  Mat<T> gx = weight_ih.value * x;
  gx.colwise() += bias_ih.value.col(0);
  Mat<T> gh = weight_hh.value * h;
  gh.colwise() += bias_hh.value.col(0);
  const Mat<T> rz = sigmoid((gx.topRows(2 * H) + gh.topRows(2 * H)).array()).matrix();
  const auto r = rz.topRows(H).array();
  const auto z = rz.bottomRows(H).array();
  const Eigen::Array<T, Eigen::Dynamic, Eigen::Dynamic> n =
      (gx.bottomRows(H).array() + r * gh.bottomRows(H).array()).tanh();
  h = (n + z * (h.array() - n)).matrix();
}

template class GRU<float>;
template class GRU<double>;

}  // namespace learning
