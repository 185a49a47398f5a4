// The robot side of a Retarget call: IK frame by frame (6), the root height (7), the clip and its report (8),
// and the per-frame trace and errors.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "motion_data/retarget/retarget_call.h"

namespace mimicpool {

using retarget_detail::BuildFrame;
using retarget_detail::YawQuat;

// 6. IK, frame by frame, warm-started.
void Retargeter::Call::SolveIk() {
  nq = m->nq;
  root_qadr = m->jnt_qposadr[m->body_jntadr[robot.root_body()]];
  BodyIk ik(robot);
  for (const auto& [joint, range] : map.ranges) ik.Restrict(rt.joint_index_.at(joint), range[0], range[1]);
  data = MakeData(m);
  d = data.get();
  Q.assign(static_cast<size_t>(n) * nq, 0.0);
  points.resize(map.targets.size());
  previous.assign(nq, 0.0);
  // Warm-up: forward over the first second and back, so that frame 0 starts from the branch the motion
  // settles in rather than wherever the default pose's descent stopped.
  const int warm = std::min(n - 1, static_cast<int>(options.fps));
  SolveFrame(ik, 0, true);
  for (int f = 1; f <= warm; ++f) SolveFrame(ik, f, false);
  for (int f = warm - 1; f >= 0; --f) SolveFrame(ik, f, false);
  iterations = 0;
  for (int f = 0; f < n; ++f) {
    SolveFrame(ik, f, false);
    std::copy(d->qpos, d->qpos + nq, Q.begin() + static_cast<size_t>(f) * nq);
  }
}

// Solves frame f from the pose in d (from the default pose when `cold`).
void Retargeter::Call::SolveFrame(BodyIk& ik, int f, bool cold) {
  SetTargets(f);
  SetFootTargets(f);
  IkOptions opt;
  opt.posture_weight = map.posture_weight;
  opt.iterations = map.iterations;
  opt.damping = map.damping;
  opt.tolerance = map.tolerance;
  // The pose d holds is the neighbouring frame's solution (the warm start): the rate task's anchor. (Pulling
  // toward the last two frames' extrapolation instead, which spares steady fast motion, oscillated: at 0.2,
  // 10 clips of 420 warned against 3; at 0.5 the mean error rose from 22 to 28 mm.)
  std::copy(d->qpos, d->qpos + nq, previous.begin());
  opt.rate_weight = map.rate_weight;
  opt.rate_qpos = cold ? nullptr : previous.data();
  if (cold) {
    StartFromDefaultPose();
    opt.iterations *= 50;  // from the default pose: to convergence (tolerance), not just a few steps
  }
  // Optional first stage (GMR): orientations with the positions at a tenth of their weight; then everything.
  if (map.orientation_iterations > 0) {
    std::vector<IkPoint> light = points;
    for (IkPoint& p : light) p.weight *= 0.1;
    IkOptions stage1 = opt;
    stage1.iterations = cold ? 50 * map.orientation_iterations : map.orientation_iterations;
    iterations += ik.Solve(d, light, frames, stage1);
  }
  iterations += ik.Solve(d, points, frames, opt);
  LiftSwingFeet(ik, f, opt);
}

// The human's joints and frames of frame f as the IK's position and orientation targets.
void Retargeter::Call::SetTargets(int f) {
  for (size_t i = 0; i < map.targets.size(); ++i) {
    points[i].body = rt.target_points_[i].body;
    points[i].site = rt.target_points_[i].site;
    std::copy(at(f, target_joint[i]), at(f, target_joint[i]) + 3, points[i].target);
    points[i].weight = map.targets[i].weight;
  }
  frames.clear();
  for (size_t i = 0; i < map.frames.size(); ++i) {
    double pitch = 0;
    for (size_t k = 0; k < nfeet; ++k)
      if (rt.foot_frame_[k] == static_cast<int>(i)) pitch = plan.stance_pitch[k];
    double mat[9];
    IkOrientation o;
    o.body = rt.frame_bodies_[i];
    // Degenerate directions: no orientation target this frame.
    o.weight =
        BuildFrame(map.frames[i], frame_joint[i], P.data() + f * stride, pitch, mat) ? map.frames[i].weight : 0.0;
    mju_mat2Quat(o.target, mat);
    frames.push_back(o);
  }
}

// Feet: held flat at the human foot's heading while they swing (weakly), pinned in stance.
void Retargeter::Call::SetFootTargets(int f) {
  for (size_t k = 0; k < nfeet; ++k) {
    const double w = plan.alpha[k][f];
    double free_q[4], pinned_q[4], q[4];
    // A swinging foot's own heading is unreliable (a steeply pointed foot's toe can be behind its
    // ankle): it turns with the root frame, at the foot's toe-out measured in stance.
    YawQuat(RootYaw(f) + toe_out[k], free_q);
    // In stance the foot may pivot about its pinned ankle (a turn on the spot): the heading follows
    // the human foot, the position does not.
    YawQuat(plan.yaw[k][f], pinned_q);
    quat::Slerp(free_q, pinned_q, w, q);
    IkOrientation o;
    o.body = robot.feet()[k];
    std::copy(q, q + 4, o.target);
    o.weight = (1 - w) * map.swing_foot_weight + w * map.foot_weight;
    // The map's own foot frame yields to the pin.
    if (rt.foot_frame_[k] >= 0) frames[rt.foot_frame_[k]].weight *= 1 - w;
    frames.push_back(o);
    if (w <= 0) continue;
    IkPoint& p = points[rt.foot_target_[k]];
    const double pinned[3] = {plan.pin[k][2 * f], plan.pin[k][2 * f + 1], rt.ankle_flat_z_[k]};
    for (int c = 0; c < 3; ++c) p.target[c] = (1 - w) * p.target[c] + w * pinned[c];
    p.weight = (1 - w) * p.weight + w * map.foot_weight;
  }
}

// From the default pose at the root's target, facing the pelvis frame's heading.
void Retargeter::Call::StartFromDefaultPose() {
  mj_resetData(m, d);
  for (int j = 0; j < robot.num_joints(); ++j) d->qpos[robot.qpos_adr()[j]] = robot.config().default_pose[j];
  for (size_t i = 0; i < map.targets.size(); ++i)
    if (rt.target_points_[i].body == robot.root_body() && rt.target_points_[i].site < 0)
      std::copy(points[i].target, points[i].target + 3, d->qpos + root_qadr);
  for (const IkOrientation& o : frames)
    if (o.body == robot.root_body()) quat::Heading(o.target, d->qpos + root_qadr + 3);
}

// Swing clearance: a foot that is not pinned keeps its lowest point at least the clearance above the
// floor, so it neither penetrates nor drags along it; it touches down when its stance begins.
void Retargeter::Call::LiftSwingFeet(BodyIk& ik, int f, const IkOptions& opt) {
  for (int pass = 0; pass < 3 && options.contacts; ++pass) {
    bool raised = false;
    for (size_t k = 0; k < nfeet; ++k) {
      const double need = map.swing_clearance_m;
      const double low = robot.FootLowestZ(d, static_cast<int>(k));
      if (plan.alpha[k][f] >= 1 || low >= need - 1e-4) continue;
      IkPoint& p = points[rt.foot_target_[k]];
      p.target[2] += need - low;
      p.weight = std::max(p.weight, map.foot_weight);  // the lift outranks the human's ankle path
      raised = true;
    }
    if (!raised) break;
    iterations += ik.Solve(d, points, frames, opt);
  }
}

// 7. Root height: the stance foot on the floor, no foot below it; the correction smoothed without lag.
void Retargeter::Call::FixRootHeight() {
  std::vector<double> fix(n, 0.0), lowest(n, 0.0);
  for (int f = 0; f < n; ++f) {
    std::copy(Q.begin() + static_cast<size_t>(f) * nq, Q.begin() + static_cast<size_t>(f + 1) * nq, d->qpos);
    mj_kinematics(m, d);
    lowest[f] = robot.LowestFootZ(d);
    double stance_low = 1e9;
    for (size_t k = 0; k < nfeet; ++k)
      if (stance[k][f]) stance_low = std::min(stance_low, robot.FootLowestZ(d, static_cast<int>(k)));
    fix[f] = stance_low < 1e8 ? -stance_low : std::max(0.0, -lowest[f]);
  }
  if (options.contacts) {
    SmoothGaussian(&fix, n, 1, 2 * map.smoothing_sigma_frames);
  } else {
    std::fill(fix.begin(), fix.end(), 0.0);
  }
  for (int f = 0; f < n; ++f) {
    if (options.contacts) fix[f] = std::max(fix[f], -lowest[f]);
    Q[static_cast<size_t>(f) * nq + root_qadr + 2] += fix[f];
    if (std::abs(fix[f]) > 1e-3) ++r.height_fixes;
    r.max_height_fix_m = std::max(r.max_height_fix_m, std::abs(fix[f]));
  }
}

// 8. The clip and its report.
MotionClip Retargeter::Call::Clip() {
  MotionClip clip;
  clip.name = std::filesystem::path(bvh.source).stem().string();
  clip.fps = options.fps;
  clip.source = bvh.source;
  clip.tags = {"bvh", map.name};
  const int nj = robot.num_joints();
  if (options.trace) TraceColumns();
  double err_sum = 0;
  long err_count = 0;
  for (int f = 0; f < n; ++f) {
    const double* q = Q.data() + static_cast<size_t>(f) * nq;
    clip.root_pos.insert(clip.root_pos.end(), q + root_qadr, q + root_qadr + 3);
    double quat[4] = {q[root_qadr + 3], q[root_qadr + 4], q[root_qadr + 5], q[root_qadr + 6]};
    mju_normalize4(quat);
    clip.root_quat.insert(clip.root_quat.end(), quat, quat + 4);
    for (int j = 0; j < nj; ++j) clip.joint_pos.push_back(q[robot.qpos_adr()[j]]);
    std::copy(q, q + nq, d->qpos);
    mj_kinematics(m, d);
    if (options.trace) TraceFrame(f, q, nj);
    AddErrors(f, &err_sum, &err_count);
  }
  r.source_frames = S;
  r.dropped_first_frame = first > 0;
  r.source_fps = src_fps;
  r.frames = n;
  r.unit_m = unit;
  r.height_m = height;
  r.scale = scale;
  r.mean_error_m = err_count ? err_sum / err_count : 0;
  r.mean_iterations = static_cast<double>(iterations) / n;
  for (const auto& s : stance) r.stance_frames += static_cast<int>(std::count(s.begin(), s.end(), 1));
  std::ostringstream prov;
  prov << "skeleton=" << map.path << ";unit_m=" << unit << ";height_m=" << height << ";scale=" << scale
       << ";source_fps=" << src_fps;
  clip.retarget = prov.str();
  return clip;
}

void Retargeter::Call::TraceColumns() {
  r.trace_columns = {"t_s"};
  for (size_t k = 0; k < nfeet; ++k) {
    const std::string f = "foot" + std::to_string(k);
    for (const char* c : {"_human_z", "_human_speed", "_stance", "_robot_lowest_z", "_robot_x", "_robot_y"})
      r.trace_columns.push_back(f + c);
  }
  for (const PositionTarget& t : map.targets)
    for (const char* c : {"_human_x", "_human_y", "_human_z", "_robot_x", "_robot_y", "_robot_z"})
      r.trace_columns.push_back(t.name + c);
  for (const std::string& j : robot.config().joint_names) r.trace_columns.push_back(j);
}

// One trace row: frame f's feet (human and robot), targets (human and robot) and joint angles, with d at q.
void Retargeter::Call::TraceFrame(int f, const double* q, int nj) {
  r.trace.push_back(f / options.fps);
  for (size_t k = 0; k < nfeet; ++k) {
    const double* an = at(f, foot_joint[k][0]);
    const double* to = at(f, foot_joint[k][1]);
    const int a = std::max(0, f - 1), b = std::min(n - 1, f + 1);
    const double* a0 = at(a, foot_joint[k][0]);
    const double* a1 = at(b, foot_joint[k][0]);
    const int body = robot.feet()[k];
    r.trace.insert(r.trace.end(),
                   {std::min(an[2], to[2]), std::hypot(a1[0] - a0[0], a1[1] - a0[1]) * options.fps / (b - a),
                    static_cast<double>(stance[k][f]), robot.FootLowestZ(d, static_cast<int>(k)),
                    d->xpos[3 * body], d->xpos[3 * body + 1]});
  }
  for (size_t i = 0; i < map.targets.size(); ++i) {
    const RobotPoint& p = rt.target_points_[i];
    const double* x = p.site >= 0 ? d->site_xpos + 3 * p.site : d->xpos + 3 * p.body;
    const double* h = at(f, target_joint[i]);
    r.trace.insert(r.trace.end(), {h[0], h[1], h[2], x[0], x[1], x[2]});
  }
  for (int j = 0; j < nj; ++j) r.trace.push_back(q[robot.qpos_adr()[j]]);
}

// Adds frame f's key-point errors (robot point to scaled human joint, d at the frame's pose); keeps the worst.
void Retargeter::Call::AddErrors(int f, double* err_sum, long* err_count) {
  for (size_t i = 0; i < map.targets.size(); ++i) {
    if (!map.targets[i].key_point) continue;
    const RobotPoint& p = rt.target_points_[i];
    const double e = Dist(p.site >= 0 ? d->site_xpos + 3 * p.site : d->xpos + 3 * p.body, at(f, target_joint[i]));
    *err_sum += e;
    ++*err_count;
    if (e > r.max_error_m) {
      r.max_error_m = e;
      r.worst_point = map.targets[i].name;
    }
  }
}

}  // namespace mimicpool
