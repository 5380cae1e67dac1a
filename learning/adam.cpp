#include "learning/adam.h"

#include <cmath>
#include <stdexcept>

#include "learning/state_dict.h"

namespace learning {

template <typename T>
Adam<T>::Adam(std::vector<ParamGroup<T>> groups, AdamOptions options)
    : groups_(std::move(groups)), options_(options) {
  for (const auto& g : groups_) {
    std::vector<Moments> ms(g.params.size());
    for (size_t i = 0; i < g.params.size(); ++i) {
      const auto& value = g.params[i].param->value;
      ms[i].m = RowMat<T>::Zero(value.rows(), value.cols());
      ms[i].v = RowMat<T>::Zero(value.rows(), value.cols());
    }
    moments_.push_back(std::move(ms));
  }
}

template <typename T>
void Adam<T>::step() {
  const T beta1 = static_cast<T>(options_.beta1), beta2 = static_cast<T>(options_.beta2);
  const T eps = static_cast<T>(options_.eps);
  const T one_minus_beta1 = static_cast<T>(1.0 - options_.beta1);
  const T one_minus_beta2 = static_cast<T>(1.0 - options_.beta2);
  for (size_t gi = 0; gi < groups_.size(); ++gi) {
    const ParamGroup<T>& group = groups_[gi];
    for (size_t pi = 0; pi < group.params.size(); ++pi) {
      Parameter<T>& p = *group.params[pi].param;
      Moments& s = moments_[gi][pi];
      ++s.step;
      RowMat<T> grad = p.grad;
      if (group.weight_decay != 0.0) {
        if (options_.decoupled_weight_decay)
          p.value *= static_cast<T>(1.0 - group.lr * group.weight_decay);
        else
          grad += static_cast<T>(group.weight_decay) * p.value;
      }
      // exp_avg.mul_(beta1).add_(grad, alpha=1-beta1); exp_avg_sq.mul_(beta2).addcmul_(grad, grad,
      // value=1-beta2): the same operations in the same order.
      s.m = (s.m * beta1).array() + one_minus_beta1 * grad.array();
      s.v = (s.v * beta2).array() + (one_minus_beta2 * grad.array()) * grad.array();
      // Bias corrections in double, as Python floats in PyTorch.
      const double correction1 = 1.0 - std::pow(options_.beta1, static_cast<double>(s.step));
      const double correction2_sqrt =
          std::sqrt(1.0 - std::pow(options_.beta2, static_cast<double>(s.step)));
      const T step_size = static_cast<T>(group.lr / correction1);
      const RowMat<T> denom =
          (s.v.array().sqrt() / static_cast<T>(correction2_sqrt) + eps).matrix();
      p.value.array() -= step_size * (s.m.array() / denom.array());
    }
  }
}

template <typename T>
typename Adam<T>::Snapshot Adam<T>::snapshot() const {
  Snapshot out;
  for (const auto& p : parameters()) out.values.push_back(p.param->value);
  out.moments = moments_;
  return out;
}

template <typename T>
void Adam<T>::restore(const Snapshot& snapshot) {
  const NamedParameters<T> params = parameters();
  if (snapshot.values.size() != params.size() || snapshot.moments.size() != moments_.size())
    throw std::invalid_argument("Adam::restore: a snapshot of other parameters");
  for (size_t i = 0; i < params.size(); ++i) params[i].param->value = snapshot.values[i];
  moments_ = snapshot.moments;
}

template <typename T>
void Adam<T>::zero_grad() {
  for (const auto& g : groups_) learning::zero_grad(g.params);
}

template <typename T>
NamedParameters<T> Adam<T>::parameters() const {
  NamedParameters<T> out;
  for (const auto& g : groups_) out.insert(out.end(), g.params.begin(), g.params.end());
  return out;
}

template <typename T>
nlohmann::json Adam<T>::state_to_json() const {
  nlohmann::json j;
  j["format"] = "perceptfoam-adam";
  j["version"] = 1;
  j["options"] = {{"beta1", options_.beta1},
                  {"beta2", options_.beta2},
                  {"eps", options_.eps},
                  {"decoupled_weight_decay", options_.decoupled_weight_decay}};
  j["groups"] = nlohmann::json::array();
  for (size_t gi = 0; gi < groups_.size(); ++gi) {
    nlohmann::json g;
    g["lr"] = groups_[gi].lr;
    g["weight_decay"] = groups_[gi].weight_decay;
    g["params"] = nlohmann::json::object();
    for (size_t pi = 0; pi < groups_[gi].params.size(); ++pi) {
      const Moments& s = moments_[gi][pi];
      const auto& shape = groups_[gi].params[pi].param->shape;
      g["params"][groups_[gi].params[pi].name] = {{"step", s.step},
                                                  {"exp_avg", tensor_to_json(s.m, shape)},
                                                  {"exp_avg_sq", tensor_to_json(s.v, shape)}};
    }
    j["groups"].push_back(std::move(g));
  }
  return j;
}

template <typename T>
void Adam<T>::state_from_json(const nlohmann::json& j) {
  if (j.value("format", "") != "perceptfoam-adam")
    throw std::runtime_error("Adam state: not a perceptfoam-adam record");
  const auto& groups = j.at("groups");
  if (groups.size() != groups_.size())
    throw std::runtime_error("Adam state: " + std::to_string(groups.size()) + " groups, expected " +
                             std::to_string(groups_.size()));
  for (size_t gi = 0; gi < groups_.size(); ++gi) {
    const auto& g = groups[gi];
    const auto& params = g.at("params");
    if (params.size() != groups_[gi].params.size())
      throw std::runtime_error("Adam state: group " + std::to_string(gi) + " has " +
                               std::to_string(params.size()) + " tensors, expected " +
                               std::to_string(groups_[gi].params.size()));
    for (size_t pi = 0; pi < groups_[gi].params.size(); ++pi) {
      const std::string& name = groups_[gi].params[pi].name;
      if (!params.contains(name))
        throw std::runtime_error("Adam state: missing tensor '" + name + "'");
      const auto& shape = groups_[gi].params[pi].param->shape;
      const auto& p = params.at(name);
      moments_[gi][pi].step = p.at("step").get<int64_t>();
      tensor_from_json(p.at("exp_avg"), shape, moments_[gi][pi].m,
                       "Adam state '" + name + ".exp_avg'");
      tensor_from_json(p.at("exp_avg_sq"), shape, moments_[gi][pi].v,
                       "Adam state '" + name + ".exp_avg_sq'");
    }
    groups_[gi].lr = g.at("lr").get<double>();
    groups_[gi].weight_decay = g.at("weight_decay").get<double>();
  }
}

template <typename T>
double clip_grad_norm(const NamedParameters<T>& params, double max_norm) {
  double sum = 0.0;
  for (const auto& p : params) sum += static_cast<double>(p.param->grad.squaredNorm());
  const double norm = std::sqrt(sum);
  const double coefficient = max_norm / (norm + 1e-6);
  if (coefficient < 1.0)
    for (const auto& p : params) p.param->grad *= static_cast<T>(coefficient);
  return norm;
}

template class Adam<float>;
template class Adam<double>;
template double clip_grad_norm(const NamedParameters<float>&, double);
template double clip_grad_norm(const NamedParameters<double>&, double);

}  // namespace learning
