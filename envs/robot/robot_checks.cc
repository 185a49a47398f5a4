#include "envs/robot/robot_checks.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "envs/common/error.h"
#include "envs/robot/pd_controller.h"

namespace mimicpool {
namespace {

// Root qpos address of the robot's free joint.
int RootQpos(const Robot& robot) {
  const mjModel* m = robot.model();
  return m->jnt_qposadr[m->body_jntadr[robot.root_body()]];
}
int RootDof(const Robot& robot) {
  const mjModel* m = robot.model();
  return m->jnt_dofadr[m->body_jntadr[robot.root_body()]];
}

void StepGuarded(const mjModel* m, mjData* d) {
  std::string err;
  if (!Guarded([&] { mj_step(m, d); }, &err)) throw Error(err);
}

}  // namespace

void PlaceOnFloor(const Robot& robot, mjData* d) {
  const mjModel* m = robot.model();
  robot.SetDefaultState(d);
  mj_kinematics(m, d);
  d->qpos[RootQpos(robot) + 2] -= robot.LowestFootZ(d);
  mj_forward(m, d);
}

HoldResult RunFixedBaseHold(const Robot& robot, double offset, double duration, double tolerance) {
  const mjModel* m = robot.model();
  const RobotConfig& cfg = robot.config();
  const int n = robot.num_joints();
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  robot.SetDefaultState(d);
  const int rq = RootQpos(robot), rv = RootDof(robot);
  d->qpos[rq + 2] = 1.5;  // well above the floor
  HoldResult result;
  result.tolerance = tolerance;
  result.joints.resize(n);
  for (int i = 0; i < n; ++i) {
    const double q0 = cfg.default_pose[i];
    // Offset towards the side with more room so the start stays inside the range.
    const double sign = (robot.range_high()[i] - q0 >= q0 - robot.range_low()[i]) ? 1.0 : -1.0;
    d->qpos[robot.qpos_adr()[i]] = q0 + sign * offset;
    result.joints[i].name = cfg.joint_names[i];
    result.joints[i].start_error = offset;
  }
  double base_qpos[7];
  for (int k = 0; k < 7; ++k) base_qpos[k] = d->qpos[rq + k];
  const PdGains gains = NominalGains(cfg);
  const int steps = static_cast<int>(std::lround(duration / cfg.timestep));
  std::vector<double> last_violation(n, 0.0);
  const auto t0 = std::chrono::steady_clock::now();
  for (int s = 1; s <= steps; ++s) {
    ApplyPd(robot, gains, cfg.default_pose.data(), nullptr, d);
    StepGuarded(m, d);
    // Hold the pelvis: put the base back after every substep.
    for (int k = 0; k < 7; ++k) d->qpos[rq + k] = base_qpos[k];
    for (int k = 0; k < 6; ++k) d->qvel[rv + k] = 0;
    const double t = s * cfg.timestep;
    for (int i = 0; i < n; ++i) {
      const double e = std::abs(d->qpos[robot.qpos_adr()[i]] - cfg.default_pose[i]);
      if (!std::isfinite(e)) throw Error("robot hold: simulation diverged (NaN) at t = " + std::to_string(t) + " s");
      JointSettling& js = result.joints[i];
      if (e >= tolerance) last_violation[i] = t;
      if (std::abs(t - 1.0) < 0.5 * cfg.timestep) js.error_at_1s = e;
      if (t >= 1.0) js.max_error_late = std::max(js.max_error_late, e);
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.wall_ms_per_policy_step = 1e3 * wall / steps * cfg.decimation;
  result.passed = true;
  for (int i = 0; i < n; ++i) {
    JointSettling& js = result.joints[i];
    js.settle_time = last_violation[i] < duration - 0.5 * cfg.timestep ? last_violation[i] : -1;
    if (js.max_error_late >= tolerance) result.passed = false;
  }
  return result;
}

StandResult RunStanding(const Robot& robot, double duration, double sample_every) {
  const mjModel* m = robot.model();
  const RobotConfig& cfg = robot.config();
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  PlaceOnFloor(robot, d);
  const int rq = RootQpos(robot);
  const double x0 = d->qpos[rq], y0 = d->qpos[rq + 1], z0 = d->qpos[rq + 2];
  const PdGains gains = NominalGains(cfg);
  StandResult result;
  const int steps = static_cast<int>(std::lround(duration / cfg.timestep));
  const int sample_steps = std::max(1, static_cast<int>(std::lround(sample_every / cfg.timestep)));
  result.time_up = duration;
  for (int s = 0; s <= steps; ++s) {
    const double t = s * cfg.timestep;
    const double* q = d->qpos + rq;
    const double tilt = std::acos(std::clamp(1 - 2 * (q[4] * q[4] + q[5] * q[5]), -1.0, 1.0));
    const double h = q[2];
    if (!result.fell && (h < 0.5 * z0 || tilt > 0.8 || !std::isfinite(h))) {
      result.fell = true;
      result.time_up = t;
    }
    if (s % sample_steps == 0)
      result.samples.push_back({t, h, std::hypot(q[0] - x0, q[1] - y0), tilt});
    if (s == steps) break;
    ApplyPd(robot, gains, cfg.default_pose.data(), nullptr, d);
    StepGuarded(m, d);
  }
  return result;
}

}  // namespace mimicpool
