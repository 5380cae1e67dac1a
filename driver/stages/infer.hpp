// `driver infer`: a weights file run over a data set, so a trained network is usable without
// writing C++. For each window of `window` frames (every `stride`-th start) OUT.h5 receives the
// GRU state h after the window's last frame and every head's output; for every frame, the
// encoder's latent z. Format "perceptfoam inference v1" (docs/formats.md):
//   time (n,) float64         the time of each window's last frame
//   window_start (n,) float64 the frame index of each window's first frame
//   h (n, hidden) float32     the perception state
//   heads/<name> (n, out)     each head's output on h (e.g. heads/perception: the obstacle's y)
//   z (frames, latent)        the encoder's latent of every frame; frame_time (frames,)
//   attributes: format, manifest (weights, data, window, stride, versions)
#pragma once

#include <string>
#include <vector>

namespace perceptfoam {

struct InferOptions {
  std::string weights;  // a weights file of pretrain, perceive or rl (its meta names the net)
  std::string data;     // a data set (.h5)
  std::string out;      // OUT.h5
  int window = 100;
  int stride = 1;
  bool latents = true;  // write z of every frame
  std::vector<std::string> commandLine;
};

struct InferResult {
  int windows = 0, frames = 0;
  std::vector<std::string> heads;
};

InferResult runInfer(const InferOptions& options);

}  // namespace perceptfoam
