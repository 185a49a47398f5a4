// The robot as data: everything about the robot that is not geometry, read from a config file
// (configs/robots/<robot>.toml, sections [robot] and [physics]).
#pragma once

#include <string>
#include <vector>

#include "envs/common/config.h"

namespace mimicpool {

// How the PD controller's damping term is integrated.
enum class PdDamping {
  kExplicit,  // tau = Kp e - Kd qdot, all computed by us each substep
  kImplicit,  // tau = Kp e by us; Kd as joint damping, MuJoCo's `implicit` integrator
  // tau = Kp e by us; Kd as joint damping under the model's Euler integrator, which integrates joint damping
  // implicitly (one extra factorisation of M + h diag(Kd) per step): stable at larger steps, unlike kExplicit.
  kEulerDamping,
};
inline const EnumNames<PdDamping> kPdDampingNames{
    {{PdDamping::kExplicit, "explicit"}, {PdDamping::kImplicit, "implicit"}, {PdDamping::kEulerDamping, "euler_damping"}}};

bool KdIsJointDamping(PdDamping d);  // every mode but kExplicit leaves Kd to MuJoCo

struct RobotConfig {
  std::string name;
  std::string mjcf_path;                 // resolved (absolute or relative to the working directory)
  std::vector<std::string> joint_names;  // the robot's joint order (= action and observation order)
  std::vector<double> default_pose;      // rad, per joint
  std::vector<double> kp;                // N m / rad, per joint
  std::vector<double> kd;                // N m s / rad, per joint
  std::vector<double> torque_limit;      // N m, per joint; PD torques are clipped to it
  double action_scale = 0.5;             // q* = default + action_scale * action
  std::string root_body;                 // the floating base
  std::string imu_site;
  std::vector<std::string> key_points;         // tracked points (body or site names), TWIST's 9
  std::vector<std::string> feet;               // foot bodies
  std::string torso_body;                      // its contact with the floor ends an episode
  std::vector<std::string> hands;              // end-effector bodies (pushes act on them)
  std::vector<double> tracking_joint_weights;  // per joint: weight of its error in joint tracking rewards
  double root_height = 0;                      // m, nominal standing pelvis height (for resets and checks)
  // Left <-> right mirror (robot_mirror.h), optional: per joint the joint it becomes and the sign of its
  // angle there; per key point and per foot the one it becomes. Empty: the robot has no mirror data.
  std::vector<std::string> mirror_joints, mirror_key_points, mirror_feet;
  std::vector<double> mirror_signs;
  std::string mirror_unusable;  // why the mirror data does not fit the rest of the config ("" = it fits)

  // Physics and control rate.
  double timestep = 0.002;  // s, physics step
  int decimation = 10;      // physics steps per policy step
  PdDamping damping = PdDamping::kExplicit;
  // MuJoCo's constraint solver, cone and solver limits; unset ("" / 0) keeps the MJCF's <option>.
  std::string solver;           // "newton", "cg" or "pgs"
  std::string cone;             // "pyramidal" or "elliptic"
  std::string jacobian;         // "dense", "sparse" or "auto" (sparse from 60 dofs)
  int solver_iterations = 0;    // most iterations per substep
  // "feet": only the geoms of robot.feet keep their collision bits (a tracking robot touches the floor with
  // nothing else until it has fallen); "all" (default): the MJCF's contype/conaffinity as they are.
  std::string floor_contacts = "all";
  double solver_tolerance = 0;  // relative improvement at which the solver stops

  int num_joints() const { return static_cast<int>(joint_names.size()); }
  double control_dt() const { return timestep * decimation; }
};

// Reads [robot] and [physics]; relative paths are taken relative to the config file's directory.
// Errors name the file and the key.
RobotConfig ParseRobotConfig(const Config& config);

// Loads configs/robots/g1.toml (or `path`), applies `overrides`, parses, and rejects unknown keys.
RobotConfig LoadRobotConfig(const std::string& path, const std::vector<std::string>& overrides = {});

// Puts the [robot] and [physics] tables of the robot config file at `path` (its base chain resolved, its MJCF
// path made absolute) in place of `config`'s: a policy trained on one model, run on another (sim2sim).
void ReplaceRobotSection(Config* config, const std::string& path);

// The shipped default robot config.
constexpr const char* kDefaultRobotConfig = "configs/robots/g1.toml";

}  // namespace mimicpool
