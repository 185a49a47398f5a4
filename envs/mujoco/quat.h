// Quaternion helpers on top of MuJoCo's mju_* functions. Every quaternion here is w-first (w, x, y, z),
// as in MuJoCo's qpos; conversion from w-last file formats happens at the file boundary.
#pragma once

#include <algorithm>
#include <cmath>

#include <mujoco/mujoco.h>

namespace mimicpool::quat {

// Spherical interpolation from a (s = 0) to b (s = 1), along the short way (q and -q are one rotation).
inline void Slerp(const double* a, const double* b, double s, double* out) {
  double dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  double bb[4] = {b[0], b[1], b[2], b[3]};
  if (dot < 0) {
    dot = -dot;
    for (double& v : bb) v = -v;
  }
  double wa, wb;
  if (dot > 0.9995) {  // nearly parallel: lerp + normalise is exact enough and avoids 0/0
    wa = 1 - s;
    wb = s;
  } else {
    const double theta = std::acos(dot);
    const double sin_theta = std::sin(theta);
    wa = std::sin((1 - s) * theta) / sin_theta;
    wb = std::sin(s * theta) / sin_theta;
  }
  for (int k = 0; k < 4; ++k) out[k] = wa * a[k] + wb * bb[k];
  mju_normalize4(out);
}

// Rotation angle (rad, in [0, pi]) of the relative rotation between a and b.
inline double AngleBetween(const double* a, const double* b) {
  const double dot = std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]);
  return 2 * std::acos(std::min(1.0, dot));
}

// World-frame angular velocity (rad/s) that turns q0 into q1 in `dt` seconds.
inline void AngularVelocityWorld(const double* q0, const double* q1, double dt, double* omega) {
  double q0inv[4], rel[4];
  mju_negQuat(q0inv, q0);
  mju_mulQuat(rel, q1, q0inv);  // q1 = rel * q0: rel is the rotation in the world frame
  mju_quat2Vel(omega, rel, dt);
}

// Roll, pitch, yaw (rad; ZYX intrinsic: yaw about z, then pitch about y, then roll about x).
inline void ToRollPitchYaw(const double* q, double* rpy) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  rpy[0] = std::atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  rpy[1] = std::asin(std::clamp(2 * (w * y - z * x), -1.0, 1.0));
  rpy[2] = std::atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

// The inverse of ToRollPitchYaw: q = yaw about z * pitch about y * roll about x.
inline void FromRollPitchYaw(const double* rpy, double* q) {
  const double cr = std::cos(rpy[0] / 2), sr = std::sin(rpy[0] / 2), cp = std::cos(rpy[1] / 2),
               sp = std::sin(rpy[1] / 2), cy = std::cos(rpy[2] / 2), sy = std::sin(rpy[2] / 2);
  q[0] = cr * cp * cy + sr * sp * sy;
  q[1] = sr * cp * cy - cr * sp * sy;
  q[2] = cr * sp * cy + sr * cp * sy;
  q[3] = cr * cp * sy - sr * sp * cy;
}

// Heading (yaw-only) quaternion of q.
inline void Heading(const double* q, double* heading) {
  double rpy[3];
  ToRollPitchYaw(q, rpy);
  heading[0] = std::cos(rpy[2] / 2);
  heading[1] = heading[2] = 0;
  heading[3] = std::sin(rpy[2] / 2);
}

// v expressed in the frame of q (inverse rotation).
inline void RotateInverse(const double* q, const double* v, double* out) {
  double qinv[4];
  mju_negQuat(qinv, q);
  mju_rotVecQuat(out, v, qinv);
}

// Gravity direction (0, 0, -1) in the frame of q ("projected gravity").
inline void ProjectedGravity(const double* q, double* out) {
  const double g[3] = {0, 0, -1};
  RotateInverse(q, g, out);
}

// Makes q unit length; returns its norm before.
inline double Normalize(double* q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (n > 0)
    for (int k = 0; k < 4; ++k) q[k] /= n;
  return n;
}

}  // namespace mimicpool::quat
