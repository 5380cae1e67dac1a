// Weights files: the state_dict layout, bit-exact round trips, partial loads, and each bad-file
// case's message.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "learning/state_dict.h"

namespace learning {
namespace {

namespace fs = std::filesystem;

class WeightsFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("perceptfoam-weights-" +
            std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  // Writes `j` and expects load_weights to fail with a message containing each of `needles`.
  void expect_load_error(const nlohmann::json& j, const std::vector<std::string>& needles) {
    const std::string file = path("bad.json");
    write_json_file(file, j);
    PerceptionNet<float> net;
    try {
      load_weights(file, net);
      FAIL() << "loading should have failed";
    } catch (const std::runtime_error& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(file), std::string::npos) << message;
      for (const auto& needle : needles)
        EXPECT_NE(message.find(needle), std::string::npos) << message;
    }
  }

  fs::path dir_;
};

template <typename T>
void expect_identical(PerceptionNet<T>& a, PerceptionNet<T>& b) {
  auto pa = a.parameters(), pb = b.parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_EQ(pa[i].name, pb[i].name);
    // Bitwise: memcmp, so that -0.0 vs 0.0 or NaN payloads would also be caught.
    ASSERT_EQ(pa[i].param->size(), pb[i].param->size());
    EXPECT_EQ(std::memcmp(pa[i].param->value.data(), pb[i].param->value.data(),
                          sizeof(T) * static_cast<size_t>(pa[i].param->size())),
              0)
        << pa[i].name;
  }
  EXPECT_EQ(a.encoder.standardisation.mean, b.encoder.standardisation.mean);
  EXPECT_EQ(a.encoder.standardisation.std, b.encoder.standardisation.std);
}

TEST_F(WeightsFile, RoundTripIsBitExactInFloatAndDouble) {
  PerceptionNet<float> net(PerceptionConfig{}, 7);
  net.add_head({"perception", {32, 1}, Activation::kTanh}, 8);
  net.encoder.standardisation.mean.setConstant(0.123456789f);
  net.encoder.standardisation.std.setConstant(0.987654321f);
  net.gru.bias_hh.value(0, 0) = -0.0f;
  net.gru.bias_hh.value(1, 0) = 1e-38f;  // near the smallest normal float
  save_weights(path("w.json"), net);
  PerceptionNet<float> loaded = load_perception_net<float>(path("w.json"));
  expect_identical(net, loaded);
  EXPECT_TRUE(loaded.has_head("perception"));
  EXPECT_TRUE(std::signbit(loaded.gru.bias_hh.value(0, 0)));

  PerceptionNet<double> dnet(PerceptionConfig{}, 9);
  Rng rng(10);
  for (auto& p : dnet.parameters())
    for (Eigen::Index i = 0; i < p.param->size(); ++i)
      p.param->value.data()[i] = rng.normal() * 1e-3;
  save_weights(path("d.json"), dnet);
  PerceptionNet<double> dloaded(PerceptionConfig{}, 11);
  load_weights(path("d.json"), dloaded);
  expect_identical(dnet, dloaded);
}

TEST_F(WeightsFile, LayoutIsPyTorchStateDict) {
  PerceptionNet<float> net(PerceptionConfig{}, 1);
  save_weights(path("w.json"), net);
  const nlohmann::json j = read_json_file(path("w.json"));
  EXPECT_EQ(j.at("encoder.2.weight").at("shape"), nlohmann::json({32, 16, 8}));
  EXPECT_EQ(j.at("gru.weight_ih_l0").at("shape"), nlohmann::json({192, 50}));
  EXPECT_EQ(j.at("head2.bias").at("shape"), nlohmann::json({50}));
  EXPECT_EQ(j.at("encoder.0.weight").at("data").size(), 160u);
  // Row-major: data[c * 10 + k] of output channel 0 is weight[0][c][k].
  EXPECT_EQ(j.at("encoder.2.weight").at("data")[5].get<float>(),
            net.encoder_parameters()[2].param->value(0, 5));
  EXPECT_EQ(j.at("meta").at("format"), "perceptfoam-state-dict");
  EXPECT_EQ(j.at("meta").at("version"), 1);
  EXPECT_EQ(j.at("meta").at("architecture").at("hidden"), 64);
  EXPECT_EQ(j.at("meta").at("standardisation").at("mean").size(), 200u);
  // The input standardisation, also as tensors (the twin's persistent buffers).
  EXPECT_EQ(j.at("input_mean").at("shape"), nlohmann::json({200}));
  EXPECT_EQ(j.at("input_std").at("data").size(), 200u);
  EXPECT_EQ(j.size(), 1u + 18u + 2u);
}

TEST_F(WeightsFile, StandardisationTensorsWinOverMetaAndOlderFilesLoad) {
  PerceptionNet<float> net(PerceptionConfig{}, 1);
  net.encoder.standardisation.mean.setConstant(0.25f);
  net.encoder.standardisation.std.setConstant(2.0f);
  save_weights(path("w.json"), net);
  nlohmann::json j = read_json_file(path("w.json"));
  j["meta"].erase("checksum");
  j["input_mean"]["data"][7] = 1.5;  // edited, as PyTorch would write it back
  write_json_file(path("edited.json"), j);
  PerceptionNet<float> edited = load_perception_net<float>(path("edited.json"));
  EXPECT_EQ(edited.encoder.standardisation.mean(7), 1.5f);
  EXPECT_EQ(edited.encoder.standardisation.mean(8), 0.25f);
  EXPECT_EQ(edited.encoder.standardisation.std(0), 2.0f);
  // A file of before the tensors: the standardisation from meta.
  j.erase("input_mean"), j.erase("input_std");
  write_json_file(path("old.json"), j);
  EXPECT_EQ(load_perception_net<float>(path("old.json")).encoder.standardisation.mean(7), 0.25f);
  j = read_json_file(path("w.json"));
  j["input_std"]["data"][3] = 0.0;
  j["meta"].erase("checksum");
  write_json_file(path("zero.json"), j);
  EXPECT_THROW(load_perception_net<float>(path("zero.json")), std::runtime_error);
}

// The labels' standardisation of a one-head net (perceive's standardiseLabels) travels as the
// tensors label_mean / label_std, shape [outputs]; a file without them loads with none; they are
// checked by name, shape and sign, and a partial load of the encoder ignores them.
TEST_F(WeightsFile, LabelStandardisationTensorsRoundTripAndAreChecked) {
  PerceptionConfig config;
  config.heads = {{"perception", {16, 2}, Activation::kReLU}};
  PerceptionNet<float> net(config, 1);
  EXPECT_EQ(net_to_json(net).count("label_mean"), 0u);  // none set: none written
  net.label_standardisation.mean = Vec<float>::Constant(2, -0.35f);
  net.label_standardisation.std = Vec<float>::Constant(2, 0.08f);
  net.label_standardisation.mean(1) = 4.0f;
  save_weights(path("p.json"), net);
  nlohmann::json j = read_json_file(path("p.json"));
  EXPECT_EQ(j.at("label_mean").at("shape"), nlohmann::json({2}));
  EXPECT_EQ(j.at("label_std").at("data")[1].get<float>(), 0.08f);
  const PerceptionNet<float> back = load_perception_net<float>(path("p.json"));
  ASSERT_EQ(back.label_standardisation.mean.size(), 2);
  EXPECT_EQ(back.label_standardisation.mean(1), 4.0f);
  EXPECT_EQ(back.label_standardisation.std(0), 0.08f);
  // Without them (a file of before): loads, with none.
  j["meta"].erase("checksum");
  nlohmann::json old = j;
  old.erase("label_mean"), old.erase("label_std");
  write_json_file(path("old.json"), old);
  EXPECT_EQ(load_perception_net<float>(path("old.json")).label_standardisation.mean.size(), 0);
  // The encoder alone into another net: they are the head's, not loaded, not refused.
  PerceptionNet<float> other(config, 2);
  load_weights(path("p.json"), other, LoadOptions{{"encoder", "gru"}});
  EXPECT_EQ(other.label_standardisation.mean.size(), 0);
  const auto error = [&](const nlohmann::json& file) {
    write_json_file(path("bad.json"), file);
    try {
      load_perception_net<float>(path("bad.json"));
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("loaded");
  };
  nlohmann::json bad = j;
  bad.erase("label_std");
  EXPECT_EQ(error(bad), path("bad.json") + ": tensor 'label_mean' without 'label_std'");
  bad = j;
  bad["label_std"] = {{"shape", {3}}, {"data", {1, 1, 1}}};
  EXPECT_NE(error(bad).find(path("bad.json") + ": tensor 'label_std'"), std::string::npos)
      << error(bad);
  bad = j;
  bad["label_std"]["data"][1] = 0.0;
  EXPECT_EQ(error(bad), path("bad.json") + ": tensor 'label_std' value 1 is not positive");
  // Two heads: whose labels would they be? Refused.
  PerceptionNet<float> two(PerceptionConfig{}, 1);
  nlohmann::json t = net_to_json(two);
  t["label_mean"] = j["label_mean"], t["label_std"] = j["label_std"];
  EXPECT_NE(error(t).find("belong to a net of one head; this one has 2"), std::string::npos)
      << error(t);
}

TEST_F(WeightsFile, AnEditedFileIsRefusedWithTheWayOutAndLoadsOnceRestamped) {
  PerceptionNet<float> net(PerceptionConfig{}, 1);
  save_weights(path("w.json"), net);
  nlohmann::json j = read_json_file(path("w.json"));
  j["head1.bias"]["data"][0] = 0.75;  // edited with the old meta.checksum kept
  write_json_file(path("w.json"), j);
  try {
    load_perception_net<float>(path("w.json"));
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("checksum mismatch"), std::string::npos) << m;
    EXPECT_NE(m.find("driver restamp-weights " + path("w.json")), std::string::npos) << m;
  }
  const std::string checksum = restamp_weights(path("w.json"));
  EXPECT_EQ(read_json_file(path("w.json")).at("meta").at("checksum"), checksum);
  EXPECT_FLOAT_EQ(
      load_perception_net<float>(path("w.json")).head_parameters("head1")[1].param->value(0, 0),
      0.75f);
  // Re-stamping does not vouch for a file that does not load.
  j.erase("gru.weight_hh_l0");
  write_json_file(path("broken.json"), j);
  EXPECT_THROW(restamp_weights(path("broken.json")), std::runtime_error);
}

TEST_F(WeightsFile, PartialLoadTakesThePretrainedPerceptionLayers) {
  PerceptionNet<float> pretrained(PerceptionConfig{}, 1);
  pretrained.encoder.standardisation.mean.setConstant(3.0f);
  save_weights(path("pre.json"), pretrained);
  PerceptionConfig config;
  config.heads = {{"policy", {2}, Activation::kReLU}};
  PerceptionNet<float> policy(config, 2);
  const RowMat<float> head_before = policy.head_parameters("policy")[0].param->value;
  load_weights(path("pre.json"), policy, LoadOptions{{"encoder", "gru"}, true});
  EXPECT_EQ(policy.gru.weight_hh.value, pretrained.gru.weight_hh.value);
  EXPECT_EQ(policy.encoder_parameters()[4].param->value,
            pretrained.encoder_parameters()[4].param->value);
  EXPECT_EQ(policy.head_parameters("policy")[0].param->value, head_before);
  EXPECT_EQ(policy.encoder.standardisation.mean(0), 3.0f);
  // Strict load of the same file into the policy net fails: head1/head2 unexpected, policy missing.
  try {
    load_weights(path("pre.json"), policy);
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("unexpected tensor 'head1.weight'"), std::string::npos) << m;
    EXPECT_NE(m.find("missing tensor 'policy.weight'"), std::string::npos) << m;
  }
}

TEST_F(WeightsFile, CheckpointJsonRestoresWeightsAndStandardisation) {
  PerceptionNet<float> net(PerceptionConfig{}, 3);
  net.encoder.standardisation.mean.setConstant(-1.25f);
  net.encoder.standardisation.std.setConstant(0.5f);
  const nlohmann::json checkpoint = {{"net", net_to_json(net)}, {"step", 17}};
  write_json_file(path("ck.json"), checkpoint);
  PerceptionNet<float> resumed(PerceptionConfig{}, 4);
  const nlohmann::json back = read_json_file(path("ck.json"));
  load_net_json(back.at("net"), resumed, path("ck.json"));
  expect_identical(net, resumed);
  EXPECT_EQ(back.at("step"), 17);
}

TEST_F(WeightsFile, MissingTensorIsNamed) {
  PerceptionNet<float> net;
  nlohmann::json j = state_dict_to_json(net.parameters(), net.meta());
  j.erase("gru.bias_hh_l0");
  expect_load_error(j, {"missing tensor 'gru.bias_hh_l0'"});
}

TEST_F(WeightsFile, ExtraTensorIsNamed) {
  PerceptionNet<float> net;
  nlohmann::json j = state_dict_to_json(net.parameters(), net.meta());
  j["encoder.10.weight"] = {{"shape", {1}}, {"data", {0.5}}};
  expect_load_error(j, {"unexpected tensor 'encoder.10.weight'"});
}

TEST_F(WeightsFile, MisShapedTensorIsNamedWithBothShapes) {
  PerceptionNet<float> net;
  nlohmann::json j = state_dict_to_json(net.parameters(), net.meta());
  j["encoder.4.weight"]["shape"] = {32, 32, 6};
  expect_load_error(j, {"tensor 'encoder.4.weight' has shape [32, 32, 6], expected [32, 32, 7]"});
}

TEST_F(WeightsFile, WrongDataLengthAndNonNumbersAreNamed) {
  PerceptionNet<float> net;
  nlohmann::json j = state_dict_to_json(net.parameters(), net.meta());
  j["head1.bias"]["data"].erase(0);
  j["head2.bias"]["data"][3] = "x";
  expect_load_error(j, {"tensor 'head1.bias': \"data\" has 49 values",
                        "tensor 'head2.bias': value 3 is not a number"});
}

TEST_F(WeightsFile, MissingMetaWrongVersionBadJsonAndMissingFile) {
  PerceptionNet<float> net;
  nlohmann::json j = state_dict_to_json(net.parameters(), net.meta());
  nlohmann::json no_meta = j;
  no_meta.erase("meta");
  expect_load_error(no_meta, {"no \"meta\" entry"});
  nlohmann::json v2 = j;
  v2["meta"]["version"] = 2;
  expect_load_error(v2, {"unsupported format version 2"});

  {
    std::ofstream out(path("broken.json"));
    out << "{\"meta\": {";
  }
  try {
    load_weights(path("broken.json"), net);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path("broken.json") + ": not valid JSON"),
              std::string::npos)
        << e.what();
  }
  try {
    load_weights(path("nope.json"), net);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path("nope.json") + ": cannot open"), std::string::npos)
        << e.what();
  }
}

TEST_F(WeightsFile, FailedLoadLeavesTheNetUntouched) {
  PerceptionNet<float> net(PerceptionConfig{}, 1), other(PerceptionConfig{}, 2);
  nlohmann::json j = state_dict_to_json(other.parameters(), other.meta());
  j.erase("head2.weight");
  write_json_file(path("partial.json"), j);
  const RowMat<float> before = net.gru.weight_ih.value;
  EXPECT_THROW(load_weights(path("partial.json"), net), std::runtime_error);
  EXPECT_EQ(net.gru.weight_ih.value, before);
}

TEST_F(WeightsFile, NonFiniteValuesAreRefusedOnSave) {
  PerceptionNet<float> net;
  net.gru.bias_ih.value(0, 0) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(save_weights(path("nan.json"), net), std::runtime_error);
}

}  // namespace
}  // namespace learning
