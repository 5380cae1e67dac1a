// The one small interface every feed-forward layer implements.
//
// Layers do not cache activations: the caller (Sequential) keeps the input x and output y of each
// layer and hands both back to backward. That way a layer can be used for training and for a
// no-cache inference pass (the streaming step) at the same time, and no activation is stored twice.
#pragma once

#include <memory>
#include <string>

#include "learning/rng.h"
#include "learning/tensor.h"

namespace learning {

template <typename T>
class Layer {
 public:
  virtual ~Layer() = default;

  // y = layer(x) for a whole batch (see tensor.h for the layout). y is resized.
  virtual void forward(const Mat<T>& x, Mat<T>& y) const = 0;

  // Given x, y = forward(x) and dL/dy: accumulates dL/dparameters into each Parameter::grad
  // and writes dL/dx into dx (resized).
  virtual void backward(const Mat<T>& x, const Mat<T>& y, const Mat<T>& dy, Mat<T>& dx) = 0;

  // Trainable tensors with their local names ("weight", "bias"); empty for activations.
  virtual NamedParameters<T> parameters() { return {}; }

  // PyTorch's default initialisation for this layer (no-op for activations).
  virtual void reset_parameters(Rng& /*rng*/) {}

  // "Conv1d", "ReLU", ... (for messages and the architecture record).
  virtual std::string kind() const = 0;

  // Deep copy (used for the EMA target encoder).
  virtual std::unique_ptr<Layer<T>> clone() const = 0;
};

}  // namespace learning
