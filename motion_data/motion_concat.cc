#include "motion_data/motion_concat.h"

#include <cmath>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "motion_data/motion_kinematics.h"

namespace mimicpool {
namespace {

double Yaw(const double* q) {
  double rpy[3];
  quat::ToRollPitchYaw(q, rpy);
  return rpy[2];
}

// Appends frame f of c to out, turned by `yaw` about z through c's first root position and moved by `shift`.
void AppendMoved(const MotionClip& c, int f, double yaw, const double* shift, MotionClip* out) {
  const double turn[4] = {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)};
  const double* p = &c.root_pos[3 * f];
  const double rel[3] = {p[0] - c.root_pos[0], p[1] - c.root_pos[1], p[2]};
  double moved[3], q[4];
  mju_rotVecQuat(moved, rel, turn);
  for (int k = 0; k < 2; ++k) moved[k] += shift[k];
  mju_mulQuat(q, turn, &c.root_quat[4 * f]);
  mju_normalize4(q);
  out->root_pos.insert(out->root_pos.end(), moved, moved + 3);
  out->root_quat.insert(out->root_quat.end(), q, q + 4);
  const int nj = c.num_joints();
  out->joint_pos.insert(out->joint_pos.end(), c.joint_pos.begin() + nj * f, c.joint_pos.begin() + nj * (f + 1));
}

}  // namespace

MotionClip ConcatenateClips(const std::vector<MotionClip>& clips, double blend_s, const std::string& name) {
  if (clips.empty()) throw Error("concatenate: no clips");
  if (!(blend_s >= 0) || !std::isfinite(blend_s)) throw Error("concatenate: expected a blend of >= 0 s");
  MotionClip out;
  out.name = name;
  out.fps = clips[0].fps;
  out.source = "concat:";
  out.split = clips[0].split;
  const int nj = clips[0].num_joints();
  const int blend_frames = static_cast<int>(std::lround(blend_s * out.fps));
  for (size_t i = 0; i < clips.size(); ++i) {
    if (clips[i].num_joints() != nj)
      throw Error("concatenate: clip '" + clips[i].name + "' has " + std::to_string(clips[i].num_joints()) +
                  " joints, '" + clips[0].name + "' " + std::to_string(nj));
    const MotionClip c = clips[i].fps == out.fps ? clips[i] : ResampleClip(clips[i], out.fps);
    out.source += (i ? "," : "") + c.name;
    double yaw = 0, shift[2] = {c.root_pos[0], c.root_pos[1]};
    if (i > 0) {
      // Start where the previous clip ended, facing where it faced.
      const int last = out.num_frames() - 1;
      yaw = Yaw(&out.root_quat[4 * last]) - Yaw(&c.root_quat[0]);
      shift[0] = out.root_pos[3 * last], shift[1] = out.root_pos[3 * last + 1];
      MotionClip first;  // c's first frame, moved
      AppendMoved(c, 0, yaw, shift, &first);
      const std::vector<double> a_pos(out.root_pos.end() - 3, out.root_pos.end());
      const std::vector<double> a_quat(out.root_quat.end() - 4, out.root_quat.end());
      const std::vector<double> a_q(out.joint_pos.end() - nj, out.joint_pos.end());
      for (int k = 1; k <= blend_frames; ++k) {
        const double x = static_cast<double>(k) / (blend_frames + 1);
        const double s = x * x * (3 - 2 * x);  // smoothstep: no velocity jump at either end
        double q[4];
        quat::Slerp(a_quat.data(), first.root_quat.data(), s, q);
        for (int d = 0; d < 3; ++d) out.root_pos.push_back((1 - s) * a_pos[d] + s * first.root_pos[d]);
        out.root_quat.insert(out.root_quat.end(), q, q + 4);
        for (int j = 0; j < nj; ++j) out.joint_pos.push_back((1 - s) * a_q[j] + s * first.joint_pos[j]);
      }
    }
    for (int f = 0; f < c.num_frames(); ++f) AppendMoved(c, f, yaw, shift, &out);
  }
  return out;
}

}  // namespace mimicpool
