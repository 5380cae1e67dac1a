#include "driver/stages/training_data.hpp"

#include <cmath>
#include <filesystem>

#include "driver/core/dataset.hpp"
#include "driver/core/numbers.hpp"

namespace perceptfoam {

using nlohmann::json;

// ---- Data ----

Series loadSeries(const std::string& path, int taps) {
  if (!std::filesystem::exists(path)) throw TrainingError(path + ": data set not found");
  DataSet data;
  try {
    data = readDataSet(path);
  } catch (const std::exception& e) {
    throw TrainingError(e.what());
  }
  const auto fail = [&](const std::string& message) { throw TrainingError(path + ": " + message); };
  if (taps > 0 && data.nTaps != static_cast<size_t>(taps))
    fail("pressure 'p' has " + std::to_string(data.nTaps) + " taps per sample, the network needs " +
         std::to_string(taps));
  if (data.size() < 2) fail("has " + std::to_string(data.size()) + " samples, needs at least 2");
  Series s;
  s.path = path;
  s.name = std::filesystem::path(path).stem().string();
  s.time = data.time;
  s.obstacleY = data.obstacleY;
  s.obstacleCl = data.obstacleCl;
  s.agentCd = data.agentCd;
  s.manifest = data.manifest;
  const auto n = static_cast<Eigen::Index>(data.size());
  // Row-major (samples, taps) is column-major (taps, samples): the same memory.
  s.p = Eigen::Map<const learning::Mat<float>>(data.p.data(), Eigen::Index(data.nTaps), n);
  if (!s.p.allFinite()) fail("pressure 'p' has non-finite values");
  s.sampleInterval = (s.time.back() - s.time.front()) / double(n - 1);
  if (!(s.sampleInterval > 0)) fail("times do not increase");
  for (Eigen::Index i = 1; i < n; ++i) {
    const double dt = s.time[size_t(i)] - s.time[size_t(i - 1)];
    if (std::abs(dt - s.sampleInterval) > 1e-3 * s.sampleInterval)
      fail("uneven sample times: " + formatNumber(s.time[size_t(i - 1)]) + " then " +
           formatNumber(s.time[size_t(i)]) + " (mean interval " + formatNumber(s.sampleInterval) +
           ")");
  }
  return s;
}

std::uint64_t fingerprint(const Series& series) {
  std::uint64_t h = 1469598103934665603ULL;
  const auto mix = [&h](const void* data, size_t bytes) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < bytes; ++i) h = (h ^ b[i]) * 1099511628211ULL;
  };
  mix(series.p.data(), sizeof(float) * size_t(series.p.size()));
  mix(series.obstacleY.data(), sizeof(double) * series.obstacleY.size());
  return h;
}

// ---- Batches ----

BatchSchedule::BatchSchedule(int first, int last, int chunkLength, int chunks)
    : first_(first), last_(last), chunkLength_(chunkLength), chunks_(chunks) {
  if (last < first) throw std::invalid_argument("BatchSchedule: no window starts");
  if (chunkLength < 1 || chunks < 1) throw std::invalid_argument("BatchSchedule: empty chunks");
}

int BatchSchedule::batchesPerEpoch() const {
  const int n = last_ - first_ + 1;
  const int fitting = n / chunkLength_;  // with offset 0; an offset may cost one
  return std::max(1, fitting / chunks_);
}

void BatchSchedule::newEpoch(learning::Rng& rng) {
  ++epoch_;
  const int n = last_ - first_ + 1;
  order_.clear();
  nextBatch_ = 0;
  if (n < chunkLength_) {  // not one chunk fits: every start in one batch
    std::vector<int> all;
    for (int s = first_; s <= last_; ++s) all.push_back(s);
    order_.push_back(all);
    return;
  }
  const int offset = static_cast<int>(rng.below(uint64_t(chunkLength_)));
  std::vector<int> chunkStarts;
  for (int s = first_ + offset; s + chunkLength_ - 1 <= last_; s += chunkLength_)
    chunkStarts.push_back(s);
  if (chunkStarts.empty()) chunkStarts.push_back(first_);
  for (size_t i = chunkStarts.size(); i > 1; --i)  // Fisher-Yates
    std::swap(chunkStarts[i - 1], chunkStarts[size_t(rng.below(i))]);
  const size_t groups = std::max<size_t>(1, chunkStarts.size() / size_t(chunks_));
  const size_t perGroup = chunkStarts.size() < size_t(chunks_) ? chunkStarts.size() : chunks_;
  for (size_t g = 0; g < groups; ++g) {
    std::vector<int> starts;
    for (size_t c = 0; c < perGroup; ++c)
      for (int k = 0; k < chunkLength_; ++k) starts.push_back(chunkStarts[g * perGroup + c] + k);
    order_.push_back(starts);
  }
}

std::vector<int> BatchSchedule::next(learning::Rng& rng) {
  if (nextBatch_ >= order_.size()) newEpoch(rng);
  return order_[nextBatch_++];
}

json BatchSchedule::toJson() const {
  return {{"first", first_},   {"last", last_},   {"chunkLength", chunkLength_},
          {"chunks", chunks_}, {"epoch", epoch_}, {"nextBatch", nextBatch_},
          {"order", order_}};
}

void BatchSchedule::fromJson(const json& j) {
  first_ = j.at("first").get<int>();
  last_ = j.at("last").get<int>();
  chunkLength_ = j.at("chunkLength").get<int>();
  chunks_ = j.at("chunks").get<int>();
  epoch_ = j.at("epoch").get<int>();
  nextBatch_ = j.at("nextBatch").get<size_t>();
  order_ = j.at("order").get<std::vector<std::vector<int>>>();
}

std::vector<int> evenlySpaced(int first, int last, int count) {
  std::vector<int> out;
  const int n = last - first + 1;
  if (n <= 0 || count <= 0) return out;
  if (count >= n) {
    for (int s = first; s <= last; ++s) out.push_back(s);
    return out;
  }
  for (int i = 0; i < count; ++i)
    out.push_back(first + static_cast<int>((static_cast<long long>(i) * (n - 1)) /
                                           (count - 1 > 0 ? count - 1 : 1)));
  return out;
}

}  // namespace perceptfoam
