#include "motion_data/retarget/body_ik.h"

#include <algorithm>
#include <cmath>

namespace mimicpool {
namespace {

// A 3 x nv Jacobian as MuJoCo writes it (row-major).
using RowJac = Eigen::Map<const Eigen::Matrix<mjtNum, 3, Eigen::Dynamic, Eigen::RowMajor>>;

}  // namespace

BodyIk::BodyIk(const Robot& robot) : robot_(robot), nv_(robot.model()->nv) {
  H_.resize(nv_, nv_);
  g_.resize(nv_);
  dq_.resize(nv_);
  jacp_.resize(3 * nv_);
  jacr_.resize(3 * nv_);
  const mjModel* m = robot.model();
  for (int j = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] != mjJNT_HINGE && m->jnt_type[j] != mjJNT_SLIDE) continue;
    if (!m->jnt_limited[j]) continue;
    joint_qpos_.push_back(m->jnt_qposadr[j]);
    joint_dof_.push_back(m->jnt_dofadr[j]);
    low_.push_back(m->jnt_range[2 * j]);
    high_.push_back(m->jnt_range[2 * j + 1]);
  }
  for (int j = 0; j < robot.num_joints(); ++j) {
    posture_qpos_.push_back(robot.qpos_adr()[j]);
    posture_dof_.push_back(robot.dof_adr()[j]);
    posture_.push_back(robot.config().default_pose[j]);
  }
}

void BodyIk::Restrict(int j, double low, double high) {
  const int adr = robot_.qpos_adr()[j];
  for (size_t k = 0; k < joint_qpos_.size(); ++k) {
    if (joint_qpos_[k] != adr) continue;
    low_[k] = std::max(low_[k], low);
    high_[k] = std::min(high_[k], high);
  }
}

int BodyIk::Clamp(mjtNum* qpos) const {
  int outside = 0;
  for (size_t k = 0; k < joint_qpos_.size(); ++k) {
    mjtNum& q = qpos[joint_qpos_[k]];
    if (q < low_[k] || q > high_[k]) ++outside;
    q = std::clamp(q, low_[k], high_[k]);
  }
  return outside;
}

void BodyIk::AddPoints(const mjData* d, const std::vector<IkPoint>& points) {
  const mjModel* m = robot_.model();
  for (const IkPoint& p : points) {
    if (p.weight <= 0) continue;
    const mjtNum* x = p.site >= 0 ? d->site_xpos + 3 * p.site : d->xpos + 3 * p.body;
    mj_jac(m, d, jacp_.data(), nullptr, x, p.body);
    const RowJac J(jacp_.data(), 3, nv_);
    const Eigen::Vector3d e(p.target[0] - x[0], p.target[1] - x[1], p.target[2] - x[2]);
    if (p.axis_weight[0] == 1 && p.axis_weight[1] == 1 && p.axis_weight[2] == 1) {
      const double w2 = p.weight * p.weight;
      H_.noalias() += w2 * J.transpose() * J;
      g_.noalias() += w2 * J.transpose() * e;
      continue;
    }
    for (int a = 0; a < 3; ++a) {
      const double w2 = (p.weight * p.axis_weight[a]) * (p.weight * p.axis_weight[a]);
      H_.noalias() += w2 * J.row(a).transpose() * J.row(a);
      g_.noalias() += w2 * J.row(a).transpose() * e[a];
    }
  }
}

void BodyIk::AddCom(mjData* d, const IkCom& com) {
  const mjModel* m = robot_.model();
  const int root = robot_.root_body();
  mj_jacSubtreeCom(m, d, jacp_.data(), root);
  const RowJac J(jacp_.data(), 3, nv_);
  const double w2 = com.weight * com.weight;
  for (int a = 0; a < 2; ++a) {
    H_.noalias() += w2 * J.row(a).transpose() * J.row(a);
    g_.noalias() += w2 * J.row(a).transpose() * (com.target[a] - d->subtree_com[3 * root + a]);
  }
}

void BodyIk::AddOrientations(const mjData* d, const std::vector<IkOrientation>& orientations) {
  const mjModel* m = robot_.model();
  for (const IkOrientation& o : orientations) {
    if (o.weight <= 0) continue;
    // Error as a world-frame rotation vector: q_err = q_target * q_body^-1.
    mjtNum inv[4], err[4], w[3];
    mju_negQuat(inv, d->xquat + 4 * o.body);
    mju_mulQuat(err, o.target, inv);
    if (err[0] < 0)
      for (mjtNum& v : err) v = -v;
    mju_quat2Vel(w, err, 1.0);
    mj_jacBody(m, d, nullptr, jacr_.data(), o.body);
    const RowJac J(jacr_.data(), 3, nv_);
    const Eigen::Vector3d e(w[0], w[1], w[2]);
    const double w2 = o.weight * o.weight;
    H_.noalias() += w2 * J.transpose() * J;
    g_.noalias() += w2 * J.transpose() * e;
  }
}

void BodyIk::AddPostureAndRate(const mjData* d, const IkOptions& options) {
  const double wp2 = options.posture_weight * options.posture_weight;
  for (size_t k = 0; k < posture_.size() && wp2 > 0; ++k) {
    H_(posture_dof_[k], posture_dof_[k]) += wp2;
    g_[posture_dof_[k]] += wp2 * (posture_[k] - d->qpos[posture_qpos_[k]]);
  }
  const double wr2 = options.rate_qpos ? options.rate_weight * options.rate_weight : 0.0;
  for (size_t k = 0; k < posture_qpos_.size() && wr2 > 0; ++k) {
    const int a = posture_qpos_[k];
    H_(posture_dof_[k], posture_dof_[k]) += wr2;
    g_[posture_dof_[k]] += wr2 * (options.rate_qpos[a] - d->qpos[a]);
  }
}

void BodyIk::HoldAtBounds(const mjData* d) {
  // Active set: a joint at a bound that the gradient pushes outwards takes no step.
  for (size_t k = 0; k < joint_qpos_.size(); ++k) {
    const mjtNum q = d->qpos[joint_qpos_[k]];
    const int v = joint_dof_[k];
    if ((q <= low_[k] && g_[v] < 0) || (q >= high_[k] && g_[v] > 0)) {
      H_.row(v).setZero();
      H_.col(v).setZero();
      g_[v] = 0;
    }
  }
}

bool BodyIk::Step(mjData* d, const IkOptions& options) {
  H_.diagonal().array() += options.damping;
  dq_ = H_.ldlt().solve(g_);
  // Trust region: no joint (rad) or root coordinate (m) moves more than max_step per iteration, so a
  // target that jumps cannot throw the pose into another branch in one step.
  const double largest = dq_.cwiseAbs().maxCoeff();
  if (largest > options.max_step) dq_ *= options.max_step / largest;
  mj_integratePos(robot_.model(), d->qpos, dq_.data(), 1.0);
  Clamp(d->qpos);
  return dq_.cwiseAbs().maxCoeff() < options.tolerance;
}

int BodyIk::Solve(mjData* d, const std::vector<IkPoint>& points, const std::vector<IkOrientation>& orientations,
                  const IkOptions& options, const IkCom& com) {
  const mjModel* m = robot_.model();
  Clamp(d->qpos);
  int it = 0;
  for (; it < options.iterations; ++it) {
    mj_kinematics(m, d);
    mj_comPos(m, d);
    H_.setZero();
    g_.setZero();
    AddPoints(d, points);
    if (com.weight > 0) AddCom(d, com);
    AddOrientations(d, orientations);
    AddPostureAndRate(d, options);
    HoldAtBounds(d);
    if (Step(d, options)) {
      ++it;
      break;
    }
  }
  mj_kinematics(m, d);
  return it;
}

}  // namespace mimicpool
