// The run-time path of the policy: one new pressure frame at a time.
#pragma once

#include <vector>

#include "learning/perception_net.h"

namespace learning {

template <typename T>
class StreamingPerception {
 public:
  // `net` must outlive this object; its weights are read at every push.
  StreamingPerception(const PerceptionNet<T>& net, int window);

  void reset();
  // Encodes one frame of raw pressures (taps), advances the carried GRU state and returns it.
  const Vec<T>& push(const Vec<T>& pressures);
  // The GRU state carried since reset (every frame pushed so far).
  const Vec<T>& carried_hidden() const { return carried_; }
  // h_t of the window of the last `window` frames (the GRU rerun from zero over their cached z):
  // equals PerceptionNet::hidden on that window. Needs at least `window` frames pushed.
  Vec<T> window_hidden() const;
  // The last `window` frames pushed, oldest first (taps, window): the state to store for PPO.
  Mat<T> window_frames() const;
  long frames_seen() const { return frames_seen_; }

 private:
  const PerceptionNet<T>& net_;
  int window_;
  long frames_seen_ = 0;
  Vec<T> carried_;
  Mat<T> z_ring_, p_ring_;  // (latent, window), (taps, window); column frames_seen % window
};

}  // namespace learning
