#include "driver/stages/rl_reward.hpp"

#include <cmath>
#include <stdexcept>

namespace perceptfoam {

nlohmann::json RewardParts::toJson() const {
  return {{"drag", drag},
          {"power", power},
          {"harvest", harvest},
          {"station", station},
          {"lift_std", liftStd}};
}

RewardParts moveReward(const RewardConfig& c, const std::vector<Sample>& samples, double yBefore,
                       double tBefore) {
  if (samples.empty()) throw std::invalid_argument("moveReward: a move without samples");
  const double n = double(samples.size());
  RewardParts r;
  double cdSum = 0, clSum = 0, clSquares = 0, powerSum = 0, harvestSum = 0, stationSum = 0;
  double y = yBefore, t = tBefore;
  for (const Sample& s : samples) {
    cdSum += s.agentCd;
    clSum += s.agentCl, clSquares += s.agentCl * s.agentCl;
    const double velocity = s.time > t ? (s.agentY - y) / (s.time - t) : 0.0;
    powerSum += std::abs(s.agentCl * velocity);
    harvestSum += s.agentCl * velocity;
    const double off = std::abs(s.agentY) - c.stationY;  // moves cross the centreline: a distance
    stationSum += off * off;
    y = s.agentY, t = s.time;
  }
  r.drag = cdSum / n;
  r.power = powerSum / n;
  r.harvest = harvestSum / n;
  r.station = stationSum / n;
  r.liftStd = std::sqrt(std::max(0.0, clSquares / n - (clSum / n) * (clSum / n)));
  if (c.kind == "drag")
    r.reward = -cdSum / n;  // as before rewards were configurable, to the last bit
  else if (c.kind == "drag_power")
    r.reward = -(r.drag + c.powerWeight * r.power);
  else if (c.kind == "station_keeping")
    r.reward = -(r.drag + c.stationWeight * r.station);
  else if (c.kind == "lift_fluctuation")
    r.reward = -r.liftStd;
  else if (c.kind == "harvest")
    r.reward = r.harvest;
  else
    throw std::invalid_argument("moveReward: unknown reward '" + c.kind + "'");
  return r;
}

}  // namespace perceptfoam
