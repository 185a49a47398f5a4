#include "envs/robot/robot_compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

// Per joint: the joints whose values differ by more than a relative 1e-6, as "name a -> b".
void ComparePerJoint(const std::string& what, const std::vector<std::string>& names, const std::vector<double>& a,
                     const std::vector<double>& b, std::vector<std::string>* rows) {
  std::string diffs;
  int n = 0;
  for (size_t j = 0; j < a.size() && j < b.size(); ++j) {
    if (std::abs(a[j] - b[j]) <= 1e-6 * std::max({1.0, std::abs(a[j]), std::abs(b[j])})) continue;
    if (++n <= 6) diffs += (diffs.empty() ? "" : ", ") + names[j] + " " + Num(a[j]) + " -> " + Num(b[j]);
  }
  if (n > 6) diffs += ", ... (" + std::to_string(n) + " joints)";
  rows->push_back(what + ": " + (n == 0 ? "same" : diffs));
}

std::vector<double> PerDof(const Robot& r, const mjtNum* field) {
  std::vector<double> v;
  for (int adr : r.dof_adr()) v.push_back(field[adr]);
  return v;
}

}  // namespace

RobotComparison CompareRobots(const Robot& trained, const Robot& target) {
  RobotComparison c;
  const RobotConfig &a = trained.config(), &b = target.config();
  if (a.joint_names != b.joint_names) {
    if (a.num_joints() != b.num_joints()) {
      c.mismatches.push_back("the policy acts on " + std::to_string(a.num_joints()) + " joints, the robot has " +
                             std::to_string(b.num_joints()));
    }
    for (int j = 0; j < std::min(a.num_joints(), b.num_joints()); ++j)
      if (a.joint_names[j] != b.joint_names[j]) {
        c.mismatches.push_back("joint " + std::to_string(j) + " is '" + a.joint_names[j] + "' for the policy, '" +
                               b.joint_names[j] + "' on the robot (joint names and order must agree)");
        break;
      }
    return c;
  }
  const auto& names = a.joint_names;
  const mjModel *ma = trained.model(), *mb = target.model();
  ComparePerJoint("kp (N m/rad)", names, a.kp, b.kp, &c.rows);
  ComparePerJoint("kd (N m s/rad)", names, a.kd, b.kd, &c.rows);
  ComparePerJoint("torque limit (N m)", names, a.torque_limit, b.torque_limit, &c.rows);
  ComparePerJoint("armature (kg m^2)", names, PerDof(trained, ma->dof_armature), PerDof(target, mb->dof_armature),
                  &c.rows);
  ComparePerJoint("joint damping (N m s/rad)", names, PerDof(trained, ma->dof_damping), PerDof(target, mb->dof_damping),
                  &c.rows);
  ComparePerJoint("friction loss (N m)", names, PerDof(trained, ma->dof_frictionloss),
                  PerDof(target, mb->dof_frictionloss), &c.rows);
  ComparePerJoint("range low (rad)", names, trained.range_low(), target.range_low(), &c.rows);
  ComparePerJoint("range high (rad)", names, trained.range_high(), target.range_high(), &c.rows);
  ComparePerJoint("default pose (rad)", names, a.default_pose, b.default_pose, &c.rows);
  const auto scalar = [&](const std::string& what, double x, double y) {
    c.rows.push_back(
        what + ": " +
        (std::abs(x - y) <= 1e-9 * std::max(1.0, std::abs(x)) ? "same (" + Num(x) + ")" : Num(x) + " -> " + Num(y)));
  };
  scalar("action scale", a.action_scale, b.action_scale);
  scalar("control period (s)", a.control_dt(), b.control_dt());
  if (std::abs(a.control_dt() - b.control_dt()) > 1e-9)
    c.mismatches.push_back("the policy acts every " + Num(a.control_dt()) + " s, the robot's physics every " +
                           Num(b.control_dt()) + " s (timestep x decimation)");
  scalar("physics substeps per control step", a.decimation, b.decimation);
  scalar("physics timestep (s)", a.timestep, b.timestep);
  scalar("total mass (kg)", trained.total_mass(), target.total_mass());
  const auto colliders = [](const mjModel* m) {
    int n = 0;
    for (int g = 0; g < m->ngeom; ++g) n += (m->geom_contype[g] | m->geom_conaffinity[g]) != 0;
    return n;
  };
  int meshes_a = 0, meshes_b = 0;
  for (int g = 0; g < ma->ngeom; ++g)
    meshes_a += ma->geom_type[g] == mjGEOM_MESH && (ma->geom_contype[g] | ma->geom_conaffinity[g]);
  for (int g = 0; g < mb->ngeom; ++g)
    meshes_b += mb->geom_type[g] == mjGEOM_MESH && (mb->geom_contype[g] | mb->geom_conaffinity[g]);
  scalar("colliding geoms", colliders(ma), colliders(mb));
  scalar("colliding meshes", meshes_a, meshes_b);
  c.rows.push_back("model: " + a.mjcf_path + " -> " + b.mjcf_path);
  return c;
}

std::string RobotComparison::Text(const std::string& trained_name, const std::string& target_name) const {
  std::string s = "robot: trained on " + trained_name + ", running on " + target_name + "\n";
  for (const std::string& m : mismatches) s += "  MISMATCH " + m + "\n";
  for (const std::string& r : rows) s += "  " + r + "\n";
  return s;
}

void CheckRobotsCompatible(const RobotComparison& c, const std::string& policy, const std::string& robot_config) {
  if (c.mismatches.empty()) return;
  std::string msg = policy + " cannot run on " + robot_config + ":";
  for (const std::string& m : c.mismatches) msg += " " + m + ";";
  msg.pop_back();
  throw Error(msg);
}

void SwitchRobot(Config* config, const std::string& robot_config, const std::string& policy) {
  const std::shared_ptr<const Robot> trained = Robot::Load(ParseRobotConfig(*config));
  ReplaceRobotSection(config, robot_config);
  const std::shared_ptr<const Robot> target = Robot::Load(ParseRobotConfig(*config));
  const RobotComparison c = CompareRobots(*trained, *target);
  std::printf("%s", c.Text(trained->config().mjcf_path, robot_config).c_str());
  CheckRobotsCompatible(c, policy, robot_config);
}

}  // namespace mimicpool
