#include "envs/tasks/amo/amo_rewards.h"

#include <cmath>

namespace mimicpool {
namespace {

using P = AmoRewardParams;
using In = AmoRewardInputs;

double LinVel(const In& in) { return std::exp(-(in.e.vx * in.e.vx + in.e.vy * in.e.vy) / in.p.lin_vel_sigma); }
double YawRate(const In& in) { return std::exp(-in.e.yaw_rate * in.e.yaw_rate / in.p.yaw_rate_sigma); }
double TorsoRp(const In& in) {
  return std::exp(-(in.e.roll * in.e.roll + in.e.pitch * in.e.pitch) / in.p.torso_rp_sigma);
}
double TorsoYaw(const In& in) { return std::exp(-in.e.yaw * in.e.yaw / in.p.torso_yaw_sigma); }
double Height(const In& in) { return std::exp(-in.e.height * in.e.height / in.p.height_sigma); }
double LowerRef(const In& in) { return std::exp(-in.e.lower_ref / in.p.lower_ref_sigma); }
double Contact(const In& in) { return in.e.contact; }
double ActionRate(const In& in) { return in.e.action_rate; }
double Torques(const In& in) { return in.e.torques; }
double AngVelXy(const In& in) { return in.e.ang_vel_xy; }
double FeetSlip(const In& in) { return in.e.feet_slip; }
double Alive(const In&) { return 1.0; }
}  // namespace

const std::vector<RewardTerm<AmoRewardInputs, AmoRewardParams>>& AmoRewardTable() {
  static const std::vector<RewardTerm<In, P>> table = {
      {"lin_vel", LinVel, 1.0, {{"lin_vel_sigma", &P::lin_vel_sigma, true}}},
      {"yaw_rate", YawRate, 0.5, {{"yaw_rate_sigma", &P::yaw_rate_sigma, true}}},
      {"torso_rp", TorsoRp, 1.0, {{"torso_rp_sigma", &P::torso_rp_sigma, true}}},
      {"torso_yaw", TorsoYaw, 0.5, {{"torso_yaw_sigma", &P::torso_yaw_sigma, true}}},
      {"height", Height, 1.0, {{"height_sigma", &P::height_sigma, true}}},
      {"lower_ref", LowerRef, 0.5, {{"lower_ref_sigma", &P::lower_ref_sigma, true}}},
      {"contact", Contact, 0.3, {}},
      {"action_rate", ActionRate, -0.01, {}},
      {"torques", Torques, -1e-5, {}},
      {"ang_vel_xy", AngVelXy, -0.05, {}},
      {"feet_slip", FeetSlip, -0.1, {}},
      {"alive", Alive, 0.2, {}},
  };
  return table;
}

}  // namespace mimicpool
