// ReLU: y = max(x, 0); dL/dx = dL/dy where y > 0.
#pragma once

#include "learning/layer.h"

namespace learning {

template <typename T>
class ReLU : public Layer<T> {
 public:
  void forward(const Mat<T>& x, Mat<T>& y) const override { y = x.cwiseMax(T(0)); }
  void backward(const Mat<T>& /*x*/, const Mat<T>& y, const Mat<T>& dy, Mat<T>& dx) override {
    dx = (y.array() > T(0)).select(dy, T(0));
  }
  std::string kind() const override { return "ReLU"; }
  std::unique_ptr<Layer<T>> clone() const override { return std::make_unique<ReLU<T>>(*this); }
};

}  // namespace learning
