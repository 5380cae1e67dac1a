#include "learning/conv1d.h"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "learning/init.h"
#include "learning/threads.h"

namespace learning {

namespace {
// Fewer frames than this run on the calling thread: waking a second thread costs more than the
// work (and on a busy machine a sleeping thread can take milliseconds to come).
constexpr int kParallelFrames = 32;
}  // namespace

template <typename T>
Conv1d<T>::Conv1d(int in_channels, int out_channels, int kernel, int stride, int padding,
                  int input_length)
    : weight({out_channels, in_channels, kernel}),
      bias({out_channels}),
      in_channels_(in_channels),
      out_channels_(out_channels),
      kernel_(kernel),
      stride_(stride),
      padding_(padding),
      input_length_(input_length),
      output_length_((input_length + 2 * padding - kernel) / stride + 1) {
  if (in_channels < 1 || out_channels < 1 || kernel < 1 || stride < 1 || padding < 0 ||
      padding > input_length || kernel > input_length || input_length + 2 * padding < kernel)
    throw std::invalid_argument("Conv1d: invalid geometry (in " + std::to_string(in_channels) +
                                ", out " + std::to_string(out_channels) + ", kernel " +
                                std::to_string(kernel) + ", stride " + std::to_string(stride) +
                                ", padding " + std::to_string(padding) + ", length " +
                                std::to_string(input_length) + ")");
  source_position_.resize(static_cast<size_t>(output_length_) * kernel_);
  for (int o = 0; o < output_length_; ++o)
    for (int k = 0; k < kernel_; ++k) {
      int position = (o * stride_ + k - padding_) % input_length_;
      if (position < 0) position += input_length_;
      source_position_[static_cast<size_t>(o) * kernel_ + k] = position;
    }
}

template <typename T>
void Conv1d<T>::reset_parameters(Rng& rng) {
  const int fan_in = in_channels_ * kernel_;
  init_kaiming_uniform_sqrt5(weight, fan_in, rng);
  init_uniform(bias, 1.0 / std::sqrt(static_cast<double>(fan_in)), rng);
}

template <typename T>
RowMat<T> Conv1d<T>::permuted_weight() const {
  RowMat<T> w(out_channels_, kernel_ * in_channels_);
  for (int o = 0; o < out_channels_; ++o)
    for (int c = 0; c < in_channels_; ++c)
      for (int k = 0; k < kernel_; ++k)
        w(o, k * in_channels_ + c) = weight.value(o, c * kernel_ + k);
  return w;
}

template <typename T>
int Conv1d<T>::chunk_frames() const {
  // About 512 output positions per GEMM: the im2col buffer stays in L2 and the GEMM is still
  // wide enough for Eigen's kernels to run near peak.
  return std::max(1, 512 / output_length_);
}

// The kernel of output o reads positions first = (o * stride - padding) mod length onwards, k
// consecutive positions: in the channels-last layout one contiguous run of kernel * in_channels
// values, split in two where it wraps round the end of the frame.
template <typename T>
void Conv1d<T>::im2col(const Mat<T>& x, Eigen::Index first_frame, int frames, Mat<T>& cols) const {
  const Eigen::Index rows = static_cast<Eigen::Index>(kernel_) * in_channels_;
  cols.resize(rows, static_cast<Eigen::Index>(frames) * output_length_);
  const Eigen::Index frame_size = static_cast<Eigen::Index>(input_length_) * in_channels_;
  T* dst = cols.data();
  for (int f = 0; f < frames; ++f) {
    const T* frame = x.data() + (first_frame + f) * frame_size;
    for (int o = 0; o < output_length_; ++o, dst += rows) {
      const Eigen::Index first =
          static_cast<Eigen::Index>(source_position_[static_cast<size_t>(o) * kernel_]) *
          in_channels_;
      const Eigen::Index before_wrap = std::min(rows, frame_size - first);
      std::copy(frame + first, frame + first + before_wrap, dst);
      std::copy(frame, frame + (rows - before_wrap), dst + before_wrap);
    }
  }
}

template <typename T>
void Conv1d<T>::col2im_add(const Mat<T>& cols, Eigen::Index first_frame, int frames,
                           Mat<T>& dx) const {
  const Eigen::Index rows = static_cast<Eigen::Index>(kernel_) * in_channels_;
  const Eigen::Index frame_size = static_cast<Eigen::Index>(input_length_) * in_channels_;
  const T* src = cols.data();
  for (int f = 0; f < frames; ++f) {
    T* frame = dx.data() + (first_frame + f) * frame_size;
    for (int o = 0; o < output_length_; ++o, src += rows) {
      const Eigen::Index first =
          static_cast<Eigen::Index>(source_position_[static_cast<size_t>(o) * kernel_]) *
          in_channels_;
      const Eigen::Index before_wrap = std::min(rows, frame_size - first);
      T* out = frame + first;
      for (Eigen::Index i = 0; i < before_wrap; ++i) out[i] += src[i];
      for (Eigen::Index i = before_wrap; i < rows; ++i) frame[i - before_wrap] += src[i];
    }
  }
}

template <typename T>
void Conv1d<T>::forward(const Mat<T>& x, Mat<T>& y) const {
  if (x.rows() != in_channels_ || x.cols() % input_length_ != 0)
    throw std::invalid_argument("Conv1d::forward: input is " + std::to_string(x.rows()) + " x " +
                                std::to_string(x.cols()) + ", expected " +
                                std::to_string(in_channels_) + " x (frames * " +
                                std::to_string(input_length_) + ")");
  const int frames = static_cast<int>(x.cols() / input_length_);
  y.resize(out_channels_, static_cast<Eigen::Index>(frames) * output_length_);
  const RowMat<T> w = permuted_weight();
  const int chunk = chunk_frames();
  const int chunks = (frames + chunk - 1) / chunk;
  const int threads = num_threads();
#pragma omp parallel num_threads(threads) if (threads > 1 && frames >= kParallelFrames)
  {
    Mat<T> cols;
#pragma omp for schedule(static)
    for (int i = 0; i < chunks; ++i) {
      const int f0 = i * chunk, nf = std::min(chunk, frames - f0);
      im2col(x, f0, nf, cols);
      auto out = y.middleCols(static_cast<Eigen::Index>(f0) * output_length_,
                              static_cast<Eigen::Index>(nf) * output_length_);
      out.noalias() = w * cols;
      out.colwise() += bias.value.col(0);
    }
  }
}

template <typename T>
void Conv1d<T>::backward(const Mat<T>& x, const Mat<T>& /*y*/, const Mat<T>& dy, Mat<T>& dx) {
  const int frames = static_cast<int>(x.cols() / input_length_);
  if (dy.rows() != out_channels_ || dy.cols() != static_cast<Eigen::Index>(frames) * output_length_)
    throw std::invalid_argument("Conv1d::backward: gradient shape does not match the output");
  dx.setZero(in_channels_, x.cols());
  const RowMat<T> w = permuted_weight();
  const int chunk = chunk_frames();
  // Fixed blocks of frames, each with its own partial weight gradient (see threads.h).
  const int blocks = std::min(kReductionBlocks, frames);
  std::vector<Mat<T>> block_dw(blocks, Mat<T>::Zero(out_channels_, w.cols()));
  std::vector<Vec<T>> block_db(blocks, Vec<T>::Zero(out_channels_));
  const int threads = num_threads();
#pragma omp parallel num_threads(threads) if (threads > 1 && frames >= kParallelFrames)
  {
    Mat<T> cols, dcols;
#pragma omp for schedule(static)
    for (int b = 0; b < blocks; ++b) {
      int begin, end;
      block_range(frames, blocks, b, begin, end);
      for (int f0 = begin; f0 < end; f0 += chunk) {
        const int nf = std::min(chunk, end - f0);
        im2col(x, f0, nf, cols);
        const auto grad_out = dy.middleCols(static_cast<Eigen::Index>(f0) * output_length_,
                                            static_cast<Eigen::Index>(nf) * output_length_);
        block_dw[b].noalias() += grad_out * cols.transpose();
        add_row_sums<T>(grad_out, block_db[b]);
        dcols.noalias() = w.transpose() * grad_out;
        col2im_add(dcols, f0, nf, dx);
      }
    }
  }
  for (int b = 1; b < blocks; ++b) {
    block_dw[0] += block_dw[b];
    block_db[0] += block_db[b];
  }
  for (int o = 0; o < out_channels_; ++o) {
    for (int c = 0; c < in_channels_; ++c)
      for (int k = 0; k < kernel_; ++k)
        weight.grad(o, c * kernel_ + k) += block_dw[0](o, k * in_channels_ + c);
    bias.grad(o, 0) += block_db[0](o);
  }
}

template class Conv1d<float>;
template class Conv1d<double>;

}  // namespace learning
