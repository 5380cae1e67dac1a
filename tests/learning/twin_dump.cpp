// Writes a weights file and the network's outputs on a fixed input, for twin_check.py, which
// recomputes them from the file with numpy and PyTorch's definitions of Conv1d (circular
// padding), GRU and Linear: a check of the state_dict layout and of the equations.
#include <fstream>
#include <string>

#include "learning/state_dict.h"
using namespace learning;
int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : ".";
  PerceptionNet<double> net(PerceptionConfig{}, 1);
  net.add_head({"perception", {8, 1}, Activation::kTanh}, 2);
  net.encoder.standardisation.mean.setConstant(0.1);
  net.encoder.standardisation.std.setConstant(2.0);
  save_weights((dir + "/weights.json"), net);
  Rng rng(3);
  Mat<double> p(200, 7);
  for (int i = 0; i < p.size(); ++i) p.data()[i] = rng.uniform(-1, 1);
  Mat<double> z = net.encoder.infer(p);
  Mat<double> h = net.hidden_infer(stack_windows<double>({p}));
  Mat<double> y = net.head_infer("perception", h);
  nlohmann::json j;
  j["p"] = std::vector<double>(p.data(), p.data() + p.size());
  j["z"] = std::vector<double>(z.data(), z.data() + z.size());
  j["h"] = std::vector<double>(h.data(), h.data() + h.size());
  j["y"] = y(0, 0);
  std::ofstream((dir + "/outputs.json")) << j.dump();
}
