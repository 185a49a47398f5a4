// One robot's simulation inside an env, shared by every task: its mjData (and its own mjModel copy when
// domain randomisation writes model fields), PD control with per-env gains and torque limits, the control
// delay, torque noise, fixed joints, and reading the state and the contacts after a step.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "envs/mujoco/mj_util.h"
#include "envs/robot/pd_controller.h"
#include "envs/robot/robot.h"

namespace mimicpool {

class StateArchive;

// The robot's state after a control step (world frame unless named otherwise).
struct RobotState {
  double root_pos[3], root_quat[4];  // w-first
  double lin_vel_w[3];
  double lin_vel_b[3], ang_vel_b[3];                             // root frame
  double rpy[3];                                                 // root roll, pitch, yaw (rad)
  std::vector<double> q, qd, tau;                                // robot joint order (rad, rad/s, N m)
  std::vector<double> point_w;                                   // key points (K x 3)
  std::vector<double> body_w;                                    // bodies 1 .. nbody-1 (x 3)
  std::vector<double> foot_contact, foot_force_n, foot_force_t;  // per foot: 0/1, N, N
  bool torso_contact = false;
};

struct RobotSimOptions {
  bool own_model = false;                 // copy the model (domain randomisation writes its fields)
  double max_delay_s = 0.0;               // the longest control delay that will be set (sizes the action history)
  double action_clip = 10.0;              // actions are clipped to +-action_clip (policy units)
  std::vector<std::string> fixed_joints;  // held at the default pose: their actions are zeroed
};

class RobotSim {
 public:
  RobotSim(const Robot& robot, const RobotSimOptions& options);

  const Robot& robot() const { return robot_; }
  const mjModel* model() const { return model_; }
  mjModel* own_model() { return own_model_.get(); }  // null unless options.own_model
  mjData* data() { return data_.get(); }
  const mjData* data() const { return data_.get(); }
  PdGains& gains() { return gains_; }
  const PdGains& gains() const { return gains_; }
  bool fixed(int joint) const { return fixed_[joint] != 0; }
  int root_qpos() const { return root_qpos_; }
  int root_dof() const { return root_dof_; }
  // Control delay in physics substeps (the action in force is the newest issued at least that long ago).
  void set_delay_substeps(int substeps) { delay_substeps_ = substeps; }

  // The action as applied (policy units): non-finite values become 0, values are clipped to +-action_clip,
  // fixed joints get 0.
  void ProcessAction(const float* raw, std::vector<double>* out) const;
  // One control step: the new action joins the delay history, then `decimation` substeps of PD towards
  // default_pose + action_scale x (the action in force), plus `torque_noise` (N m per joint, nullable).
  // False when MuJoCo reports an error or the state diverges (the env must be reset). `mj_step_s`
  // (nullable) accumulates the seconds spent inside mj_step.
  bool Step(const std::vector<double>& action, const double* torque_noise, double* mj_step_s);
  // The newest action (the delay history's first entry).
  const std::vector<double>& last_action() const { return past_actions_[0]; }
  // The action history, newest first (saved and restored for exact resume).
  std::vector<std::vector<double>>& past_actions() { return past_actions_; }

  // A new episode at a reference state: root position and orientation (w first), root linear and angular
  // velocity (world frame), joint angles clamped to their ranges and velocities, fixed joints at the default
  // pose and at rest; `joint_noise` (nullable) is drawn once per other joint, in order, and added to its
  // angle. Then FinishReset.
  void StartAt(const double root_pos[3], const double root_quat[4], const double root_lin_vel_w[3],
               const double root_ang_vel_w[3], const std::vector<double>& q, const std::vector<double>& qd,
               const std::function<double()>* joint_noise);
  // After the caller has set qpos/qvel of a new episode: no foot inside the floor, mj_forward, warnings
  // cleared, action history zeroed. Throws when MuJoCo rejects the state.
  void FinishReset();
  // Exact resume: the physics state (qpos, qvel, the solver's warm start, ctrl, applied forces, time) and,
  // separately, the action history; after loading both, RestoreDerived() recomputes what MuJoCo derives.
  void SerializePhysics(StateArchive& ar);
  void SerializeActions(StateArchive& ar);
  void RestoreDerived();
  // Root pose and velocities, joints, torques, key points, bodies, foot and torso contacts.
  void ReadState(RobotState* s) const;
  // A RobotState sized for this robot.
  void SizeState(RobotState* s) const;

 private:
  const Robot& robot_;
  RobotSimOptions options_;
  ModelPtr own_model_;
  const mjModel* model_;
  DataPtr data_;
  PdGains gains_;
  std::vector<uint8_t> fixed_;
  int root_qpos_ = 0, root_dof_ = 0;
  int delay_substeps_ = 0;
  std::vector<std::vector<double>> past_actions_;  // [0] = newest
  std::vector<double> target_;
};

}  // namespace mimicpool
