#include "driver/stages/infer.hpp"

#include <algorithm>
#include <filesystem>

#include "driver/core/array_file.hpp"
#include "driver/core/manifest.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/state_dict.h"
#include "learning/window_batch.h"

namespace perceptfoam {
using nlohmann::json;

namespace {
constexpr int kBatch = 256;  // windows (or frames) per forward

// A head's dataset: in the labels' units (`units` "label") where the weights carry the labels'
// standardisation (label_mean, label_std), as the head outputs it ("standardised") otherwise.
NamedArray headArray(const learning::PerceptionNet<float>& net, const learning::HeadSpec& spec,
                     size_t rows) {
  NamedArray a{"heads/" + spec.name, rows, size_t(spec.sizes.back()), {}, true, {}};
  const learning::Standardisation<float>& labels = net.label_standardisation;
  if (labels.mean.size() == 0) {
    a.attributes.push_back({"units", "standardised"});
  } else {
    const std::vector<double> mean(labels.mean.data(), labels.mean.data() + labels.mean.size());
    const std::vector<double> std(labels.std.data(), labels.std.data() + labels.std.size());
    a.attributes.push_back({"units", "label"});
    a.attributes.push_back({"label_standardisation", json{{"mean", mean}, {"std", std}}.dump()});
  }
  return a;
}

// The head's outputs y (outputs, B) in the labels' units: y * label_std + label_mean.
learning::Mat<float> inLabelUnits(const learning::PerceptionNet<float>& net,
                                  learning::Mat<float> y) {
  const learning::Standardisation<float>& labels = net.label_standardisation;
  if (labels.mean.size() == 0) return y;
  return ((y.array().colwise() * labels.std.array()).colwise() + labels.mean.array()).matrix();
}

}  // namespace

InferResult runInfer(const InferOptions& o) {
  if (o.weights.empty() || o.data.empty() || o.out.empty())
    throw TrainingError("infer: --weights FILE, --data FILE.h5 and --out FILE.h5 are required");
  if (!std::filesystem::exists(o.weights))
    throw TrainingError(o.weights + ": weights file not found");
  if (o.window < 1) throw TrainingError("infer: --window must be >= 1");
  if (o.stride < 1) throw TrainingError("infer: --stride must be >= 1");
  const learning::PerceptionNet<float> net = learning::load_perception_net<float>(o.weights);
  const Series series = loadSeries(o.data, net.config().taps);
  if (series.frames() < o.window)
    throw TrainingError(o.data + ": has " + std::to_string(series.frames()) +
                        " samples, a window needs " + std::to_string(o.window));

  std::vector<int> starts;
  for (int s = 0; s + o.window <= series.frames(); s += o.stride) starts.push_back(s);
  const size_t n = starts.size();
  const size_t hidden = size_t(net.config().hidden);
  NamedArray time{"time", n, 0, {}, false, {}}, start{"window_start", n, 0, {}, false, {}};
  NamedArray h{"h", n, hidden, {}, true, {}};
  std::vector<NamedArray> heads;
  for (const learning::HeadSpec& spec : net.config().heads)
    heads.push_back(headArray(net, spec, n));
  for (size_t i = 0; i < n; i += kBatch) {
    const std::vector<int> part(starts.begin() + long(i),
                                starts.begin() + long(std::min(n, i + kBatch)));
    const auto batch = learning::make_window_batch(series.p, part, o.window);
    const learning::Mat<float> hb = net.hidden_infer(batch);
    for (size_t b = 0; b < part.size(); ++b) {
      time.values.push_back(series.time[size_t(part[b] + o.window - 1)]);
      start.values.push_back(part[b]);
      for (size_t k = 0; k < hidden; ++k) h.values.push_back(hb(long(k), long(b)));
    }
    for (size_t j = 0; j < heads.size(); ++j) {
      const learning::Mat<float> y =
          inLabelUnits(net, net.head_infer(net.config().heads[j].name, hb));
      for (long b = 0; b < y.cols(); ++b)
        for (long k = 0; k < y.rows(); ++k) heads[j].values.push_back(y(k, b));
    }
  }
  std::vector<NamedArray> arrays = {time, start, h};
  for (NamedArray& a : heads) arrays.push_back(std::move(a));
  if (o.latents) {
    const size_t frames = size_t(series.frames()), latent = size_t(net.config().latent_size());
    NamedArray z{"z", frames, latent, {}, true, {}};
    z.values.reserve(frames * latent);
    for (size_t f = 0; f < frames; f += kBatch) {
      const long count = long(std::min(frames - f, size_t(kBatch)));
      const learning::Mat<float> zb = net.encoder.infer(series.p.middleCols(long(f), count));
      for (long b = 0; b < zb.cols(); ++b)
        for (long k = 0; k < zb.rows(); ++k) z.values.push_back(zb(k, b));
    }
    arrays.push_back(std::move(z));
    arrays.push_back({"frame_time", frames, 0, series.time, false, {}});
  }
  json manifest =
      makeManifest({{"window", o.window}, {"stride", o.stride}}, std::nullopt, o.commandLine);
  manifest["stage"] = "infer";
  manifest["weights"] = o.weights;
  manifest["data"] = {
      {"path", o.data}, {"samples", series.frames()}, {"manifest", series.manifest}};
  writeArrayFile(o.out, "perceptfoam inference v1", manifest, arrays);
  InferResult r;
  r.windows = int(n), r.frames = series.frames();
  for (const learning::HeadSpec& spec : net.config().heads) r.heads.push_back(spec.name);
  return r;
}

}  // namespace perceptfoam
