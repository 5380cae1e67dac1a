// Matrix types and the Parameter record shared by every layer of the learning module.
//
// Layout convention (read this first): an activation is an Eigen column-major matrix whose
// ROWS are features and whose COLUMNS are samples.
//   - Linear / GRU / heads:  (features, batch), one column per sample.
//   - Conv1d:                (channels, frames * length), column f * length + l holds the
//                            channels of position l of frame f ("channels-last" in memory).
// A column-major (taps, frames) matrix of raw pressures therefore IS the (1, frames * taps)
// input of the first convolution without any copy, and the (1, frames * 50) output of the last
// convolution IS the (50, frames) matrix of spatial features z.
//
// Parameters are stored row-major so that their memory order equals PyTorch's: a Conv1d weight
// of shape [out, in, kernel] is a (out, in * kernel) row-major matrix, a Linear weight [out, in]
// an (out, in) one, a bias [n] an (n, 1) one. Saving `value.data()` gives the state_dict data.
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

namespace learning {

template <typename T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;
template <typename T>
using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
template <typename T>
using RowMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// One trainable tensor: its value, its gradient (accumulated by backward, cleared by the user
// through zero_grad) and its logical PyTorch shape.
template <typename T>
struct Parameter {
  Parameter() = default;
  explicit Parameter(std::vector<int> tensor_shape) : shape(std::move(tensor_shape)) {
    int rows = shape.empty() ? 1 : shape[0];
    int cols = 1;
    for (size_t i = 1; i < shape.size(); ++i) cols *= shape[i];
    value = RowMat<T>::Zero(rows, cols);
    grad = RowMat<T>::Zero(rows, cols);
  }
  Eigen::Index size() const { return value.size(); }
  void zero_grad() { grad.setZero(); }

  RowMat<T> value;
  RowMat<T> grad;
  std::vector<int> shape;
};

// A parameter with its full state_dict name ("encoder.0.weight"). Containers build these lists;
// the order is the PyTorch twin's registration order.
template <typename T>
struct NamedParameter {
  std::string name;
  Parameter<T>* param;
};
template <typename T>
using NamedParameters = std::vector<NamedParameter<T>>;

// Prefix every name of `inner` with "prefix." and append to `out`.
template <typename T>
void append_prefixed(NamedParameters<T>& out, const std::string& prefix,
                     const NamedParameters<T>& inner) {
  for (const auto& p : inner)
    out.push_back({prefix.empty() ? p.name : prefix + "." + p.name, p.param});
}

template <typename T>
void zero_grad(const NamedParameters<T>& params) {
  for (const auto& p : params) p.param->zero_grad();
}

// sum += the row sums of m (a bias gradient). Column by column: Eigen's rowwise().sum() of a
// column-major matrix is a strided scalar loop, this is vectorised.
template <typename T, typename Derived, typename Out>
void add_row_sums(const Eigen::MatrixBase<Derived>& m, Out&& sum) {
  Vec<T> acc = Vec<T>::Zero(m.rows());
  for (Eigen::Index j = 0; j < m.cols(); ++j) acc += m.col(j);
  sum += acc;
}

// Total number of scalars in a parameter list.
template <typename T>
Eigen::Index parameter_count(const NamedParameters<T>& params) {
  Eigen::Index n = 0;
  for (const auto& p : params) n += p.param->size();
  return n;
}

}  // namespace learning
