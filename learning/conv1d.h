// Conv1d with circular padding (the cylinder surface is periodic), as torch.nn.Conv1d(
// in_channels, out_channels, kernel_size, stride, padding, padding_mode="circular").
//
// Output length: (length + 2 * padding - kernel) / stride + 1; kernel and padding at most the
// input length (a kernel reads each position at most once).
// Output position o of a frame reads input positions (o * stride + k - padding) mod length,
// k = 0 .. kernel-1.
//
// Implementation: im2col + one Eigen GEMM per chunk of frames. The im2col matrix has one column
// per output position and rows ordered (k, channel), so each column is `kernel` contiguous copies
// of an input column (channels-last layout). The weight is permuted to that order on the fly;
// the stored parameter keeps PyTorch's [out, in, kernel] order.
#pragma once

#include <vector>

#include "learning/layer.h"

namespace learning {

template <typename T>
class Conv1d : public Layer<T> {
 public:
  Conv1d(int in_channels, int out_channels, int kernel, int stride, int padding, int input_length);

  // x: (in_channels, frames * input_length) -> y: (out_channels, frames * output_length).
  void forward(const Mat<T>& x, Mat<T>& y) const override;
  void backward(const Mat<T>& x, const Mat<T>& y, const Mat<T>& dy, Mat<T>& dx) override;
  NamedParameters<T> parameters() override { return {{"weight", &weight}, {"bias", &bias}}; }
  void reset_parameters(Rng& rng) override;
  std::string kind() const override { return "Conv1d"; }
  std::unique_ptr<Layer<T>> clone() const override { return std::make_unique<Conv1d<T>>(*this); }

  int in_channels() const { return in_channels_; }
  int out_channels() const { return out_channels_; }
  int kernel() const { return kernel_; }
  int stride() const { return stride_; }
  int padding() const { return padding_; }
  int input_length() const { return input_length_; }
  int output_length() const { return output_length_; }

  Parameter<T> weight;  // [out, in, kernel]
  Parameter<T> bias;    // [out]

 private:
  // Weight as (out, kernel * in) with column k * in + c (the im2col row order).
  RowMat<T> permuted_weight() const;
  // im2col of `frames` consecutive frames starting at column `first_column` of x.
  void im2col(const Mat<T>& x, Eigen::Index first_frame, int frames, Mat<T>& cols) const;
  // Scatter-add of an im2col gradient back onto dx (the adjoint of im2col).
  void col2im_add(const Mat<T>& cols, Eigen::Index first_frame, int frames, Mat<T>& dx) const;
  // Frames per GEMM chunk (keeps the im2col buffer in cache).
  int chunk_frames() const;

  int in_channels_, out_channels_, kernel_, stride_, padding_, input_length_, output_length_;
  std::vector<int> source_position_;  // [o * kernel + k] -> input position, wrap applied
};

}  // namespace learning
