#include "motion_data/body_chain.h"

#include <algorithm>
#include <cmath>

namespace mimicpool {
namespace {

// out = a (x) b (w-first).
inline void Mul(const double* a, const double* b, double* out) {
  out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

// out = q v q* for a unit q: v + w t + xyz x t with t = 2 xyz x v.
inline void Rotate(const double* q, const double* v, double* out) {
  const double t0 = 2 * (q[2] * v[2] - q[3] * v[1]), t1 = 2 * (q[3] * v[0] - q[1] * v[2]),
               t2 = 2 * (q[1] * v[1] - q[2] * v[0]);
  out[0] = v[0] + q[0] * t0 + q[2] * t2 - q[3] * t1;
  out[1] = v[1] + q[0] * t1 + q[3] * t0 - q[1] * t2;
  out[2] = v[2] + q[0] * t2 + q[1] * t1 - q[2] * t0;
}

// World positions of the bodies for qpos, as mj_kinematics computes them (free, ball, hinge and slide joints;
// hinges about their anchor): the path for models the chain does not flatten.
void GenericKinematics(const mjModel* m, const double* qpos, double* xpos, double* xquat) {
  xquat[0] = 1;
  for (int b = 1; b < m->nbody; ++b) {
    const int p = m->body_parentid[b];
    double* pos = xpos + 3 * b;
    double* q = xquat + 4 * b;
    mju_rotVecQuat(pos, m->body_pos + 3 * b, xquat + 4 * p);
    for (int c = 0; c < 3; ++c) pos[c] += xpos[3 * p + c];
    mju_mulQuat(q, xquat + 4 * p, m->body_quat + 4 * b);
    for (int j = m->body_jntadr[b]; j < m->body_jntadr[b] + m->body_jntnum[b]; ++j) {
      const double* a = qpos + m->jnt_qposadr[j];
      double anchor[3], rotated[3], tmp[4];
      switch (m->jnt_type[j]) {
        case mjJNT_FREE:
          std::copy(a, a + 3, pos);
          std::copy(a + 3, a + 7, q);
          mju_normalize4(q);
          break;
        case mjJNT_BALL:
          mju_mulQuat(tmp, q, a);
          std::copy(tmp, tmp + 4, q);
          break;
        case mjJNT_HINGE: {
          // Turn about the axis through the joint's anchor: the anchor stays where it is.
          mju_rotVecQuat(anchor, m->jnt_pos + 3 * j, q);
          for (int c = 0; c < 3; ++c) anchor[c] += pos[c];
          double turn[4];
          mju_axisAngle2Quat(turn, m->jnt_axis + 3 * j, a[0]);
          mju_mulQuat(tmp, q, turn);
          std::copy(tmp, tmp + 4, q);
          mju_rotVecQuat(rotated, m->jnt_pos + 3 * j, q);
          for (int c = 0; c < 3; ++c) pos[c] = anchor[c] - rotated[c];
          break;
        }
        case mjJNT_SLIDE:
          mju_rotVecQuat(rotated, m->jnt_axis + 3 * j, q);
          for (int c = 0; c < 3; ++c) pos[c] += rotated[c] * a[0];
          break;
      }
    }
    mju_normalize4(q);
  }
}

}  // namespace

BodyChain::BodyChain(const Robot& robot) : robot_(&robot) {
  const mjModel* m = robot.model();
  generic_ = robot.num_joints() > kMaxJoints;
  const int root_joint = m->body_jntadr[robot.root_body()];
  for (int b = 1; b < m->nbody && !generic_; ++b) {
    Body body;
    body.parent = m->body_parentid[b];
    std::copy(m->body_pos + 3 * b, m->body_pos + 3 * b + 3, body.pos);
    std::copy(m->body_quat + 4 * b, m->body_quat + 4 * b + 4, body.quat);
    mju_normalize4(body.quat);
    const int jn = m->body_jntnum[b], j = m->body_jntadr[b];
    if (jn == 1 && j == root_joint && m->jnt_type[j] == mjJNT_FREE) {
      body.root = true;
    } else if (jn == 1 && m->jnt_type[j] == mjJNT_HINGE) {
      const auto& adr = robot.qpos_adr();
      const auto it = std::find(adr.begin(), adr.end(), m->jnt_qposadr[j]);
      double axis_q[4] = {0, m->jnt_axis[3 * j], m->jnt_axis[3 * j + 1], m->jnt_axis[3 * j + 2]};
      Mul(body.quat, axis_q, body.turn);
      std::copy(m->jnt_pos + 3 * j, m->jnt_pos + 3 * j + 3, body.anchor);
      body.anchored = body.anchor[0] != 0 || body.anchor[1] != 0 || body.anchor[2] != 0;
      if (it != adr.end()) {
        body.joint = static_cast<int>(it - adr.begin());
      } else if (body.anchored) {
        generic_ = true;  // a hinge off the robot's list, about an offset anchor: rare enough for the generic path
      } else {            // not in the robot's list: held at its rest angle, a fixed body
        const double half = 0.5 * m->qpos0[m->jnt_qposadr[j]], c = std::cos(half), s = std::sin(half);
        for (int k = 0; k < 4; ++k) body.quat[k] = c * body.quat[k] + s * body.turn[k];
      }
    } else if (jn != 0) {
      generic_ = true;
    }
    bodies_.push_back(body);
  }
}

void BodyChain::Positions(const double root_pos[3], const double root_quat[4], const double* joints,
                          std::vector<double>* xpos_v, std::vector<double>* xquat_v) const {
  const mjModel* m = robot_->model();
  xpos_v->resize(3 * static_cast<size_t>(m->nbody));
  xquat_v->resize(4 * static_cast<size_t>(m->nbody));
  double* xpos = xpos_v->data();
  double* xquat = xquat_v->data();
  std::fill(xpos, xpos + 3, 0.0);
  xquat[0] = 1;
  xquat[1] = xquat[2] = xquat[3] = 0;
  if (generic_) {
    std::vector<double> qpos(m->qpos0, m->qpos0 + m->nq);
    const int rq = m->jnt_qposadr[m->body_jntadr[robot_->root_body()]];
    std::copy(root_pos, root_pos + 3, qpos.begin() + rq);
    std::copy(root_quat, root_quat + 4, qpos.begin() + rq + 3);
    for (int j = 0; j < robot_->num_joints(); ++j) qpos[robot_->qpos_adr()[j]] = joints[j];
    GenericKinematics(m, qpos.data(), xpos, xquat);
    return;
  }
  // The half angles' sines and cosines first, in one pass (independent calls pipeline); single precision is a
  // thousand times finer than the library's int16 angles (0.05 mrad).
  double sines[kMaxJoints], cosines[kMaxJoints];
  for (int j = 0; j < robot_->num_joints(); ++j) {
    float sf, cf;
    sincosf(0.5f * static_cast<float>(joints[j]), &sf, &cf);
    sines[j] = sf;
    cosines[j] = cf;
  }
  for (size_t i = 0; i < bodies_.size(); ++i) {
    const Body& body = bodies_[i];
    double* pos = xpos + 3 * (i + 1);
    double* q = xquat + 4 * (i + 1);
    if (body.root) {
      std::copy(root_pos, root_pos + 3, pos);
      const double n = std::sqrt(root_quat[0] * root_quat[0] + root_quat[1] * root_quat[1] +
                                 root_quat[2] * root_quat[2] + root_quat[3] * root_quat[3]);
      for (int k = 0; k < 4; ++k) q[k] = root_quat[k] / n;
      continue;
    }
    const double* pp = xpos + 3 * body.parent;
    const double* pq = xquat + 4 * body.parent;
    double offset[3];
    Rotate(pq, body.pos, offset);
    for (int c = 0; c < 3; ++c) pos[c] = pp[c] + offset[c];
    if (body.joint < 0) {
      Mul(pq, body.quat, q);
      continue;
    }
    double local[4];
    const double sine = sines[body.joint], cosine = cosines[body.joint];
    for (int k = 0; k < 4; ++k) local[k] = cosine * body.quat[k] + sine * body.turn[k];
    if (body.anchored) {  // turn about the anchor: it stays where the rest orientation puts it
      double rest[4], a0[3], a1[3];
      Mul(pq, body.quat, rest);
      Rotate(rest, body.anchor, a0);
      Mul(pq, local, q);
      Rotate(q, body.anchor, a1);
      for (int c = 0; c < 3; ++c) pos[c] += a0[c] - a1[c];
    } else {
      Mul(pq, local, q);
    }
  }
}

}  // namespace mimicpool
