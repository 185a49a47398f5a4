#include "motion_data/motion_kinematics.h"

#include <algorithm>
#include <cmath>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"

namespace mimicpool {
namespace {

int RootQposAdr(const Robot& robot) {
  const mjModel* m = robot.model();
  return m->jnt_qposadr[m->body_jntadr[robot.root_body()]];
}

// Finite-difference velocity of a per-frame vector series x (N, dim) at rate fps.
void Differentiate(const std::vector<double>& x, int n, int dim, double fps, std::vector<double>* v) {
  v->assign(static_cast<size_t>(n) * dim, 0.0);
  for (int f = 0; f < n; ++f) {
    const int a = std::max(0, f - 1), b = std::min(n - 1, f + 1);
    const double dt = (b - a) / fps;
    for (int k = 0; k < dim; ++k) (*v)[f * dim + k] = (x[b * dim + k] - x[a * dim + k]) / dt;
  }
}

// Centred moving average over `window` frames (odd), shrunk at the ends.
void Smooth(std::vector<double>* v, int n, int dim, int window) {
  if (window <= 1) return;
  const int h = window / 2;
  std::vector<double> out(v->size());
  for (int f = 0; f < n; ++f) {
    const int a = std::max(0, f - h), b = std::min(n - 1, f + h);
    for (int k = 0; k < dim; ++k) {
      double s = 0;
      for (int g = a; g <= b; ++g) s += (*v)[g * dim + k];
      out[f * dim + k] = s / (b - a + 1);
    }
  }
  *v = std::move(out);
}

void Append(std::vector<float>* out, const double* v, int n) {
  for (int i = 0; i < n; ++i) out->push_back(static_cast<float>(v[i]));
}

}  // namespace

size_t ClipKinematics::bytes() const {
  return sizeof(float) *
         (root_pos.size() + root_quat.size() + root_lin_vel_w.size() + root_ang_vel_w.size() + root_lin_vel_b.size() +
          root_ang_vel_b.size() + joint_pos.size() + joint_vel.size() + body_pos_w.size() + body_quat_w.size() +
          body_lin_vel_w.size() + point_pos_w.size() + foot_lowest_z.size());
}

MotionClip ResampleClip(const MotionClip& clip, double fps) {
  const int n = clip.num_frames(), j = clip.num_joints();
  const double duration = clip.duration();
  // Uniform frames k / fps up to the first one at or past the clip's end; times past the end hold the
  // last source frame, so no motion is dropped and the frame spacing stays uniform.
  const int m = static_cast<int>(std::ceil(duration * fps - 1e-9)) + 1;
  std::vector<double> times;
  for (int k = 0; k < m; ++k) times.push_back(k / fps);
  MotionClip out = clip;
  out.fps = fps;
  out.root_pos.clear();
  out.root_quat.clear();
  out.joint_pos.clear();
  for (double t : times) {
    const double x = std::clamp(t * clip.fps, 0.0, n - 1.0);
    const int i0 = std::min(static_cast<int>(std::floor(x)), n - 1);
    const int i1 = std::min(i0 + 1, n - 1);
    const double s = x - i0;
    for (int k = 0; k < 3; ++k)
      out.root_pos.push_back((1 - s) * clip.root_pos[3 * i0 + k] + s * clip.root_pos[3 * i1 + k]);
    double q[4];
    quat::Slerp(&clip.root_quat[4 * i0], &clip.root_quat[4 * i1], s, q);
    out.root_quat.insert(out.root_quat.end(), q, q + 4);
    for (int k = 0; k < j; ++k)
      out.joint_pos.push_back((1 - s) * clip.joint_pos[j * i0 + k] + s * clip.joint_pos[j * i1 + k]);
  }
  return out;
}

void SetClipPose(const Robot& robot, const MotionClip& clip, int f, mjData* d) {
  const int rq = RootQposAdr(robot);
  for (int k = 0; k < 3; ++k) d->qpos[rq + k] = clip.root_pos[3 * f + k];
  double q[4] = {clip.root_quat[4 * f], clip.root_quat[4 * f + 1], clip.root_quat[4 * f + 2], clip.root_quat[4 * f + 3]};
  quat::Normalize(q);
  for (int k = 0; k < 4; ++k) d->qpos[rq + 3 + k] = q[k];
  const int nj = robot.num_joints();
  for (int i = 0; i < nj; ++i) d->qpos[robot.qpos_adr()[i]] = clip.joint_pos[nj * f + i];
}

std::vector<double> BodyPositions(const Robot& robot, const MotionClip& clip) {
  const mjModel* m = robot.model();
  DataPtr d = MakeData(m);
  const int nb = m->nbody - 1;
  std::vector<double> out;
  out.reserve(static_cast<size_t>(clip.num_frames()) * nb * 3);
  for (int f = 0; f < clip.num_frames(); ++f) {
    SetClipPose(robot, clip, f, d.get());
    mj_kinematics(m, d.get());
    out.insert(out.end(), d->xpos + 3, d->xpos + 3 * (nb + 1));
  }
  return out;
}

ClipKinematics DeriveKinematics(const Robot& robot, const MotionClip& raw, const KinematicsOptions& options) {
  ValidateClipShape(raw, robot.num_joints(), "derive kinematics");
  const MotionClip clip = ResampleClip(raw, options.fps);
  const mjModel* m = robot.model();
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  const int n = clip.num_frames(), nj = robot.num_joints(), nb = m->nbody - 1;
  const int np = static_cast<int>(robot.key_points().size());
  ClipKinematics k;
  k.fps = clip.fps;
  k.num_frames = n;
  k.num_joints = nj;
  k.num_bodies = nb;
  k.num_points = np;

  std::vector<double> body_pos, point_pos;
  body_pos.reserve(static_cast<size_t>(n) * nb * 3);
  for (int f = 0; f < n; ++f) {
    SetClipPose(robot, clip, f, d);
    mj_kinematics(m, d);
    body_pos.insert(body_pos.end(), d->xpos + 3, d->xpos + 3 * (nb + 1));
    Append(&k.body_pos_w, d->xpos + 3, 3 * nb);
    Append(&k.body_quat_w, d->xquat + 4, 4 * nb);
    for (const PointRef& p : robot.key_points()) {
      const mjtNum* x = Robot::PointPos(d, p);
      point_pos.insert(point_pos.end(), x, x + 3);
    }
    for (size_t foot = 0; foot < robot.feet().size(); ++foot)
      k.foot_lowest_z.push_back(static_cast<float>(robot.FootLowestZ(d, static_cast<int>(foot))));
    const int rq = RootQposAdr(robot);
    Append(&k.root_pos, d->qpos + rq, 3);
    Append(&k.root_quat, d->qpos + rq + 3, 4);
  }
  for (double v : point_pos) k.point_pos_w.push_back(static_cast<float>(v));
  for (double v : clip.joint_pos) k.joint_pos.push_back(static_cast<float>(v));

  const int w = options.velocity_smoothing;
  std::vector<double> v;
  Differentiate(clip.joint_pos, n, nj, clip.fps, &v);
  Smooth(&v, n, nj, w);
  for (double x : v) k.joint_vel.push_back(static_cast<float>(x));
  Differentiate(body_pos, n, 3 * nb, clip.fps, &v);
  Smooth(&v, n, 3 * nb, w);
  for (double x : v) k.body_lin_vel_w.push_back(static_cast<float>(x));
  std::vector<double> root_lin;
  Differentiate(clip.root_pos, n, 3, clip.fps, &root_lin);
  Smooth(&root_lin, n, 3, w);
  std::vector<double> root_ang(3 * static_cast<size_t>(n));
  for (int f = 0; f < n; ++f) {
    const int a = std::max(0, f - 1), b = std::min(n - 1, f + 1);
    quat::AngularVelocityWorld(&clip.root_quat[4 * a], &clip.root_quat[4 * b], (b - a) / clip.fps, &root_ang[3 * f]);
  }
  Smooth(&root_ang, n, 3, w);
  for (int f = 0; f < n; ++f) {
    const double* q = &clip.root_quat[4 * f];
    double lb[3], ab[3];
    quat::RotateInverse(q, &root_lin[3 * f], lb);
    quat::RotateInverse(q, &root_ang[3 * f], ab);
    Append(&k.root_lin_vel_w, &root_lin[3 * f], 3);
    Append(&k.root_ang_vel_w, &root_ang[3 * f], 3);
    Append(&k.root_lin_vel_b, lb, 3);
    Append(&k.root_ang_vel_b, ab, 3);
  }
  return k;
}

}  // namespace mimicpool
