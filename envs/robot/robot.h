// A robot: its MuJoCo model with the config's names resolved to indices, checked against each other.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "envs/mujoco/mj_util.h"
#include "envs/robot/robot_config.h"

namespace mimicpool {

// A tracked point: a body origin or a site.
struct PointRef {
  std::string name;
  bool is_site = false;
  int id = -1;
};

class Robot {
 public:
  // Loads the MJCF and resolves every name of the config; errors name the config field and the model.
  static std::shared_ptr<const Robot> Load(const RobotConfig& config);
  // For tests and tools that already have a model.
  static std::shared_ptr<const Robot> FromModel(const RobotConfig& config, ModelPtr model);

  const RobotConfig& config() const { return config_; }
  // The model with the config's physics settings applied (timestep, integrator, damping).
  const mjModel* model() const { return model_.get(); }
  int num_joints() const { return config_.num_joints(); }

  // Per joint in config order: qpos / qvel addresses and actuator index.
  const std::vector<int>& qpos_adr() const { return qpos_adr_; }
  const std::vector<int>& dof_adr() const { return dof_adr_; }
  const std::vector<int>& actuator() const { return actuator_; }
  // Joint range (rad) per joint in config order.
  const std::vector<double>& range_low() const { return range_low_; }
  const std::vector<double>& range_high() const { return range_high_; }
  int root_body() const { return root_body_; }
  int imu_site() const { return imu_site_; }
  int torso_body() const { return torso_body_; }
  const std::vector<PointRef>& key_points() const { return key_points_; }
  const std::vector<int>& feet() const { return feet_; }
  const std::vector<int>& hands() const { return hands_; }  // end-effector bodies
  // Collision geoms of the feet (for lowest-point and contact queries).
  const std::vector<int>& foot_geoms() const { return foot_geoms_; }
  double total_mass() const;

  // World position of a tracked point after mj_kinematics.
  static const mjtNum* PointPos(const mjData* d, const PointRef& p);

  // Sets qpos to the default pose, root at (0, 0, root_height), identity orientation, zero velocity.
  void SetDefaultState(mjData* d) const;
  // Lowest world z of any foot collision geom (m), after mj_kinematics.
  double LowestFootZ(const mjData* d) const;
  // The same for one foot (index into feet()).
  double FootLowestZ(const mjData* d, int foot) const;

 private:
  Robot() = default;
  void Resolve();
  RobotConfig config_;
  ModelPtr model_;
  std::vector<int> qpos_adr_, dof_adr_, actuator_;
  std::vector<double> range_low_, range_high_;
  int root_body_ = -1, imu_site_ = -1, torso_body_ = -1;
  std::vector<PointRef> key_points_;
  std::vector<int> feet_, foot_geoms_, hands_;
};

}  // namespace mimicpool
