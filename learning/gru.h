// One-layer GRU with PyTorch's gate equations (torch.nn.GRU(input, hidden, num_layers=1)):
//   r  = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
//   z  = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
//   n  = tanh(W_in x + b_in + r * (W_hn h + b_hn))      <- b_hn inside the reset product
//   h' = (1 - z) * n + z * h
// The stacked tensors weight_ih_l0 = [W_ir; W_iz; W_in] (3H x I), weight_hh_l0 (3H x H),
// bias_ih_l0, bias_hh_l0 (3H) follow PyTorch's (r, z, n) order.
//
// Sequences are (input, steps * batch) matrices, column t * batch + b = step t of sequence b
// (time-major, so step t is a contiguous block of columns). The input projection of all steps is
// one GEMM; the recurrence is one small GEMM per step; the backward pass collects the gate
// gradients of all steps and forms the weight gradients with two more GEMMs.
#pragma once

#include "learning/rng.h"
#include "learning/tensor.h"

namespace learning {

template <typename T>
class GRU {
 public:
  GRU(int input_size, int hidden_size);

  // Runs `steps` steps from h0 (zero when null) and returns the last hidden state
  // (hidden, batch). Keeps what backward needs.
  Mat<T> forward(const Mat<T>& x_seq, int steps, const Mat<T>* h0 = nullptr);

  // Backward from dL/dh_last: accumulates parameter gradients, returns dL/dx_seq
  // (input, steps * batch). dL/dh0 is written to dh0 when not null.
  Mat<T> backward(const Mat<T>& dh_last, Mat<T>* dh0 = nullptr);

  // One step without caching: h <- GRU(x, h), x: (input, batch), h: (hidden, batch).
  void step(const Mat<T>& x, Mat<T>& h) const;

  NamedParameters<T> parameters() {
    return {{"weight_ih_l0", &weight_ih},
            {"weight_hh_l0", &weight_hh},
            {"bias_ih_l0", &bias_ih},
            {"bias_hh_l0", &bias_hh}};
  }
  void reset_parameters(Rng& rng);
  void clear_cache();

  int input_size() const { return input_size_; }
  int hidden_size() const { return hidden_size_; }

  Parameter<T> weight_ih;  // [3H, I]
  Parameter<T> weight_hh;  // [3H, H]
  Parameter<T> bias_ih;    // [3H]
  Parameter<T> bias_hh;    // [3H]

 private:
  int input_size_, hidden_size_;
  // Cache of the last training forward.
  int steps_ = 0, batch_ = 0;
  Mat<T> x_seq_;  // inputs
  Mat<T> h_all_;  // hidden states h_0 .. h_steps, (H, (steps + 1) * batch)
  Mat<T> gates_;  // r, z, n stacked per step, (3H, steps * batch)
  Mat<T> hn_;     // W_hn h + b_hn per step, (H, steps * batch)
};

}  // namespace learning
