// Linear: y = W x + b, as torch.nn.Linear(in_features, out_features).
// x: (in_features, batch) -> y: (out_features, batch).
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>

#include "learning/init.h"
#include "learning/layer.h"

namespace learning {

template <typename T>
class Linear : public Layer<T> {
 public:
  Linear(int in_features, int out_features)
      : weight({out_features, in_features}), bias({out_features}) {}

  void forward(const Mat<T>& x, Mat<T>& y) const override {
    if (x.rows() != in_features())
      throw std::invalid_argument("Linear::forward: input has " + std::to_string(x.rows()) +
                                  " rows, expected " + std::to_string(in_features()));
    y.noalias() = weight.value * x;
    y.colwise() += bias.value.col(0);
  }
  void backward(const Mat<T>& x, const Mat<T>& /*y*/, const Mat<T>& dy, Mat<T>& dx) override {
    weight.grad.noalias() += dy * x.transpose();
    add_row_sums<T>(dy, bias.grad.col(0));
    dx.noalias() = weight.value.transpose() * dy;
  }
  NamedParameters<T> parameters() override { return {{"weight", &weight}, {"bias", &bias}}; }
  void reset_parameters(Rng& rng) override {
    init_kaiming_uniform_sqrt5(weight, in_features(), rng);
    init_uniform(bias, 1.0 / std::sqrt(static_cast<double>(in_features())), rng);
  }
  std::string kind() const override { return "Linear"; }
  std::unique_ptr<Layer<T>> clone() const override { return std::make_unique<Linear<T>>(*this); }

  int in_features() const { return static_cast<int>(weight.value.cols()); }
  int out_features() const { return static_cast<int>(weight.value.rows()); }

  Parameter<T> weight;  // [out, in]
  Parameter<T> bias;    // [out]
};

}  // namespace learning
