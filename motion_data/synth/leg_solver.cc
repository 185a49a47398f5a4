// motion synth: leg IK (damped least squares on MuJoCo body Jacobians), balance and the per-clip solve.
#include "motion_data/synth/synth_internal.h"

namespace mimicpool {
namespace synth {

void Solver::SolveLegs(const double* targets, double* pos_err, double* rot_err) {
  const mjModel* m = c.m;
  mjData* d = data.get();
  const int nv = m->nv;
  double target_quat[2][4];
  for (int side = 0; side < 2; ++side) {
    double yaw[4];
    YawQuat(targets[4 * side + 3], yaw);
    mju_mulQuat(target_quat[side], yaw, c.foot_quat[side]);
  }
  for (int it = 0;; ++it) {
    mj_kinematics(m, d);
    mj_comPos(m, d);  // mj_jacBody needs cdof and subtree_com
    double err[2][6];
    bool done[2];
    *pos_err = *rot_err = 0;
    for (int side = 0; side < 2; ++side) {
      const int body = c.foot_body[side];
      for (int k = 0; k < 3; ++k) err[side][k] = targets[4 * side + k] - d->xpos[3 * body + k];
      double inv[4], rel[4];
      mju_negQuat(inv, d->xquat + 4 * body);
      mju_mulQuat(rel, target_quat[side], inv);  // world-frame rotation still to go
      mju_quat2Vel(err[side] + 3, rel, 1);
      const double pe = mju_norm3(err[side]), re = mju_norm3(err[side] + 3);
      done[side] = pe < kIkPosTol && re < kIkRotTol;
      *pos_err = std::max(*pos_err, pe);
      *rot_err = std::max(*rot_err, re);
    }
    if ((done[0] && done[1]) || it == kIkIterations) return;
    for (int side = 0; side < 2; ++side) {
      if (done[side]) continue;
      mj_jacBody(m, d, jacp.data(), jacr.data(), c.foot_body[side]);
      double jac[36];  // 6 x 6: rows = translation, rotation; columns = the leg's joints
      for (int k = 0; k < 6; ++k) {
        const int dof = c.robot->dof_adr()[c.leg[side][k]];
        for (int r = 0; r < 3; ++r) {
          jac[6 * r + k] = jacp[r * nv + dof];
          jac[6 * (r + 3) + k] = jacr[r * nv + dof];
        }
      }
      // dq = J^T (J J^T + lambda^2 I)^-1 e
      double a[36], y[6], dq[6];
      for (int r = 0; r < 6; ++r)
        for (int s = 0; s < 6; ++s) {
          double v = r == s ? kIkDamping2 : 0.0;
          for (int k = 0; k < 6; ++k) v += jac[6 * r + k] * jac[6 * s + k];
          a[6 * r + s] = v;
        }
      mju_cholFactor(a, 6, 1e-12);
      mju_cholSolve(y, a, err[side], 6);
      double largest = 0;
      for (int k = 0; k < 6; ++k) {
        dq[k] = 0;
        for (int r = 0; r < 6; ++r) dq[k] += jac[6 * r + k] * y[r];
        largest = std::max(largest, std::abs(dq[k]));
      }
      const double shrink = largest > kIkMaxStep ? kIkMaxStep / largest : 1.0;
      for (int k = 0; k < 6; ++k) {
        const int i = c.leg[side][k];
        mjtNum& q = d->qpos[c.robot->qpos_adr()[i]];
        q = std::clamp(q + shrink * dq[k], c.robot->range_low()[i], c.robot->range_high()[i]);
      }
    }
  }
}

bool Solver::Solve(const Plan& plan, MotionClip* clip, std::string* why) {
  const mjModel* m = c.m;
  const Robot& robot = *c.robot;
  mjData* d = data.get();
  mj_resetData(m, d);
  for (int i = 0; i < c.nj; ++i) d->qpos[robot.qpos_adr()[i]] = c.def[i];
  const int n = plan.frames, nj = c.nj, rq = c.root_qpos;
  clip->fps = plan.fps;
  clip->root_pos.resize(3 * n);
  clip->root_quat.resize(4 * n);
  clip->joint_pos.resize(static_cast<size_t>(nj) * n);
  double shift[2] = {0, 0};  // balance correction of the pelvis, carried over frames (continuity)
  char buf[256];
  for (int f = 0; f < n; ++f) {
    const double* p = plan.pelvis_at(f);
    d->qpos[rq + 0] = p[0] + shift[0];
    d->qpos[rq + 1] = p[1] + shift[1];
    d->qpos[rq + 2] = p[2];
    RpyQuat(p[3], p[4], p[5], d->qpos + rq + 3);
    const double* row = plan.joints_at(f);
    for (int i = 0; i < nj; ++i)
      if (!c.is_leg[i]) d->qpos[robot.qpos_adr()[i]] = std::clamp(row[i], robot.range_low()[i], robot.range_high()[i]);
    double pos_err = 0, rot_err = 0;
    for (int b = 0;; ++b) {
      SolveLegs(plan.foot_at(f, 0), &pos_err, &rot_err);
      if (!plan.balance) break;
      // The centre of mass should sit where the default pose has it, moved as the plan moves the pelvis.
      const mjtNum* com = d->subtree_com + 3 * robot.root_body();
      const double cy = std::cos(p[5]), sy = std::sin(p[5]);
      const double ex = p[0] + cy * c.com_home[0] - sy * c.com_home[1] - com[0];
      const double ey = p[1] + sy * c.com_home[0] + cy * c.com_home[1] - com[1];
      if (std::hypot(ex, ey) < kBalanceTol || b == kBalanceIterations) break;
      shift[0] += ex;
      shift[1] += ey;
      d->qpos[rq + 0] += ex;
      d->qpos[rq + 1] += ey;
    }
    if (pos_err > kIkPosFail || rot_err > kIkRotFail) {
      std::snprintf(buf, sizeof buf, "IK did not converge at frame %d (%.4f m, %.4f rad)", f, pos_err, rot_err);
      *why = buf;
      return false;
    }
    const double lowest = robot.LowestFootZ(d);
    if (lowest < kMinFootZ) {
      std::snprintf(buf, sizeof buf, "a foot is %.4f m below the floor at frame %d", lowest, f);
      *why = buf;
      return false;
    }
    std::copy(d->qpos + rq, d->qpos + rq + 3, &clip->root_pos[3 * f]);
    std::copy(d->qpos + rq + 3, d->qpos + rq + 7, &clip->root_quat[4 * f]);
    for (int i = 0; i < nj; ++i) clip->joint_pos[static_cast<size_t>(nj) * f + i] = d->qpos[robot.qpos_adr()[i]];
  }
  for (int f = 0; f + 1 < n; ++f) {
    double root = 0, joint = 0;
    for (int k = 0; k < 3; ++k) root += std::pow(clip->root_pos[3 * f + 3 + k] - clip->root_pos[3 * f + k], 2);
    for (int i = 0; i < nj; ++i)
      joint = std::max(joint, std::abs(clip->joint_pos[nj * (f + 1) + i] - clip->joint_pos[nj * f + i]));
    root = std::sqrt(root) * plan.fps;
    joint *= plan.fps;
    if (root > kMaxRootSpeed || joint > kMaxJointSpeed) {
      std::snprintf(buf, sizeof buf, "too fast at frame %d (root %.2f m/s, joint %.2f rad/s)", f, root, joint);
      *why = buf;
      return false;
    }
  }
  return true;
}

}  // namespace synth
}  // namespace mimicpool
