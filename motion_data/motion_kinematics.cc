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

QuantizedSeries QuantizedSeries::Of(const std::vector<double>& x, int rows, int cols) {
  QuantizedSeries q;
  q.rows = rows;
  q.cols = cols;
  q.offset.assign(cols, 0.0f);
  q.step.assign(cols, 0.0f);
  q.values.resize(static_cast<size_t>(rows) * cols);
  for (int c = 0; c < cols; ++c) {
    double lo = 0, hi = 0;
    for (int r = 0; r < rows; ++r) {
      const double v = x[static_cast<size_t>(r) * cols + c];
      lo = r ? std::min(lo, v) : v;
      hi = r ? std::max(hi, v) : v;
    }
    q.offset[c] = static_cast<float>((lo + hi) / 2);
    // float32 offset and step: the code is rounded against them, so the stored value is the nearest one.
    q.step[c] = static_cast<float>(std::max((hi - lo) / 65534, 1e-12));
    for (int r = 0; r < rows; ++r) {
      const double v = (x[static_cast<size_t>(r) * cols + c] - q.offset[c]) / q.step[c];
      q.values[static_cast<size_t>(r) * cols + c] = static_cast<int16_t>(std::clamp(std::lround(v), -32767L, 32767L));
    }
  }
  return q;
}

size_t ClipKinematics::bytes() const {
  return sizeof(float) * (root_pos.size() + root_quat.size() + root_lin_vel_w.size() + root_ang_vel_w.size()) +
         joint_pos.bytes() + point_rel.bytes() + foot_lowest_z.bytes();
}

void ClipKinematics::JointVelocity(int f, double* out) const {
  const auto q = [this](int row, int col) { return joint_pos.at(row, col); };
  SmoothedVelocity(q, num_frames, num_joints, fps, velocity_smoothing, f, out);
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
  const int n = clip.num_frames(), nj = robot.num_joints();
  const int np = static_cast<int>(robot.key_points().size()), nf = static_cast<int>(robot.feet().size());
  ClipKinematics k;
  k.fps = clip.fps;
  k.num_frames = n;
  k.num_joints = nj;
  k.num_points = np;
  k.num_feet = nf;
  k.velocity_smoothing = options.velocity_smoothing;

  std::vector<double> point_rel, feet;
  point_rel.reserve(static_cast<size_t>(n) * np * 3);
  feet.reserve(static_cast<size_t>(n) * nf);
  const int rq = RootQposAdr(robot);
  for (int f = 0; f < n; ++f) {
    SetClipPose(robot, clip, f, d);
    mj_kinematics(m, d);
    for (const PointRef& p : robot.key_points()) {
      const mjtNum* x = Robot::PointPos(d, p);
      for (int c = 0; c < 3; ++c) point_rel.push_back(x[c] - d->qpos[rq + c]);
    }
    for (int foot = 0; foot < nf; ++foot) feet.push_back(robot.FootLowestZ(d, foot));
    Append(&k.root_pos, d->qpos + rq, 3);
    Append(&k.root_quat, d->qpos + rq + 3, 4);
  }
  k.joint_pos = QuantizedSeries::Of(clip.joint_pos, n, nj);
  k.point_rel = QuantizedSeries::Of(point_rel, n, 3 * np);
  k.foot_lowest_z = QuantizedSeries::Of(feet, n, nf);

  const int w = options.velocity_smoothing;
  std::vector<double> root_lin(3 * static_cast<size_t>(n));
  const auto root = [&clip](int row, int col) { return clip.root_pos[3 * row + col]; };
  for (int f = 0; f < n; ++f) SmoothedVelocity(root, n, 3, clip.fps, w, f, &root_lin[3 * f]);
  std::vector<double> root_ang(3 * static_cast<size_t>(n));
  for (int f = 0; f < n; ++f) {
    const int a = std::max(0, f - 1), b = std::min(n - 1, f + 1);
    quat::AngularVelocityWorld(&clip.root_quat[4 * a], &clip.root_quat[4 * b], (b - a) / clip.fps, &root_ang[3 * f]);
  }
  Smooth(&root_ang, n, 3, w);
  for (int f = 0; f < n; ++f) {
    Append(&k.root_lin_vel_w, &root_lin[3 * f], 3);
    Append(&k.root_ang_vel_w, &root_ang[3 * f], 3);
  }
  return k;
}

}  // namespace mimicpool
