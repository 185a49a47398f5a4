#include "envs/robot/robot.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

// Lowest world z of a primitive geom (box, sphere, capsule, cylinder, ellipsoid bound).
double GeomLowestZ(const mjModel* m, const mjData* d, int g) {
  const mjtNum* pos = d->geom_xpos + 3 * g;
  const mjtNum* R = d->geom_xmat + 9 * g;  // row-major; column k = local axis k in world
  const mjtNum* s = m->geom_size + 3 * g;
  switch (m->geom_type[g]) {
    case mjGEOM_SPHERE:
      return pos[2] - s[0];
    case mjGEOM_CAPSULE:
      return pos[2] - std::abs(R[8]) * s[1] - s[0];
    case mjGEOM_BOX:
      return pos[2] - std::abs(R[6]) * s[0] - std::abs(R[7]) * s[1] - std::abs(R[8]) * s[2];
    case mjGEOM_CYLINDER:
      return pos[2] - std::abs(R[8]) * s[1] - std::sqrt(std::max(0.0, 1.0 - R[8] * R[8])) * s[0];
    default:
      return pos[2] - m->geom_rbound[g];
  }
}

// The actuator of joint j (robot.joints[i] of the config): a plain torque motor whose ctrlrange, if any,
// allows the config's torque limit.
int JointActuator(const mjModel* m, const RobotConfig& config, const std::string& where, int i, int j) {
  const std::string& name = config.joint_names[i];
  int act = -1;
  for (int a = 0; a < m->nu; ++a)
    if (m->actuator_trntype[a] == mjTRN_JOINT && m->actuator_trnid[2 * a] == j) act = a;
  if (act < 0) throw Error(where + ": joint \"" + name + "\" has no actuator in the model (a motor is expected)");
  if (m->actuator_gainprm[act * mjNGAIN] != 1 || m->actuator_biastype[act] != mjBIAS_NONE)
    throw Error(where + ": actuator of \"" + name + "\" is not a plain torque motor (gear 1, no bias)");
  if (m->actuator_ctrllimited[act] && m->actuator_ctrlrange[2 * act + 1] + 1e-9 < config.torque_limit[i])
    throw Error(where + ": robot.torque_limit[" + std::to_string(i) +
                "] = " + std::to_string(config.torque_limit[i]) + " N m exceeds the model's actuator ctrlrange " +
                std::to_string(m->actuator_ctrlrange[2 * act + 1]) + " for \"" + name + "\"");
  return act;
}

// Physics settings of the config win over the MJCF's <option>; with Kd as joint damping, the config's kd goes
// to the joints' dofs (dof_adr) and their actuators (actuator) lose the ctrlrange.
void ApplyPhysicsSettings(const RobotConfig& config, const std::vector<int>& dof_adr, const std::vector<int>& actuator,
                          mjModel* m) {
  m->opt.timestep = config.timestep;
  if (!config.solver.empty())
    m->opt.solver = config.solver == "newton" ? mjSOL_NEWTON : config.solver == "cg" ? mjSOL_CG : mjSOL_PGS;
  if (!config.cone.empty()) m->opt.cone = config.cone == "elliptic" ? mjCONE_ELLIPTIC : mjCONE_PYRAMIDAL;
  if (!config.jacobian.empty())
    m->opt.jacobian =
        config.jacobian == "dense" ? mjJAC_DENSE : config.jacobian == "sparse" ? mjJAC_SPARSE : mjJAC_AUTO;
  if (config.solver_iterations > 0) m->opt.iterations = config.solver_iterations;
  if (config.solver_tolerance > 0) m->opt.tolerance = config.solver_tolerance;
  if (KdIsJointDamping(config.damping)) {
    m->opt.integrator = config.damping == PdDamping::kImplicit ? mjINT_IMPLICIT : mjINT_EULER;
    for (int i = 0; i < config.num_joints(); ++i) {
      m->dof_damping[dof_adr[i]] = config.kd[i];
      // The motor command is Kp e plus the damping MuJoCo takes off again, which may exceed the torque limit;
      // ApplyPd bounds the whole PD torque instead of the ctrlrange.
      m->actuator_ctrllimited[actuator[i]] = 0;
    }
  }
}

}  // namespace

std::shared_ptr<const Robot> Robot::Load(const RobotConfig& config) {
  return FromModel(config, LoadModel(config.mjcf_path));
}

std::shared_ptr<const Robot> Robot::FromModel(const RobotConfig& config, ModelPtr model) {
  std::shared_ptr<Robot> r(new Robot());
  r->config_ = config;
  r->model_ = std::move(model);
  r->Resolve();
  return r;
}

void Robot::Resolve() {
  mjModel* m = model_.get();
  const std::string where = "robot config for " + config_.mjcf_path;
  const int n = num_joints();
  for (int i = 0; i < n; ++i) {
    const std::string& name = config_.joint_names[i];
    const int j = mj_name2id(m, mjOBJ_JOINT, name.c_str());
    if (j < 0)
      throw Error(where + ": robot.joints[" + std::to_string(i) + "] = \"" + name + "\": the model has no such joint");
    if (m->jnt_type[j] != mjJNT_HINGE && m->jnt_type[j] != mjJNT_SLIDE)
      throw Error(where + ": robot.joints: \"" + name + "\" is not a hinge or slide joint");
    qpos_adr_.push_back(m->jnt_qposadr[j]);
    dof_adr_.push_back(m->jnt_dofadr[j]);
    const bool limited = m->jnt_limited[j];
    range_low_.push_back(limited ? m->jnt_range[2 * j] : -mjMAXVAL);
    range_high_.push_back(limited ? m->jnt_range[2 * j + 1] : mjMAXVAL);
    actuator_.push_back(JointActuator(m, config_, where, i, j));
  }
  if (m->nu != n)
    throw Error(where + ": the model has " + std::to_string(m->nu) + " actuators but robot.joints lists " +
                std::to_string(n) + " joints");

  auto body = [&](const std::string& name, const std::string& field) {
    const int id = mj_name2id(m, mjOBJ_BODY, name.c_str());
    if (id < 0) throw Error(where + ": " + field + " = \"" + name + "\": the model has no such body");
    return id;
  };
  root_body_ = body(config_.root_body, "robot.root_body");
  if (m->body_jntnum[root_body_] < 1 || m->jnt_type[m->body_jntadr[root_body_]] != mjJNT_FREE)
    throw Error(where + ": robot.root_body \"" + config_.root_body + "\" has no free joint");
  torso_body_ = body(config_.torso_body, "robot.torso_body");
  imu_site_ = mj_name2id(m, mjOBJ_SITE, config_.imu_site.c_str());
  if (imu_site_ < 0) throw Error(where + ": robot.imu_site = \"" + config_.imu_site + "\": the model has no such site");
  for (const std::string& name : config_.key_points) {
    PointRef p{name, false, mj_name2id(m, mjOBJ_BODY, name.c_str())};
    if (p.id < 0) p = PointRef{name, true, mj_name2id(m, mjOBJ_SITE, name.c_str())};
    if (p.id < 0) throw Error(where + ": robot.key_points: \"" + name + "\" is neither a body nor a site of the model");
    key_points_.push_back(p);
  }
  for (const std::string& name : config_.feet) {
    const int b = body(name, "robot.feet");
    feet_.push_back(b);
    for (int g = 0; g < m->ngeom; ++g)
      if (m->geom_bodyid[g] == b && (m->geom_contype[g] || m->geom_conaffinity[g])) foot_geoms_.push_back(g);
  }
  if (foot_geoms_.empty()) throw Error(where + ": robot.feet: the foot bodies have no collision geoms");
  if (config_.floor_contacts == "feet")
    for (int g = 0; g < m->ngeom; ++g)
      if (m->geom_bodyid[g] != 0 && std::find(feet_.begin(), feet_.end(), m->geom_bodyid[g]) == feet_.end()) {
        m->geom_contype[g] = 0;
        m->geom_conaffinity[g] = 0;
      }
  for (const std::string& name : config_.hands) hands_.push_back(body(name, "robot.hands"));

  ApplyPhysicsSettings(config_, dof_adr_, actuator_, m);
}

double Robot::total_mass() const {
  double mass = 0;
  for (int b = 1; b < model_->nbody; ++b) mass += model_->body_mass[b];
  return mass;
}

const mjtNum* Robot::PointPos(const mjData* d, const PointRef& p) {
  return p.is_site ? d->site_xpos + 3 * p.id : d->xpos + 3 * p.id;
}

void Robot::SetDefaultState(mjData* d) const {
  const mjModel* m = model_.get();
  mj_resetData(m, d);
  const int root_q = m->jnt_qposadr[m->body_jntadr[root_body_]];
  d->qpos[root_q + 0] = 0;
  d->qpos[root_q + 1] = 0;
  d->qpos[root_q + 2] = config_.root_height;
  d->qpos[root_q + 3] = 1;  // w-first identity
  d->qpos[root_q + 4] = d->qpos[root_q + 5] = d->qpos[root_q + 6] = 0;
  for (int i = 0; i < num_joints(); ++i) d->qpos[qpos_adr_[i]] = config_.default_pose[i];
}

double Robot::FootLowestZ(const mjData* d, int foot) const {
  double z = std::numeric_limits<double>::infinity();
  for (int g : foot_geoms_)
    if (model_->geom_bodyid[g] == feet_[foot]) z = std::min(z, GeomLowestZ(model_.get(), d, g));
  return z;
}

double Robot::LowestFootZ(const mjData* d) const {
  double z = std::numeric_limits<double>::infinity();
  for (int g : foot_geoms_) z = std::min(z, GeomLowestZ(model_.get(), d, g));
  return z;
}

}  // namespace mimicpool
