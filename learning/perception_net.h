// The perception network of docs/paper.md section 3, and the PyTorch twin's names for its tensors.
//
//   raw pressures p (taps, frames)
//     -> standardise: (p - mean) / std        (statistics of the training set, part of the model)
//     -> encoder: 5 circular Conv1d, ReLU after the first four     -> z (50 per frame)
//     -> gru: GRU(50 -> 64) over the w frames of a window           -> h_t (64 per window)
//     -> heads: named Linear stacks on h_t ("head1", "head2" predict z_{t+1}, z_{t+2})
//
// state_dict names: encoder.{0,2,4,6,8}.{weight,bias}; gru.{weight_ih_l0, weight_hh_l0,
// bias_ih_l0, bias_hh_l0}; a head of one Linear is "<name>.{weight,bias}" (an nn.Linear), a
// deeper head "<name>.{0,2,..}.{weight,bias}" (an nn.Sequential with activations between).
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "learning/conv1d.h"
#include "learning/gru.h"
#include "learning/rng.h"
#include "learning/sequential.h"
#include "learning/window_batch.h"

namespace learning {

struct ConvSpec {
  int out_channels, kernel, stride, padding;
};

enum class Activation { kReLU, kTanh };
std::string to_string(Activation a);
Activation activation_from_string(const std::string& name);

// A head: Linear layers of the given output sizes on h, `activation` between them (not after
// the last).
struct HeadSpec {
  std::string name;
  std::vector<int> sizes;
  Activation activation = Activation::kReLU;
};

struct PerceptionConfig {
  int taps = 200;
  std::vector<ConvSpec> convs = {
      {16, 10, 2, 4}, {32, 8, 2, 3}, {32, 7, 1, 3}, {16, 5, 1, 2}, {1, 3, 1, 1}};
  int hidden = 64;
  // The two pretraining heads; a perception, policy or value head is added with add_head.
  std::vector<HeadSpec> heads = {{"head1", {50}, Activation::kReLU},
                                 {"head2", {50}, Activation::kReLU}};

  // Length of z: channels times length of the last convolution's output.
  int latent_size() const;
  nlohmann::json to_json() const;
  static PerceptionConfig from_json(const nlohmann::json& j);
};

// Input standardisation p_std = (p - mean) / std, per tap (a global statistic is the same number
// in every tap).
template <typename T>
struct Standardisation {
  Vec<T> mean, std;
  static Standardisation identity(int taps);
  // Statistics of a (taps, frames) training set. per_tap = false (default) uses one mean and one
  // std over all taps and frames, which keeps the pressure distribution's shape round the
  // cylinder; per_tap = true standardises each tap on its own.
  static Standardisation fit(const Mat<T>& series, bool per_tap = false);
};

// The spatial encoder: standardisation plus the convolution stack.
template <typename T>
class SpatialEncoder {
 public:
  explicit SpatialEncoder(const PerceptionConfig& config);

  // Training forward: raw pressures (taps, frames) -> z (latent, frames). Keeps activations.
  Mat<T> forward(const Mat<T>& pressures);
  // dL/dz (latent, frames) -> dL/d(raw pressures) (taps, frames); accumulates parameter grads.
  Mat<T> backward(const Mat<T>& dz);
  // Inference without caching.
  Mat<T> infer(const Mat<T>& pressures) const;

  NamedParameters<T> parameters() { return convs_.parameters(); }
  void reset_parameters(Rng& rng) { convs_.reset_parameters(rng); }
  void clear_cache() { convs_.clear_cache(); }

  int taps() const { return taps_; }
  int latent_size() const { return latent_size_; }
  Standardisation<T> standardisation;

 private:
  Mat<T> standardise(const Mat<T>& pressures) const;
  int taps_, latent_size_;
  Sequential<T> convs_;
};

// The perception network: encoder + GRU + named heads, shared by pretraining, perception, PPO.
template <typename T>
class PerceptionNet {
 public:
  // PyTorch-default initialisation drawn from `seed` in parameter order.
  explicit PerceptionNet(const PerceptionConfig& config = {}, uint64_t seed = 0);

  // Adds a head on h (initialised from its own stream of `seed`); the name is its state_dict
  // prefix.
  void add_head(const HeadSpec& spec, uint64_t seed);
  bool has_head(const std::string& name) const;

  // ---- Training path (each forward caches for the matching backward) ----
  // Encodes the batch's distinct frames once and runs the GRU over its windows: h (hidden, B).
  Mat<T> hidden(const WindowBatch<T>& batch);
  // dL/dh -> accumulates encoder and GRU gradients; returns dL/d(raw pressures) of the batch's
  // frames (taps, frames), i.e. the input gradient used by the sensitivity maps. `extra_dz`
  // (latent, frames), when given, is added to the encoder gradient (gradients that reach z
  // directly, e.g. full-gradient pretraining targets).
  Mat<T> hidden_backward(const Mat<T>& dh, const Mat<T>* extra_dz = nullptr);
  // z of the batch's frames from the last hidden() call (latent, frames).
  const Mat<T>& latent() const { return z_; }

  Mat<T> head(const std::string& name, const Mat<T>& h);
  Mat<T> head_backward(const std::string& name, const Mat<T>& dy);
  Mat<T> head_infer(const std::string& name, const Mat<T>& h) const;

  // ---- Inference ----
  // h for each window of a batch, no caching.
  Mat<T> hidden_infer(const WindowBatch<T>& batch) const;
  // h for each window from already encoded frames z (latent, batch.frames.cols()).
  Mat<T> hidden_from_latent(const Mat<T>& z, const WindowBatch<T>& batch) const;

  // ---- Parameters (state_dict names, PyTorch registration order) ----
  NamedParameters<T> parameters();
  NamedParameters<T> encoder_parameters() { return prefixed("encoder", encoder.parameters()); }
  NamedParameters<T> gru_parameters() { return prefixed("gru", gru.parameters()); }
  NamedParameters<T> head_parameters(const std::string& name);
  // Encoder + GRU: the "perception layers" that pretraining transfers.
  NamedParameters<T> perception_parameters();
  void zero_grad();
  void clear_cache();

  const PerceptionConfig& config() const { return config_; }
  // meta entry of the weights file: architecture, standardisation, format version.
  nlohmann::json meta() const;

  SpatialEncoder<T> encoder;
  GRU<T> gru;
  // The standardisation of the labels the net's one head learns (perceive's standardiseLabels):
  // in the labels' units an output is y * std + mean. Empty vectors: none known (files of before
  // it was saved; pretraining and policy nets). In the weights file as the state_dict tensors
  // label_mean and label_std, shape [outputs of the head].
  Standardisation<T> label_standardisation;

 private:
  static NamedParameters<T> prefixed(const std::string& prefix, const NamedParameters<T>& in);
  Sequential<T>& head_net(const std::string& name);
  const Sequential<T>& head_net(const std::string& name) const;
  static Sequential<T> build_head(const HeadSpec& spec, int in_features);

  PerceptionConfig config_;
  std::vector<std::string> head_order_;
  std::map<std::string, Sequential<T>> heads_;
  // Cache of the last hidden() call.
  std::vector<int> input_frame_;
  int window_ = 0, frames_ = 0;
  Mat<T> z_;
};

}  // namespace learning
