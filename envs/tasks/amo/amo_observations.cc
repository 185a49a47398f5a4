#include "envs/tasks/amo/amo_observations.h"

#include <cmath>

namespace mimicpool {
namespace {

void Commands(const AmoSource& s, ObsOut& out) {
  for (int k = 0; k < kNumCommands; ++k) out.Put(s.command[k]);
}
void BaseAngVel(const AmoSource& s, ObsOut& out) {
  for (double v : s.state->ang_vel_b) out.Put(v);
}
void BaseRollPitch(const AmoSource& s, ObsOut& out) {
  out.Put(s.state->rpy[0]);
  out.Put(s.state->rpy[1]);
}
void JointPos(const AmoSource& s, ObsOut& out) {
  for (size_t j = 0; j < s.state->q.size(); ++j) out.Put(s.state->q[j] - s.cfg->robot.default_pose[j]);
}
void JointVel(const AmoSource& s, ObsOut& out) {
  for (double v : s.state->qd) out.Put(v);
}
void LastTargets(const AmoSource& s, ObsOut& out) {
  for (size_t j = 0; j < s.targets->size(); ++j) out.Put((*s.targets)[j] - s.cfg->robot.default_pose[j]);
}
void GaitPhase(const AmoSource& s, ObsOut& out) {
  out.Put(std::sin(2 * M_PI * *s.phase));
  out.Put(std::cos(2 * M_PI * *s.phase));
}
void AmoRef(const AmoSource& s, ObsOut& out) {
  for (int j = 0; j < kLower; ++j) out.Put((*s.lower_ref)[j] - s.cfg->robot.default_pose[j]);
}
void History(const AmoSource& s, ObsOut& out) {
  for (double v : *s.history) out.Put(v);
}
void BaseLinVel(const AmoSource& s, ObsOut& out) {
  for (double v : s.state->lin_vel_b) out.Put(v);
}
void TorsoRpy(const AmoSource& s, ObsOut& out) {
  for (int k = 0; k < 3; ++k) out.Put(s.torso_rpy[k]);
}
void BaseHeight(const AmoSource& s, ObsOut& out) { out.Put(s.state->root_pos[2]); }
void FootContact(const AmoSource& s, ObsOut& out) {
  for (double c : s.state->foot_contact) out.Put(c);
}

}  // namespace

ObsWriters<AmoSource> MakeAmoObs(const AmoTaskConfig& c, int nj, int num_feet, bool amo, int* proprio_dim) {
  ObsWriters<AmoSource> obs;
  *proprio_dim = 0;
  // One frame of proprioception (the history's unit): ang vel, roll-pitch, joints, velocities, targets.
  const std::vector<ObsTermWriter<AmoSource>> proprio = {
      {{"base_ang_vel", 3, 0.25, 0.2, "root angular velocity, root frame (rad/s)"}, BaseAngVel},
      {{"base_roll_pitch", 2, 1.0, 0.05, "root roll, pitch (rad)"}, BaseRollPitch},
      {{"joint_pos", nj, 1.0, 0.01, "q - q_default (rad), robot joint order"}, JointPos},
      {{"joint_vel", nj, 0.05, 1.5, "qdot (rad/s)"}, JointVel},
      {{"last_targets", nj, 1.0, 0.0, "joint targets in force - q_default (rad): policy's lower, arms' own"},
       LastTargets}};
  for (const auto& t : proprio) *proprio_dim += t.entry.dim;
  const auto group = [&](bool student) {
    std::vector<ObsTermWriter<AmoSource>> g = {
        {{"commands", kNumCommands, 1.0, 0.0,
          "vx, vy (m/s, root frame), yaw rate (rad/s), torso roll, pitch, yaw (rad), height (m)"},
         Commands}};
    g.insert(g.end(), proprio.begin(), proprio.end());
    g.push_back({{"gait_phase", 2, 1.0, 0.0, "sin, cos of 2 pi phase (frozen when standing)"}, GaitPhase});
    if (amo)
      g.push_back({{"amo_ref", kLower, 1.0, 0.0, "AMO module's lower-body reference - q_default (rad)"}, AmoRef});
    if (student && c.history > 0)
      g.push_back(
          {{"proprio_history", c.history * *proprio_dim, 1.0, 0.0, "past proprio frames, oldest first"}, History});
    if (!student) {
      g.push_back({{"base_lin_vel", 3, 2.0, 0.0, "root linear velocity, root frame (m/s)"}, BaseLinVel});
      g.push_back({{"torso_rpy", 3, 1.0, 0.0, "torso roll, pitch, yaw in the pelvis heading frame (rad)"}, TorsoRpy});
      g.push_back({{"base_height", 1, 1.0, 0.0, "pelvis height (m)"}, BaseHeight});
      g.push_back({{"foot_contact", num_feet, 1.0, 0.0, "feet on the ground (0/1)"}, FootContact});
    }
    return g;
  };
  obs.AddGroup("student", group(true), true, "deployable: proprioception, commands, history");
  obs.AddGroup("teacher", group(false), false, "privileged: + base velocity, torso rpy, height, contacts");
  return obs;
}

}  // namespace mimicpool
