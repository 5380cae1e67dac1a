// Tanh: y = tanh(x); dL/dx = dL/dy * (1 - y^2).
#pragma once

#include "learning/layer.h"

namespace learning {

template <typename T>
class Tanh : public Layer<T> {
 public:
  void forward(const Mat<T>& x, Mat<T>& y) const override { y = x.array().tanh().matrix(); }
  void backward(const Mat<T>& /*x*/, const Mat<T>& y, const Mat<T>& dy, Mat<T>& dx) override {
    dx = (dy.array() * (T(1) - y.array().square())).matrix();
  }
  std::string kind() const override { return "Tanh"; }
  std::unique_ptr<Layer<T>> clone() const override { return std::make_unique<Tanh<T>>(*this); }
};

}  // namespace learning
