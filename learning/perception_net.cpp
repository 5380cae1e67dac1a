#include "learning/perception_net.h"

#include <cmath>
#include <stdexcept>

#include "learning/linear.h"
#include "learning/relu.h"
#include "learning/tanh.h"

namespace learning {

std::string to_string(Activation a) { return a == Activation::kReLU ? "relu" : "tanh"; }

Activation activation_from_string(const std::string& name) {
  if (name == "relu") return Activation::kReLU;
  if (name == "tanh") return Activation::kTanh;
  throw std::invalid_argument("unknown activation '" + name + "' (expected relu or tanh)");
}

int PerceptionConfig::latent_size() const {
  int length = taps, channels = 1;
  for (const auto& c : convs) {
    length = (length + 2 * c.padding - c.kernel) / c.stride + 1;
    channels = c.out_channels;
  }
  return length * channels;
}

nlohmann::json PerceptionConfig::to_json() const {
  nlohmann::json j;
  j["taps"] = taps;
  j["convs"] = nlohmann::json::array();
  for (const auto& c : convs)
    j["convs"].push_back({{"out_channels", c.out_channels},
                          {"kernel", c.kernel},
                          {"stride", c.stride},
                          {"padding", c.padding},
                          {"padding_mode", "circular"}});
  j["hidden"] = hidden;
  j["latent"] = latent_size();
  j["heads"] = nlohmann::json::array();
  for (const auto& h : heads)
    j["heads"].push_back(
        {{"name", h.name}, {"sizes", h.sizes}, {"activation", to_string(h.activation)}});
  return j;
}

PerceptionConfig PerceptionConfig::from_json(const nlohmann::json& j) {
  PerceptionConfig c;
  c.taps = j.at("taps").get<int>();
  c.convs.clear();
  for (const auto& s : j.at("convs"))
    c.convs.push_back({s.at("out_channels").get<int>(), s.at("kernel").get<int>(),
                       s.at("stride").get<int>(), s.at("padding").get<int>()});
  c.hidden = j.at("hidden").get<int>();
  c.heads.clear();
  for (const auto& h : j.at("heads"))
    c.heads.push_back({h.at("name").get<std::string>(), h.at("sizes").get<std::vector<int>>(),
                       activation_from_string(h.at("activation").get<std::string>())});
  return c;
}

// ---------------------------------------------------------------- Standardisation

template <typename T>
Standardisation<T> Standardisation<T>::identity(int taps) {
  return {Vec<T>::Zero(taps), Vec<T>::Ones(taps)};
}

template <typename T>
Standardisation<T> Standardisation<T>::fit(const Mat<T>& series, bool per_tap) {
  const Eigen::Index taps = series.rows();
  if (series.cols() < 2) throw std::invalid_argument("Standardisation::fit: need >= 2 frames");
  // Accumulate in double: 50,000 frames x 200 taps in float would lose digits.
  const Eigen::MatrixXd s = series.template cast<double>();
  Standardisation<T> out;
  if (per_tap) {
    const Eigen::VectorXd mean = s.rowwise().mean();
    const Eigen::VectorXd var =
        (s.colwise() - mean).array().square().rowwise().sum() / static_cast<double>(s.cols());
    out.mean = mean.cast<T>();
    out.std = var.array().sqrt().max(1e-12).matrix().cast<T>();
  } else {
    const double mean = s.mean();
    const double var = (s.array() - mean).square().mean();
    out.mean = Vec<T>::Constant(taps, static_cast<T>(mean));
    out.std = Vec<T>::Constant(taps, static_cast<T>(std::max(std::sqrt(var), 1e-12)));
  }
  return out;
}

// ---------------------------------------------------------------- SpatialEncoder

template <typename T>
SpatialEncoder<T>::SpatialEncoder(const PerceptionConfig& config)
    : standardisation(Standardisation<T>::identity(config.taps)),
      taps_(config.taps),
      latent_size_(config.latent_size()) {
  int channels = 1, length = config.taps;
  for (size_t i = 0; i < config.convs.size(); ++i) {
    const ConvSpec& c = config.convs[i];
    auto& conv = convs_.template add<Conv1d<T>>(channels, c.out_channels, c.kernel, c.stride,
                                                c.padding, length);
    channels = c.out_channels;
    length = conv.output_length();
    if (i + 1 < config.convs.size()) convs_.template add<ReLU<T>>();
  }
}

template <typename T>
Mat<T> SpatialEncoder<T>::standardise(const Mat<T>& pressures) const {
  if (pressures.rows() != taps_)
    throw std::invalid_argument("SpatialEncoder: frames have " + std::to_string(pressures.rows()) +
                                " taps, expected " + std::to_string(taps_));
  return ((pressures.colwise() - standardisation.mean).array().colwise() /
          standardisation.std.array())
      .matrix();
}

template <typename T>
Mat<T> SpatialEncoder<T>::forward(const Mat<T>& pressures) {
  Mat<T> x = standardise(pressures);
  const Eigen::Index frames = x.cols();
  x.resize(1, frames * taps_);  // same memory: (1, frames * taps), see tensor.h
  Mat<T> z = convs_.forward(x);
  z.resize(latent_size_, frames);
  return z;
}

template <typename T>
Mat<T> SpatialEncoder<T>::infer(const Mat<T>& pressures) const {
  Mat<T> x = standardise(pressures);
  const Eigen::Index frames = x.cols();
  x.resize(1, frames * taps_);
  Mat<T> z;
  convs_.infer(x, z);
  z.resize(latent_size_, frames);
  return z;
}

template <typename T>
Mat<T> SpatialEncoder<T>::backward(const Mat<T>& dz) {
  const Eigen::Index frames = dz.cols();
  const auto& last = static_cast<const Conv1d<T>&>(convs_.layer(convs_.size() - 1));
  Mat<T> dy = dz;
  dy.resize(last.out_channels(), frames * last.output_length());
  Mat<T> dx = convs_.backward(dy);
  dx.resize(taps_, frames);
  return (dx.array().colwise() / standardisation.std.array()).matrix();
}

// ---------------------------------------------------------------- PerceptionNet

template <typename T>
PerceptionNet<T>::PerceptionNet(const PerceptionConfig& config, uint64_t seed)
    : encoder(config), gru(config.latent_size(), config.hidden), config_(config) {
  Rng rng(seed);
  encoder.reset_parameters(rng);
  gru.reset_parameters(rng);
  const std::vector<HeadSpec> heads = config.heads;
  config_.heads.clear();
  for (const auto& spec : heads) {
    Sequential<T> net = build_head(spec, config.hidden);
    net.reset_parameters(rng);
    heads_.emplace(spec.name, std::move(net));
    head_order_.push_back(spec.name);
    config_.heads.push_back(spec);
  }
}

template <typename T>
Sequential<T> PerceptionNet<T>::build_head(const HeadSpec& spec, int in_features) {
  if (spec.sizes.empty()) throw std::invalid_argument("head '" + spec.name + "' has no layers");
  Sequential<T> net;
  int in = in_features;
  for (size_t i = 0; i < spec.sizes.size(); ++i) {
    net.template add<Linear<T>>(in, spec.sizes[i]);
    in = spec.sizes[i];
    if (i + 1 < spec.sizes.size()) {
      if (spec.activation == Activation::kReLU)
        net.template add<ReLU<T>>();
      else
        net.template add<Tanh<T>>();
    }
  }
  return net;
}

template <typename T>
void PerceptionNet<T>::add_head(const HeadSpec& spec, uint64_t seed) {
  if (spec.name.empty() || spec.name == "encoder" || spec.name == "gru" || spec.name == "meta" ||
      has_head(spec.name))
    throw std::invalid_argument("add_head: the name '" + spec.name + "' is taken or reserved");
  Sequential<T> net = build_head(spec, config_.hidden);
  Rng rng(seed);
  net.reset_parameters(rng);
  heads_.emplace(spec.name, std::move(net));
  head_order_.push_back(spec.name);
  config_.heads.push_back(spec);
}

template <typename T>
bool PerceptionNet<T>::has_head(const std::string& name) const {
  return heads_.count(name) > 0;
}

template <typename T>
Sequential<T>& PerceptionNet<T>::head_net(const std::string& name) {
  auto it = heads_.find(name);
  if (it == heads_.end()) throw std::invalid_argument("PerceptionNet has no head '" + name + "'");
  return it->second;
}

template <typename T>
const Sequential<T>& PerceptionNet<T>::head_net(const std::string& name) const {
  auto it = heads_.find(name);
  if (it == heads_.end()) throw std::invalid_argument("PerceptionNet has no head '" + name + "'");
  return it->second;
}

namespace {
template <typename T>
Mat<T> gather_columns(const Mat<T>& source, const std::vector<int>& index) {
  Mat<T> out(source.rows(), static_cast<Eigen::Index>(index.size()));
  for (size_t j = 0; j < index.size(); ++j)
    out.col(static_cast<Eigen::Index>(j)) = source.col(index[j]);
  return out;
}
}  // namespace

template <typename T>
Mat<T> PerceptionNet<T>::hidden(const WindowBatch<T>& batch) {
  z_ = encoder.forward(batch.frames);
  input_frame_ = batch.input_frame;
  window_ = batch.window;
  frames_ = static_cast<int>(batch.frames.cols());
  return gru.forward(gather_columns(z_, batch.input_frame), batch.window);
}

template <typename T>
Mat<T> PerceptionNet<T>::hidden_backward(const Mat<T>& dh, const Mat<T>* extra_dz) {
  const Mat<T> dx = gru.backward(dh);
  Mat<T> dz = Mat<T>::Zero(z_.rows(), frames_);
  if (extra_dz) {
    if (extra_dz->rows() != dz.rows() || extra_dz->cols() != dz.cols())
      throw std::invalid_argument("hidden_backward: extra_dz has the wrong shape");
    dz = *extra_dz;
  }
  // A frame used by several windows receives the sum of their gradients.
  for (size_t j = 0; j < input_frame_.size(); ++j)
    dz.col(input_frame_[j]) += dx.col(static_cast<Eigen::Index>(j));
  return encoder.backward(dz);
}

template <typename T>
Mat<T> PerceptionNet<T>::hidden_infer(const WindowBatch<T>& batch) const {
  return hidden_from_latent(encoder.infer(batch.frames), batch);
}

template <typename T>
Mat<T> PerceptionNet<T>::hidden_from_latent(const Mat<T>& z, const WindowBatch<T>& batch) const {
  const Mat<T> x = gather_columns(z, batch.input_frame);
  const int B = batch.batch;
  Mat<T> h = Mat<T>::Zero(config_.hidden, B);
  for (int t = 0; t < batch.window; ++t)
    gru.step(x.middleCols(static_cast<Eigen::Index>(t) * B, B), h);
  return h;
}

template <typename T>
Mat<T> PerceptionNet<T>::head(const std::string& name, const Mat<T>& h) {
  return head_net(name).forward(h);
}

template <typename T>
Mat<T> PerceptionNet<T>::head_backward(const std::string& name, const Mat<T>& dy) {
  return head_net(name).backward(dy);
}

template <typename T>
Mat<T> PerceptionNet<T>::head_infer(const std::string& name, const Mat<T>& h) const {
  Mat<T> y;
  head_net(name).infer(h, y);
  return y;
}

template <typename T>
NamedParameters<T> PerceptionNet<T>::prefixed(const std::string& prefix,
                                              const NamedParameters<T>& in) {
  NamedParameters<T> out;
  append_prefixed(out, prefix, in);
  return out;
}

template <typename T>
NamedParameters<T> PerceptionNet<T>::head_parameters(const std::string& name) {
  Sequential<T>& net = head_net(name);
  NamedParameters<T> params = net.parameters();
  if (net.size() == 1)  // a lone Linear is an nn.Linear in the twin: "head1.weight"
    for (auto& p : params) p.name = p.name.substr(2);
  return prefixed(name, params);
}

template <typename T>
NamedParameters<T> PerceptionNet<T>::perception_parameters() {
  NamedParameters<T> out = encoder_parameters();
  for (const auto& p : gru_parameters()) out.push_back(p);
  return out;
}

template <typename T>
NamedParameters<T> PerceptionNet<T>::parameters() {
  NamedParameters<T> out = perception_parameters();
  for (const auto& name : head_order_)
    for (const auto& p : head_parameters(name)) out.push_back(p);
  return out;
}

template <typename T>
void PerceptionNet<T>::zero_grad() {
  learning::zero_grad(parameters());
}

template <typename T>
void PerceptionNet<T>::clear_cache() {
  encoder.clear_cache();
  gru.clear_cache();
  for (auto& [name, net] : heads_) net.clear_cache();
  z_.resize(0, 0);
}

template <typename T>
nlohmann::json PerceptionNet<T>::meta() const {
  nlohmann::json j;
  j["format"] = "perceptfoam-state-dict";
  j["version"] = 1;
  j["architecture"] = config_.to_json();
  std::vector<double> mean(
      encoder.standardisation.mean.data(),
      encoder.standardisation.mean.data() + encoder.standardisation.mean.size());
  std::vector<double> std(encoder.standardisation.std.data(),
                          encoder.standardisation.std.data() + encoder.standardisation.std.size());
  j["standardisation"] = {{"mean", mean}, {"std", std}};
  return j;
}

template struct Standardisation<float>;
template struct Standardisation<double>;
template class SpatialEncoder<float>;
template class SpatialEncoder<double>;
template class PerceptionNet<float>;
template class PerceptionNet<double>;

}  // namespace learning
