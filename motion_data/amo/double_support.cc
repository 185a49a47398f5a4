#include "motion_data/amo/double_support.h"

#include <algorithm>
#include <cmath>

#include "envs/common/error.h"
#include "envs/mujoco/mj_util.h"
#include "envs/mujoco/quat.h"
#include "envs/robot/robot_sim.h"
#include "motion_data/retarget/body_ik.h"

namespace mimicpool {
namespace {

// Andrew's monotone chain: the convex hull of (x, y) points, counter-clockwise.
std::vector<double> ConvexHull(std::vector<std::pair<double, double>> p) {
  std::sort(p.begin(), p.end());
  p.erase(std::unique(p.begin(), p.end()), p.end());
  if (p.size() < 3) throw Error("support polygon: the feet give fewer than 3 distinct corners");
  const auto cross = [](const auto& o, const auto& a, const auto& b) {
    return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
  };
  std::vector<std::pair<double, double>> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k - 1);
  std::vector<double> out;
  for (const auto& [x, y] : h) {
    out.push_back(x);
    out.push_back(y);
  }
  return out;
}

// The footprint of a foot collision geom: a box's bottom corners, a mesh's vertices, else its bounding circle.
void AddFootprint(const mjModel* m, const mjData* d, int g, std::vector<std::pair<double, double>>* out) {
  const mjtNum* pos = d->geom_xpos + 3 * g;
  const mjtNum* mat = d->geom_xmat + 9 * g;
  const auto add_local = [&](double x, double y, double z) {
    out->push_back({pos[0] + mat[0] * x + mat[1] * y + mat[2] * z, pos[1] + mat[3] * x + mat[4] * y + mat[5] * z});
  };
  if (m->geom_type[g] == mjGEOM_BOX) {
    const mjtNum* s = m->geom_size + 3 * g;
    for (int sx : {-1, 1})
      for (int sy : {-1, 1}) add_local(sx * s[0], sy * s[1], -s[2]);
  } else if (m->geom_type[g] == mjGEOM_MESH && m->geom_dataid[g] >= 0) {
    const int mesh = m->geom_dataid[g];
    for (int v = 0; v < m->mesh_vertnum[mesh]; ++v) {
      const float* p = m->mesh_vert + 3 * (m->mesh_vertadr[mesh] + v);
      add_local(p[0], p[1], p[2]);
    }
  } else {
    const double r = m->geom_rbound[g];
    for (int a = 0; a < 8; ++a) out->push_back({pos[0] + r * std::cos(a * M_PI / 4), pos[1] + r * std::sin(a * M_PI / 4)});
  }
}

}  // namespace

double InsideConvexPolygon(const std::vector<double>& poly, double x, double y) {
  const size_t n = poly.size() / 2;
  double inside = HUGE_VAL;
  for (size_t i = 0; i < n; ++i) {
    const double x0 = poly[2 * i], y0 = poly[2 * i + 1];
    const double x1 = poly[2 * ((i + 1) % n)], y1 = poly[2 * ((i + 1) % n) + 1];
    const double len = std::hypot(x1 - x0, y1 - y0);
    // Counter-clockwise: the inside is to the left of every edge.
    inside = std::min(inside, ((x1 - x0) * (y - y0) - (y1 - y0) * (x - x0)) / len);
  }
  return inside;
}

DoubleSupportSolver::DoubleSupportSolver(std::shared_ptr<const Robot> robot, const DoubleSupportOptions& options)
    : robot_(std::move(robot)), options_(options) {
  const Robot& r = *robot_;
  if (r.num_joints() < kAmoLowerJoints || r.feet().size() != 2)
    throw Error("AMO's double-support problem needs a robot with 15 lower-body joints first and two feet");
  const mjModel* m = r.model();
  DataPtr d = MakeData(m);
  r.SetDefaultState(d.get());
  mj_kinematics(m, d.get());
  d->qpos[m->jnt_qposadr[m->body_jntadr[r.root_body()]] + 2] -= r.LowestFootZ(d.get());
  mj_kinematics(m, d.get());
  stand_qpos_.assign(d->qpos, d->qpos + m->nq);
  std::vector<std::pair<double, double>> corners;
  for (int f = 0; f < 2; ++f) {
    const int b = r.feet()[f];
    std::copy(d->xpos + 3 * b, d->xpos + 3 * b + 3, foot_pos_[f]);
    std::copy(d->xquat + 4 * b, d->xquat + 4 * b + 4, foot_quat_[f]);
  }
  for (int g : r.foot_geoms()) AddFootprint(m, d.get(), g, &corners);
  polygon_ = ConvexHull(corners);
  for (size_t i = 0; i < polygon_.size(); i += 2) {
    support_center_[0] += polygon_[i] / (polygon_.size() / 2);
    support_center_[1] += polygon_[i + 1] / (polygon_.size() / 2);
  }
}

DoubleSupportResult DoubleSupportSolver::Solve(const DoubleSupportCommand& c) const {
  const Robot& r = *robot_;
  const mjModel* m = r.model();
  const int nj = r.num_joints();
  if (static_cast<int>(c.arm_q.size()) != nj - kAmoLowerJoints)
    throw Error("double support: " + std::to_string(c.arm_q.size()) + " arm joint angles, the robot has " +
                std::to_string(nj - kAmoLowerJoints) + " joints after the 15 lower-body ones");
  for (double v : {c.height_m, c.torso_rpy[0], c.torso_rpy[1], c.torso_rpy[2]})
    if (!std::isfinite(v)) throw Error("double support: a command value is not finite");
  DataPtr d = MakeData(m);
  std::copy(stand_qpos_.begin(), stand_qpos_.end(), d->qpos);
  BodyIk ik(r);
  for (int j = kAmoLowerJoints; j < nj; ++j) {
    const double q = std::clamp(c.arm_q[j - kAmoLowerJoints], r.range_low()[j], r.range_high()[j]);
    d->qpos[r.qpos_adr()[j]] = q;
    ik.Restrict(j, q, q);  // the arms are given
  }
  std::vector<IkPoint> points;
  std::vector<IkOrientation> orientations;
  for (int f = 0; f < 2; ++f) {
    IkPoint p;
    p.body = r.feet()[f];
    std::copy(foot_pos_[f], foot_pos_[f] + 3, p.target);
    p.weight = options_.foot_weight;
    points.push_back(p);
    IkOrientation o;
    o.body = r.feet()[f];
    std::copy(foot_quat_[f], foot_quat_[f] + 4, o.target);
    o.weight = options_.foot_rot_weight;
    orientations.push_back(o);
  }
  IkPoint pelvis;
  pelvis.body = r.root_body();
  pelvis.target[2] = c.height_m;
  pelvis.weight = options_.height_weight;
  pelvis.axis_weight[0] = pelvis.axis_weight[1] = 0;  // only the height is commanded
  points.push_back(pelvis);
  IkOrientation torso;
  torso.body = r.torso_body();
  double torso_quat[4];
  quat::FromRollPitchYaw(c.torso_rpy, torso_quat);
  std::copy(torso_quat, torso_quat + 4, torso.target);
  torso.weight = options_.torso_weight;
  orientations.push_back(torso);
  IkCom com;
  com.target[0] = support_center_[0];
  com.target[1] = support_center_[1];
  com.weight = options_.com_weight;
  IkOptions io;
  io.iterations = options_.iterations;
  io.posture_weight = options_.posture_weight;
  io.max_step = 0.1;

  DoubleSupportResult res;
  res.iterations = ik.Solve(d.get(), points, orientations, io, com);
  mj_comPos(m, d.get());
  for (int f = 0; f < 2; ++f) {
    const int b = r.feet()[f];
    double e = 0;
    for (int k = 0; k < 3; ++k) e += (d->xpos[3 * b + k] - foot_pos_[f][k]) * (d->xpos[3 * b + k] - foot_pos_[f][k]);
    res.foot_error_m = std::max(res.foot_error_m, std::sqrt(e));
    res.foot_rot_error_rad = std::max(res.foot_rot_error_rad, quat::AngleBetween(d->xquat + 4 * b, foot_quat_[f]));
  }
  res.torso_error_rad = quat::AngleBetween(d->xquat + 4 * r.torso_body(), torso_quat);
  res.height_error_m = std::abs(d->xpos[3 * r.root_body() + 2] - c.height_m);
  const mjtNum* cm = d->subtree_com + 3 * r.root_body();
  res.com_margin_m = InsideConvexPolygon(polygon_, cm[0], cm[1]);
  res.qpos.assign(d->qpos, d->qpos + m->nq);
  for (int j = 0; j < kAmoLowerJoints; ++j) res.lower.push_back(d->qpos[r.qpos_adr()[j]]);
  res.solved = res.foot_error_m <= options_.foot_tolerance_m &&
               res.foot_rot_error_rad <= options_.foot_rot_tolerance_rad &&
               res.torso_error_rad <= options_.torso_tolerance_rad &&
               res.height_error_m <= options_.height_tolerance_m && res.com_margin_m >= options_.com_margin_m;
  return res;
}

// What counts as held (see HoldResult).
constexpr struct {
  double root_drift_m = 0.02, height_drift_m = 0.01, torso_drift_rad = 0.05, torso_error_rad = 0.15, foot_lift_m = 0.01;
} kHold;

namespace {
HoldResult HoldPoseAtThisStep(const Robot& robot, const std::vector<double>& qpos, double seconds);
}  // namespace

HoldResult HoldPose(const Robot& robot, const std::vector<double>& qpos, double seconds) {
  // The stiffened PD below is an explicit spring, stable up to 5 ms: a robot simulated with a longer step
  // (the 10 ms training default) holds its poses on a copy at 5 ms substeps and the same control period.
  constexpr double kHoldTimestep = 0.005;
  const RobotConfig& rc = robot.config();
  if (rc.timestep <= kHoldTimestep + 1e-12) return HoldPoseAtThisStep(robot, qpos, seconds);
  RobotConfig fine = rc;
  const int split = static_cast<int>(std::ceil(rc.timestep / kHoldTimestep - 1e-9));
  fine.timestep = rc.timestep / split;
  fine.decimation = rc.decimation * split;
  return HoldPoseAtThisStep(*Robot::Load(fine), qpos, seconds);
}

namespace {
HoldResult HoldPoseAtThisStep(const Robot& robot, const std::vector<double>& qpos, double seconds) {
  constexpr double kHoldStiffness = 10;
  const mjModel* m = robot.model();
  if (static_cast<int>(qpos.size()) != m->nq) throw Error("hold: qpos of another model");
  RobotSimOptions so;
  RobotSim sim(robot, so);
  // Stiffened lower body (see the header); the arms keep their gains, since stiff PD on the light wrists
  // chatters against the torque limits at this timestep.
  for (int j = 0; j < kAmoLowerJoints; ++j) {
    sim.gains().kp[j] *= kHoldStiffness;
    sim.gains().kd[j] *= std::sqrt(kHoldStiffness);
  }
  mjData* d = sim.data();
  mj_resetData(m, d);
  std::copy(qpos.begin(), qpos.end(), d->qpos);
  sim.FinishReset();
  const RobotConfig& rc = robot.config();
  const int nj = robot.num_joints();
  std::vector<double> action(nj);
  const int root_q = sim.root_qpos();
  double torso_cmd[4];  // the solved torso orientation
  std::copy(d->xquat + 4 * robot.torso_body(), d->xquat + 4 * robot.torso_body() + 4, torso_cmd);
  // The first kSettleS are the pose settling into its contacts and the PD's deflection under load; the drift
  // is measured from where it settled, so that a pose that stands still counts as held and one that keeps
  // moving (tipping, sliding, sinking) does not.
  constexpr double kSettleS = 0.3;
  const int settle_steps = static_cast<int>(std::lround(kSettleS / rc.control_dt()));
  double x0 = 0, y0 = 0, z0 = 0, torso0[4] = {1, 0, 0, 0};
  HoldResult h;
  long saturated = 0, joint_steps = 0;
  const int steps = settle_steps + static_cast<int>(std::lround(seconds / rc.control_dt()));
  for (int s = 0; s < steps; ++s) {
    for (int j = 0; j < nj; ++j) {
      const double target = qpos[robot.qpos_adr()[j]];
      action[j] = (target - rc.default_pose[j]) / rc.action_scale;
    }
    if (!sim.Step(action, nullptr, nullptr)) {
      h.root_drift_m = HUGE_VAL;
      return h;
    }
    const double* torso = d->xquat + 4 * robot.torso_body();
    h.torso_error_rad = std::max(h.torso_error_rad, quat::AngleBetween(torso, torso_cmd));
    for (size_t f = 0; f < robot.feet().size(); ++f)
      h.foot_lift_m = std::max(h.foot_lift_m, robot.FootLowestZ(d, static_cast<int>(f)));
    for (int j = 0; j < nj; ++j) {
      saturated += std::abs(d->ctrl[robot.actuator()[j]]) >= 0.999 * rc.torque_limit[j];
      ++joint_steps;
    }
    if (s + 1 == settle_steps) {
      x0 = d->qpos[root_q], y0 = d->qpos[root_q + 1], z0 = d->qpos[root_q + 2];
      std::copy(torso, torso + 4, torso0);
      h.settle_root_m = std::hypot(x0 - qpos[root_q], y0 - qpos[root_q + 1]);
    }
    if (s + 1 <= settle_steps) continue;
    h.root_drift_m = std::max(h.root_drift_m, std::hypot(d->qpos[root_q] - x0, d->qpos[root_q + 1] - y0));
    h.height_drift_m = std::max(h.height_drift_m, std::abs(d->qpos[root_q + 2] - z0));
    h.torso_drift_rad = std::max(h.torso_drift_rad, quat::AngleBetween(torso, torso0));
  }
  h.saturated_share = joint_steps ? static_cast<double>(saturated) / joint_steps : 0.0;
  h.held = h.root_drift_m < kHold.root_drift_m && h.height_drift_m < kHold.height_drift_m &&
           h.torso_drift_rad < kHold.torso_drift_rad && h.torso_error_rad < kHold.torso_error_rad &&
           h.foot_lift_m < kHold.foot_lift_m;
  return h;
}
}  // namespace

}  // namespace mimicpool
