// Damaged weights files (encoder.json) and data files (.h5): every reader must refuse them with an
// error naming the file, or (for a byte the file does not use) read exactly the original; none
// may read other numbers.
#include <gtest/gtest.h>

#include <sstream>

#include "driver/core/dataset.hpp"
#include "driver/stages/rl.hpp"
#include "driver/stages/training_data.hpp"
#include "learning/perception_net.h"
#include "learning/state_dict.h"
#include "tests/faults/fault_util.hpp"
#include "tests/faults/stages.hpp"

namespace perceptfoam {
namespace {

using namespace faults;

bool sameParameters(learning::PerceptionNet<float>& a, learning::PerceptionNet<float>& b) {
  const auto pa = a.parameters(), pb = b.parameters();
  if (pa.size() != pb.size()) return false;
  for (size_t i = 0; i < pa.size(); ++i)
    if (pa[i].param->value != pb[i].param->value) return false;
  return a.encoder.standardisation.mean == b.encoder.standardisation.mean &&
         a.encoder.standardisation.std == b.encoder.standardisation.std;
}

TEST(WeightsFile, DamagedWeightsAreRefusedNamingTheFileByEveryReader) {
  TempFolder dir;
  const std::string good = dir.file("good.json");
  learning::PerceptionNet<float> original(learning::PerceptionConfig{}, 3);
  original.encoder.standardisation.mean.setConstant(0.25f);
  learning::save_weights(good, original);
  const std::string rlConfig = writeJson(dir.file("rl.json"), tinyRlConfig());

  std::vector<Damage> damages = textDamages();
  damages.push_back({"valid JSON, not a weights file",
                     [](const std::string&) { return std::string("{\"encoder.0.weight\": 1}"); }});
  int runs = 0, survived = 0, lost = 0;
  for (const Damage& damage : damages) {
    const std::string path = dir.file("encoder-" + std::to_string(runs / 3) + ".json");
    writeText(path, damage.apply(readText(good)));
    // The three readers: sensitivity (load_perception_net), perceive (encoder + GRU into a fresh
    // net), rl --weights (the synthetic environment; refused before any episode).
    for (const char* reader : {"sensitivity", "perceive", "rl"}) {
      SCOPED_TRACE(damage.name + " / " + reader);
      ++runs;
      learning::PerceptionNet<float> loaded(learning::PerceptionConfig{}, 3);
      std::string error;
      if (std::string(reader) == "sensitivity") {
        error = errorOf([&] { loaded = learning::load_perception_net<float>(path); });
      } else if (std::string(reader) == "perceive") {
        error = errorOf([&] {
          learning::load_weights(path, loaded, learning::LoadOptions{{"encoder", "gru"}});
        });
      } else {
        std::ostringstream log;
        RlOptions o = syntheticRl(dir.file("rl"), rlConfig, log);
        o.encoders = {"pretrained"};
        o.weights = path;
        o.stopAfterEpisode = 1;
        error = errorOf([&] { runRl(o); });
        fs::remove_all(dir.file("rl/pretrained-seed0"));
      }
      const bool refused = error != "(no error)";
      const bool named = refused && contains(error, path);
      EXPECT_TRUE(named) << error;
      // Accepted: only harmless if it read the original numbers (rl cannot be checked: lost).
      const bool harmless =
          !refused && std::string(reader) != "rl" && sameParameters(loaded, original);
      survived += named || harmless;
      lost += !refused && !harmless;
    }
  }
  recordFault("damaged weights file encoder.json (6 kinds x 3 readers)", runs, survived, lost);
}

bool sameData(const DataSet& a, const DataSet& b) {
  const auto same = [](const std::vector<double>& x, const std::vector<double>& y) {
    if (x.size() != y.size()) return false;
    for (size_t i = 0; i < x.size(); ++i)
      if (!(x[i] == y[i] || (std::isnan(x[i]) && std::isnan(y[i])))) return false;
    return true;
  };
  return same(a.time, b.time) && same(a.agentY, b.agentY) && same(a.obstacleY, b.obstacleY) &&
         same(a.agentCd, b.agentCd) && same(a.agentCl, b.agentCl) &&
         same(a.obstacleCd, b.obstacleCd) && same(a.obstacleCl, b.obstacleCl) &&
         a.nTaps == b.nTaps && a.p == b.p && a.manifest == b.manifest;
}

// Truncations, garbage and single flipped bits all over the file: each read is refused naming the
// file (the checksums), or gives the original (a byte no structure uses).
TEST(DataFile, DamagedDataSetsAreRefusedNamingTheFile) {
  TempFolder dir;
  const std::string good = dir.file("train.h5");
  writeDataSet(good, waveDataSet(300));
  const DataSet original = readDataSet(good);
  const std::string bytes = readText(good);
  ASSERT_GT(bytes.size(), 4096u);

  std::vector<Damage> damages = {
      {"truncated to half", [](const std::string& b) { return b.substr(0, b.size() / 2); }},
      {"last 100 bytes cut", [](const std::string& b) { return b.substr(0, b.size() - 100); }},
      {"emptied", [](const std::string&) { return std::string(); }},
      {"garbage in the middle", overwriteMiddle},
      {"not HDF5 at all", [](const std::string&) { return std::string("{\"p\": [1, 2]}"); }},
  };
  // One flipped bit at 96 places spread over the whole file (header, metadata, every dataset).
  const int flips = 96;
  for (int k = 0; k < flips; ++k) {
    const size_t at = (bytes.size() - 1) * size_t(k) / size_t(flips - 1);
    damages.push_back({"bit flipped at byte " + std::to_string(at), [at](const std::string& b) {
                         std::string out = b;
                         out[at] = char(out[at] ^ 0x10);
                         return out;
                       }});
  }
  int runs = 0, survived = 0, lost = 0, harmlessFlips = 0;
  for (const Damage& damage : damages) {
    SCOPED_TRACE(damage.name);
    const std::string path = dir.file("damaged.h5");
    writeText(path, damage.apply(bytes));
    ++runs;
    DataSet read;
    const std::string error = errorOf([&] { read = readDataSet(path); });
    const bool named = error != "(no error)" && error.rfind(path + ": ", 0) == 0;
    const bool harmless = error == "(no error)" && sameData(read, original);
    EXPECT_TRUE(named || harmless) << error;
    // The learning stages' reader says the same.
    if (!harmless) {
      EXPECT_TRUE(contains(errorOf([&] { loadSeries(path, 200); }), path));
    }
    survived += named || harmless;
    lost += error == "(no error)" && !harmless;
    harmlessFlips += harmless;
  }
  std::cout << "data file: " << runs << " damaged copies, " << harmlessFlips
            << " read as the original (unused bytes), the others refused" << std::endl;
  recordFault("damaged data file .h5 (5 kinds + 96 bit flips)", runs, survived, lost);
}

}  // namespace
}  // namespace perceptfoam
