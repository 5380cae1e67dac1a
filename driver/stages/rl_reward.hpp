// The reward of one action of `driver rl` (config `reward`), from the samples its move produced.
// Every action logs its parts beside the reward, so a run can be re-scored under another one.
//   drag              -mean Cd                                          (the paper)
//   drag_power        -(mean Cd + powerWeight * mean |Cl vy|)           drag plus the power the
//                     agent spends against the lift (vy: its velocity, D per time unit)
//   station_keeping   -(mean Cd + stationWeight * mean (|y| - stationY)^2) hold a distance from
//                     the centreline (every move crosses it) at the least drag
//   lift_fluctuation  -(standard deviation of Cl over the move)         a steadier lift
//   harvest           +mean Cl vy                                       the power the flow does
//                     on the agent through its lateral motion (energy harvesting: it depends
//                     on when the agent moves relative to the passing vortices)
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "driver/core/sample_file.hpp"

namespace perceptfoam {

struct RewardConfig {
  std::string kind = "drag";
  double powerWeight = 1;
  double stationY = 0.5;
  double stationWeight = 1;
};

struct RewardParts {
  double drag = 0;     // mean Cd
  double power = 0;    // mean |Cl vy|
  double harvest = 0;  // mean Cl vy (signed: > 0 when the flow pushes the agent along its motion)
  double station = 0;  // mean (|y| - stationY)^2
  double liftStd = 0;  // standard deviation of Cl (population)
  double reward = 0;
  nlohmann::json toJson() const;
};

// `yBefore`, `tBefore`: the agent's position and the time when the move started (the first
// sample's velocity is taken from them). Throws std::invalid_argument for no samples.
RewardParts moveReward(const RewardConfig& config, const std::vector<Sample>& samples,
                       double yBefore, double tBefore);

}  // namespace perceptfoam
