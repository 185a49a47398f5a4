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

void QuantizedSeries::Write(const std::vector<double>& x, int rows, int cols, ByteWriter* out) {
  std::vector<float> offset(cols), step(cols);
  std::vector<int16_t> values(static_cast<size_t>(rows) * cols);
  for (int c = 0; c < cols; ++c) {
    double lo = 0, hi = 0;
    for (int r = 0; r < rows; ++r) {
      const double v = x[static_cast<size_t>(r) * cols + c];
      lo = r ? std::min(lo, v) : v;
      hi = r ? std::max(hi, v) : v;
    }
    offset[c] = static_cast<float>((lo + hi) / 2);
    // float32 offset and step: the code is rounded against them, so the stored value is the nearest one.
    step[c] = static_cast<float>(std::max((hi - lo) / 65534, 1e-12));
    for (int r = 0; r < rows; ++r) {
      const double v = (x[static_cast<size_t>(r) * cols + c] - offset[c]) / step[c];
      values[static_cast<size_t>(r) * cols + c] = static_cast<int16_t>(std::clamp(std::lround(v), -32767L, 32767L));
    }
  }
  out->Put<int32_t>(rows);
  out->Put<int32_t>(cols);
  out->Array(offset);
  out->Array(step);
  out->Array(values);
}

QuantizedSeries QuantizedSeries::Read(ByteReader* in, const char* field) {
  QuantizedSeries q;
  q.rows = in->Get<int32_t>(field);
  q.cols = in->Get<int32_t>(field);
  q.offset = in->Array<float>(field);
  q.step = in->Array<float>(field);
  q.values = in->Array<int16_t>(field);
  if (q.rows < 0 || q.cols < 0 || q.offset.size() != static_cast<size_t>(q.cols) || q.step.size() != q.offset.size() ||
      q.values.size() != static_cast<size_t>(q.rows) * q.cols)
    throw Error(std::string("clip record: ") + field + ": sizes do not match its rows and columns");
  return q;
}

size_t ClipKinematics::bytes() const {
  return sizeof(float) * (root_pos.size() + root_quat.size() + root_lin_vel_w.size() + root_ang_vel_w.size()) +
         joint_pos.bytes() + point_rel.bytes() + foot_lowest_z.bytes();
}

ClipKinematics ClipKinematics::Read(ByteReader* in, std::shared_ptr<const void> storage) {
  ClipKinematics k;
  k.fps = in->Get<double>("fps");
  k.num_frames = in->Get<int32_t>("num_frames");
  k.num_joints = in->Get<int32_t>("num_joints");
  k.num_points = in->Get<int32_t>("num_points");
  k.num_feet = in->Get<int32_t>("num_feet");
  k.velocity_smoothing = in->Get<int32_t>("velocity_smoothing");
  k.root_pos = in->Array<float>("root_pos");
  k.root_quat = in->Array<float>("root_quat");
  k.root_lin_vel_w = in->Array<float>("root_lin_vel_w");
  k.root_ang_vel_w = in->Array<float>("root_ang_vel_w");
  k.joint_pos = QuantizedSeries::Read(in, "joint_pos");
  k.point_rel = QuantizedSeries::Read(in, "point_rel");
  k.foot_lowest_z = QuantizedSeries::Read(in, "foot_lowest_z");
  const size_t n = k.num_frames > 0 ? static_cast<size_t>(k.num_frames) : 0;
  if (k.num_frames < 1 || !(k.fps > 0) || k.root_pos.size() != 3 * n || k.root_quat.size() != 4 * n ||
      k.root_lin_vel_w.size() != 3 * n || k.root_ang_vel_w.size() != 3 * n ||
      k.joint_pos.rows != k.num_frames || k.joint_pos.cols != k.num_joints || k.point_rel.rows != k.num_frames ||
      k.point_rel.cols != 3 * k.num_points || k.foot_lowest_z.rows != k.num_frames ||
      k.foot_lowest_z.cols != k.num_feet)
    throw Error("clip record: the arrays' sizes do not match its frame, joint, point and foot counts");
  k.storage = std::move(storage);
  return k;
}

void ClipKinematics::JointVelocity(int f, double* out) const {
  const int h = velocity_smoothing > 1 ? velocity_smoothing / 2 : 0;
  if (f - h - 1 < 0 || f + h + 1 > num_frames - 1) {  // near an end: one-sided differences, shrunk window
    const auto q = [this](int row, int col) { return joint_pos.at(row, col); };
    SmoothedVelocity(q, num_frames, num_joints, fps, velocity_smoothing, f, out);
    return;
  }
  // Inside the clip the window's central differences telescope: their sum over frames f-h .. f+h is
  // x[f+h+1] + x[f+h] - x[f-h] - x[f-h-1], a sum of four int16 rows (the offset cancels); one env step asks
  // this for some 16 frames, so it is what the query's cost is made of.
  const int nj = num_joints;
  const int16_t* v = joint_pos.values.data();
  const int16_t *a = v + static_cast<size_t>(f + h + 1) * nj, *b = v + static_cast<size_t>(f + h) * nj;
  const int16_t *c = v + static_cast<size_t>(f - h) * nj, *d = v + static_cast<size_t>(f - h - 1) * nj;
  const double scale = fps / (2.0 * (2 * h + 1));
  for (int j = 0; j < nj; ++j) out[j] = joint_pos.step[j] * scale * (int{a[j]} + b[j] - c[j] - d[j]);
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

void WriteClipRecord(const Robot& robot, const MotionClip& raw, const KinematicsOptions& options, ByteWriter* out) {
  ValidateClipShape(raw, robot.num_joints(), "derive kinematics");
  const MotionClip clip = ResampleClip(raw, options.fps);
  const mjModel* m = robot.model();
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  const int n = clip.num_frames(), nj = robot.num_joints();
  const int np = static_cast<int>(robot.key_points().size()), nf = static_cast<int>(robot.feet().size());
  std::vector<float> root_pos, root_quat, root_lin_vel_w, root_ang_vel_w;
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
    Append(&root_pos, d->qpos + rq, 3);
    Append(&root_quat, d->qpos + rq + 3, 4);
  }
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
    Append(&root_lin_vel_w, &root_lin[3 * f], 3);
    Append(&root_ang_vel_w, &root_ang[3 * f], 3);
  }
  // The order ClipKinematics::Read reads.
  out->Put<double>(clip.fps);
  for (int v : {n, nj, np, nf, w}) out->Put<int32_t>(v);
  for (const auto* a : {&root_pos, &root_quat, &root_lin_vel_w, &root_ang_vel_w}) out->Array(*a);
  QuantizedSeries::Write(clip.joint_pos, n, nj, out);
  QuantizedSeries::Write(point_rel, n, 3 * np, out);
  QuantizedSeries::Write(feet, n, nf, out);
}

ClipKinematics DeriveKinematics(const Robot& robot, const MotionClip& clip, const KinematicsOptions& options) {
  auto record = std::make_shared<ByteWriter>();
  WriteClipRecord(robot, clip, options, record.get());
  record->bytes().shrink_to_fit();
  ByteReader in(record->bytes().data(), record->bytes().size(), "derived clip '" + clip.name + "'");
  return ClipKinematics::Read(&in, record);
}

}  // namespace mimicpool
