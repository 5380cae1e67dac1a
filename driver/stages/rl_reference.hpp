// The reference policies of `driver rl`: what a task offers before anything learns it.
//
// A reference decides the agent's next move itself (a target y and a duration), through the same
// environment, reward and logs as the learners; none of them learns. The flow-blind ones bound
// what a policy that ignores the flow reaches, the informed ones what a policy that knows it
// reaches (docs/rl.md, "Headroom"):
//   stationary          held on the centreline, 1-unit moves (the learners' action -1, as before)
//   random              uniformly random actions through the learners' action mapping
//   static              moves to y = reference.y, then holds it, reference.holdTime a decision
//   periodic            open-loop slalom: moves of reference.period / 2 alternating between
//                       +reference.amplitude and -reference.amplitude
//   phaseLocked         the same slalom, each move started when the agent's own lift, read from
//                       its taps at decision time, reaches reference.phase (before that: a hold)
//   follower            privileged: towards reference.gain times the obstacle's y
//                       reference.lag units before the move ends, read from the case's own
//                       obstacle trajectory, at most reference.speedMax
//   perceptionFollower  the follower's controller on a perception model's estimate of the
//                       obstacle's y (reference.weights: a `driver perceive` weights file, trained
//                       on that lag): what perception quality is worth in the task's own metric
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "driver/core/environment.hpp"
#include "learning/tensor.h"

namespace perceptfoam {

struct ReferencePolicyConfig {
  double holdTime = 1.0;   // static, follower, perceptionFollower: the duration of a decision
  double y = 0.0;          // static: the position held (D)
  double amplitude = 0.5;  // periodic, phaseLocked: |y| at the end of every move (D)
  double period = 6.8;     // periodic, phaseLocked: two moves a period
  double phase = 0.0;      // phaseLocked: the lift phase (rad, of cos) at which a move starts
  // phaseLocked: the frequency the lift's phase is fitted at (the agent's shedding frequency
  // behind the fixed obstacle on the small mesh, 1 / 6.8) and the wait below which a move starts
  // now rather than after a hold.
  double liftFrequency = 0.147;
  double phaseTolerance = 0.3;
  double lag = 8.0;       // follower: L, units between the obstacle's y and the agent's target
  double gain = 1.0;      // follower: k, the target is k y_obstacle
  double speedMax = 0.4;  // follower: the largest mean speed of a move (D per unit)
  std::string weights;    // perceptionFollower: the perception model (`driver perceive` weights)
};

// The names `--encoder` takes for references, and whether a name is one.
const std::vector<std::string>& referencePolicyNames();
bool isReferencePolicy(const std::string& encoder);
// A reference that chooses moves itself (all but stationary and random, which go through the
// learners' action mapping).
bool isMovePolicy(const std::string& encoder);

// What a reference sees when it decides.
struct DecisionState {
  double time = 0, agentY = 0;
  const learning::Mat<float>* window = nullptr;  // (taps, frames): the last frames of pressures
  double sampleInterval = 0.1;
};

// The agent's lift phase at the window's last frame, from its taps: the taps' lift coefficient
// (pressureCoefficientsFromTaps) over the window, t = 0 at the last frame, least-squares fitted
// by a + b cos(w t) + c sin(w t) at w = 2 pi frequency, is a + r cos(w t + psi0); returns psi0 in
// (-pi, pi] (0: the lift at its maximum now, pi/2: a quarter period after it). Needs 3 frames.
double liftPhase(const learning::Mat<float>& window, double frequency, double sampleInterval);

class ReferencePolicy {
 public:
  virtual ~ReferencePolicy() = default;
  virtual AgentMove decide(const DecisionState& state) = 0;
};

// The obstacle's y at any time (the follower's privileged input).
using ObstaclePosition = std::function<double(double time)>;

// The move policy `encoder` (isMovePolicy). Throws ConfigError for a perceptionFollower whose
// weights are missing or do not fit `taps`, naming the file.
std::unique_ptr<ReferencePolicy> makeReferencePolicy(const std::string& encoder,
                                                     const ReferencePolicyConfig& config,
                                                     const ObstaclePosition& obstacle, int taps);

// The follower's rule, shared by follower and perceptionFollower: from y at the decision, towards
// gain * estimate, by at most speedMax * holdTime, in a move of holdTime.
AgentMove followerMove(double y, double estimate, const ReferencePolicyConfig& config);

}  // namespace perceptfoam
