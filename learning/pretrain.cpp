#include "learning/pretrain.h"

#include <stdexcept>

#include "learning/losses.h"

namespace learning {

std::string to_string(TargetMode mode) {
  switch (mode) {
    case TargetMode::kStopGradient:
      return "stop_gradient";
    case TargetMode::kFullGradient:
      return "full_gradient";
    case TargetMode::kEma:
      return "ema";
  }
  return "?";
}

TargetMode target_mode_from_string(const std::string& name) {
  if (name == "stop_gradient") return TargetMode::kStopGradient;
  if (name == "full_gradient") return TargetMode::kFullGradient;
  if (name == "ema") return TargetMode::kEma;
  throw std::invalid_argument("unknown pretraining target mode '" + name +
                              "' (expected stop_gradient, full_gradient or ema)");
}

namespace {

std::string head_name(int k) { return "head" + std::to_string(k + 1); }

template <typename T>
void check_batch(const PerceptionNet<T>& net, const WindowBatch<T>& batch, TargetMode mode,
                 const SpatialEncoder<T>* ema_target) {
  if (batch.future < 1) throw std::invalid_argument("pretraining needs a batch with future >= 1");
  for (int k = 0; k < batch.future; ++k)
    if (!net.has_head(head_name(k)))
      throw std::invalid_argument("pretraining needs a head '" + head_name(k) + "'");
  if (mode == TargetMode::kEma && !ema_target)
    throw std::invalid_argument("TargetMode::kEma needs an EMA target encoder");
}

// z of the given columns of batch.frames, through the encoder the targets come from.
template <typename T>
Mat<T> latents_of(const Mat<T>& online_z, const WindowBatch<T>& batch,
                  const std::vector<int>& columns, TargetMode mode,
                  const SpatialEncoder<T>* ema_target) {
  const auto n = static_cast<Eigen::Index>(columns.size());
  if (mode == TargetMode::kEma) {
    Mat<T> frames(batch.frames.rows(), n);
    for (Eigen::Index j = 0; j < n; ++j) frames.col(j) = batch.frames.col(columns[size_t(j)]);
    return ema_target->infer(frames);
  }
  Mat<T> z(online_z.rows(), n);
  for (Eigen::Index j = 0; j < n; ++j) z.col(j) = online_z.col(columns[size_t(j)]);
  return z;
}

// Target z of every (k, b), column k * B + b.
template <typename T>
Mat<T> target_latents(const Mat<T>& online_z, const WindowBatch<T>& batch, TargetMode mode,
                      const SpatialEncoder<T>* ema_target) {
  return latents_of(online_z, batch, batch.target_frame, mode, ema_target);
}

}  // namespace

template <typename T>
PretrainStats pretrain_forward_backward(PerceptionNet<T>& net, const WindowBatch<T>& batch,
                                        TargetMode mode, const SpatialEncoder<T>* ema_target) {
  check_batch(net, batch, mode, ema_target);
  const Eigen::Index B = batch.batch;
  const Mat<T> h = net.hidden(batch);
  const Mat<T> targets = target_latents(net.latent(), batch, mode, ema_target);
  const bool full = mode == TargetMode::kFullGradient;

  PretrainStats stats;
  Mat<T> dh = Mat<T>::Zero(h.rows(), B);
  Mat<T> dz_targets;
  if (full) dz_targets = Mat<T>::Zero(net.latent().rows(), net.latent().cols());
  Mat<T> d_prediction, d_target;
  for (int k = 0; k < batch.future; ++k) {
    const Mat<T> prediction = net.head(head_name(k), h);
    const Mat<T> target = targets.middleCols(k * B, B);
    const T cosine = mean_cosine(prediction, target, &d_prediction, full ? &d_target : nullptr);
    stats.loss -= static_cast<double>(cosine);
    if (k == 0) stats.cosine1 = static_cast<double>(cosine);
    if (k == 1) stats.cosine2 = static_cast<double>(cosine);
    dh += net.head_backward(head_name(k), Mat<T>(-d_prediction));  // loss = -cos
    if (full)
      for (Eigen::Index b = 0; b < B; ++b)
        dz_targets.col(batch.target_frame[k * B + b]) -= d_target.col(b);
  }
  stats.collapse = static_cast<double>(collapse_signal(Mat<T>(targets.leftCols(B))));
  net.hidden_backward(dh, full ? &dz_targets : nullptr);
  return stats;
}

template <typename T>
PretrainStats pretrain_evaluate(const PerceptionNet<T>& net, const WindowBatch<T>& batch,
                                TargetMode mode, const SpatialEncoder<T>* ema_target) {
  check_batch(net, batch, mode, ema_target);
  const Eigen::Index B = batch.batch;
  const Mat<T> z = net.encoder.infer(batch.frames);
  const Mat<T> h = net.hidden_from_latent(z, batch);
  const Mat<T> targets = target_latents(z, batch, mode, ema_target);
  PretrainStats stats;
  for (int k = 0; k < batch.future; ++k) {
    const T cosine = mean_cosine<T>(net.head_infer(head_name(k), h),
                                    Mat<T>(targets.middleCols(k * B, B)), nullptr, nullptr);
    stats.loss -= static_cast<double>(cosine);
    if (k == 0) stats.cosine1 = static_cast<double>(cosine);
    if (k == 1) stats.cosine2 = static_cast<double>(cosine);
  }
  stats.collapse = static_cast<double>(collapse_signal(Mat<T>(targets.leftCols(B))));
  // Persistence: each window's last input frame stands in for its future.
  const std::vector<int> last_frames(batch.input_frame.end() - B, batch.input_frame.end());
  const Mat<T> now = latents_of(z, batch, last_frames, mode, ema_target);
  for (int k = 0; k < batch.future && k < 2; ++k) {
    const T cosine = mean_cosine<T>(now, Mat<T>(targets.middleCols(k * B, B)), nullptr, nullptr);
    (k == 0 ? stats.persistence1 : stats.persistence2) = static_cast<double>(cosine);
  }
  return stats;
}

template <typename T>
void ema_update(SpatialEncoder<T>& target, SpatialEncoder<T>& online, double decay) {
  NamedParameters<T> t = target.parameters(), o = online.parameters();
  if (t.size() != o.size()) throw std::invalid_argument("ema_update: encoders differ");
  const T a = static_cast<T>(decay), b = static_cast<T>(1.0 - decay);
  for (size_t i = 0; i < t.size(); ++i) {
    if (t[i].param->value.size() != o[i].param->value.size())
      throw std::invalid_argument("ema_update: tensor '" + t[i].name + "' differs in shape");
    t[i].param->value = a * t[i].param->value + b * o[i].param->value;
  }
  target.standardisation = online.standardisation;
}

#define PERCEPTFOAM_INSTANTIATE(T)                                                           \
  template PretrainStats pretrain_forward_backward(PerceptionNet<T>&, const WindowBatch<T>&, \
                                                   TargetMode, const SpatialEncoder<T>*);    \
  template PretrainStats pretrain_evaluate(const PerceptionNet<T>&, const WindowBatch<T>&,   \
                                           TargetMode, const SpatialEncoder<T>*);            \
  template void ema_update(SpatialEncoder<T>&, SpatialEncoder<T>&, double);
PERCEPTFOAM_INSTANTIATE(float)
PERCEPTFOAM_INSTANTIATE(double)
#undef PERCEPTFOAM_INSTANTIATE

}  // namespace learning
