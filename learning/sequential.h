// Sequential: a chain of layers, named like torch.nn.Sequential ("0.weight", "2.bias", ...).
// It owns the activations of the last training forward pass, which backward uses.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "learning/layer.h"

namespace learning {

template <typename T>
class Sequential {
 public:
  Sequential() = default;
  Sequential(const Sequential& other) { *this = other; }
  Sequential& operator=(const Sequential& other) {
    if (this == &other) return *this;
    layers_.clear();
    for (const auto& layer : other.layers_) layers_.push_back(layer->clone());
    activations_.clear();
    return *this;
  }
  Sequential(Sequential&&) noexcept = default;
  Sequential& operator=(Sequential&&) noexcept = default;

  template <typename LayerType, typename... Args>
  LayerType& add(Args&&... args) {
    auto layer = std::make_unique<LayerType>(std::forward<Args>(args)...);
    LayerType& ref = *layer;
    layers_.push_back(std::move(layer));
    return ref;
  }

  // Training forward: keeps every activation for backward.
  const Mat<T>& forward(const Mat<T>& x) {
    activations_.resize(layers_.size() + 1);
    activations_[0] = x;
    for (size_t i = 0; i < layers_.size(); ++i)
      layers_[i]->forward(activations_[i], activations_[i + 1]);
    return activations_.back();
  }

  // Backward through the last training forward: accumulates parameter gradients, returns dL/dx.
  Mat<T> backward(const Mat<T>& dy) {
    if (activations_.size() != layers_.size() + 1)
      throw std::logic_error("Sequential::backward called without a training forward");
    Mat<T> grad = dy, grad_in;
    for (size_t i = layers_.size(); i-- > 0;) {
      layers_[i]->backward(activations_[i], activations_[i + 1], grad, grad_in);
      grad.swap(grad_in);
    }
    return grad;
  }

  // Inference without caching (does not disturb a pending backward).
  void infer(const Mat<T>& x, Mat<T>& y) const {
    if (layers_.empty()) {
      y = x;
      return;
    }
    Mat<T> a = x, b;
    for (const auto& layer : layers_) {
      layer->forward(a, b);
      a.swap(b);
    }
    y.swap(a);
  }

  NamedParameters<T> parameters() {
    NamedParameters<T> out;
    for (size_t i = 0; i < layers_.size(); ++i)
      append_prefixed(out, std::to_string(i), layers_[i]->parameters());
    return out;
  }
  void reset_parameters(Rng& rng) {
    for (auto& layer : layers_) layer->reset_parameters(rng);
  }
  // Frees the cached activations (e.g. before saving memory between phases).
  void clear_cache() { activations_.clear(); }

  size_t size() const { return layers_.size(); }
  Layer<T>& layer(size_t i) { return *layers_.at(i); }
  const Layer<T>& layer(size_t i) const { return *layers_.at(i); }

 private:
  std::vector<std::unique_ptr<Layer<T>>> layers_;
  std::vector<Mat<T>> activations_;
};

}  // namespace learning
