#include "motion_data/retarget/retargeter.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "motion_data/retarget/retarget_call.h"

namespace mimicpool {
namespace {

// Anthropometry (Winter, Biomechanics and Motor Control of Human Movement): hip joint at 0.530 H and
// ankle at 0.039 H, so the hip-knee-ankle chain is 0.491 of the body height.
constexpr double kLegPerHeight = 0.491;

}  // namespace

namespace retarget_detail {

void YawQuat(double yaw, double* q) {
  q[0] = std::cos(yaw / 2);
  q[1] = q[2] = 0;
  q[3] = std::sin(yaw / 2);
}

// Rotation (row-major) of a frame target from the joint positions of one frame (J, 3); false where a
// direction is degenerate. `pitch` (rad) is taken off the elevation of the x axis (a foot's stance pitch).
bool BuildFrame(const FrameTarget& spec, const std::array<std::array<int, 2>, 3>& joints, const double* pos,
                double pitch, double* mat) {
  double e[3][3];
  for (int a = 0; a < 3; ++a) {
    const auto& ax = spec.axes[a];
    if (ax[0].empty()) continue;
    if (ax[0] == "world") {
      e[a][0] = 0, e[a][1] = 0, e[a][2] = 1;
      continue;
    }
    for (int c = 0; c < 3; ++c) e[a][c] = pos[3 * joints[a][1] + c] - pos[3 * joints[a][0] + c];
  }
  if (pitch != 0 && !spec.axes[0][0].empty()) {
    const double horiz = std::hypot(e[0][0], e[0][1]);
    const double len = std::sqrt(horiz * horiz + e[0][2] * e[0][2]);
    const double el = std::atan2(e[0][2], horiz) - pitch;
    if (horiz > 1e-9) {
      e[0][0] *= len * std::cos(el) / horiz, e[0][1] *= len * std::cos(el) / horiz;
      e[0][2] = len * std::sin(el);
    }
  }
  const int p = spec.primary;
  int s = -1, missing = -1;
  for (int a = 0; a < 3; ++a) {
    if (spec.axes[a][0].empty())
      missing = a;
    else if (a != p)
      s = a;
  }
  const double np = mju_normalize3(e[p]);
  const double proj = mju_dot3(e[s], e[p]);
  for (int c = 0; c < 3; ++c) e[s][c] -= proj * e[p][c];
  const double ns = mju_normalize3(e[s]);
  mju_cross(e[missing], e[(missing + 1) % 3], e[(missing + 2) % 3]);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) mat[3 * r + c] = e[c][r];
  return np > 1e-9 && ns > 1e-9;
}

}  // namespace retarget_detail

using retarget_detail::BuildFrame;
using retarget_detail::YawQuat;

namespace {

// Mean hip-knee-ankle length of the legs ([hip, knee, ankle] joints) in one frame of joint positions (J, 3).
double LegLength(const double* frame, const std::vector<std::array<int, 3>>& legs) {
  double sum = 0;
  for (const auto& l : legs)
    sum += Dist(frame + 3 * l[0], frame + 3 * l[1]) + Dist(frame + 3 * l[1], frame + 3 * l[2]);
  return sum / legs.size();
}

// Metres per file unit: the map's, else detected from the legs' length in file units.
double LengthUnit(double leg_units, const BvhClip& bvh, const SkeletonMap& map) {
  double unit = map.unit_m;
  if (unit <= 0) {
    // The unit that makes the performer closest to 1.7 m tall.
    double best = 1e9;
    for (double u : {1.0, 0.01, 0.001, 0.0254}) {
      const double miss = std::abs(std::log(leg_units * u / kLegPerHeight / 1.7));
      if (miss < best) best = miss, unit = u;
    }
    const double h = leg_units * unit / kLegPerHeight;
    if (h < 0.8 || h > 2.5)
      throw Error(bvh.source + ": cannot detect the length unit (the legs are " + std::to_string(leg_units) +
                  " file units long); set skeleton.unit_m in " + map.path);
  }
  return unit;
}

// Largest root-relative joint displacement from the frame at `a` (J, 3) to the next one (m).
double RootRelativeJump(const double* a, int J, int root) {
  double worst = 0;
  const double* b = a + static_cast<size_t>(J) * 3;
  for (int j = 0; j < J; ++j) {
    double d2 = 0;
    for (int c = 0; c < 3; ++c) {
      const double d = (b[3 * j + c] - b[3 * root + c]) - (a[3 * j + c] - a[3 * root + c]);
      d2 += d * d;
    }
    worst = std::max(worst, std::sqrt(d2));
  }
  return worst;
}

}  // namespace

Retargeter::Retargeter(std::shared_ptr<const Robot> robot, SkeletonMap map)
    : robot_(std::move(robot)), map_(std::move(map)) {
  const mjModel* m = robot_->model();
  for (const PositionTarget& t : map_.targets) {
    RobotPoint p;
    p.body = mj_name2id(m, mjOBJ_BODY, t.robot.c_str());
    if (p.body < 0) {
      p.site = mj_name2id(m, mjOBJ_SITE, t.robot.c_str());
      if (p.site < 0)
        throw Error(map_.path + ": targets." + t.name + ".robot: '" + t.robot + "' is neither a body nor a site of " +
                    robot_->config().name + "'s model");
      p.body = m->site_bodyid[p.site];
    }
    target_points_.push_back(p);
  }
  for (const FrameTarget& f : map_.frames) {
    const int body = mj_name2id(m, mjOBJ_BODY, f.robot.c_str());
    if (body < 0)
      throw Error(map_.path + ": frames." + f.name + ".robot: '" + f.robot + "' is not a body of " +
                  robot_->config().name + "'s model");
    frame_bodies_.push_back(body);
  }
  const std::vector<int>& feet = robot_->feet();
  if (map_.feet.size() != feet.size())
    throw Error(map_.path + ": skeleton: " + std::to_string(map_.feet.size()) + " feet mapped, the robot has " +
                std::to_string(feet.size()));
  for (size_t k = 0; k < feet.size(); ++k) {
    int target = -1, frame = -1;
    for (size_t i = 0; i < map_.targets.size(); ++i)
      if (target_points_[i].body == feet[k] && target_points_[i].site < 0) target = static_cast<int>(i);
    for (size_t i = 0; i < map_.frames.size(); ++i)
      if (frame_bodies_[i] == feet[k]) frame = static_cast<int>(i);
    if (target < 0)
      throw Error(map_.path + ": no [targets.*] entry drives the foot body '" +
                  std::string(mj_id2name(m, mjOBJ_BODY, feet[k])) + "' (the stance foot is pinned through it)");
    foot_target_.push_back(target);
    foot_frame_.push_back(frame);
  }

  // The robot's leg length and flat-foot ankle heights, in its zero pose.
  DataPtr data = MakeData(m);
  mjData* d = data.get();
  mj_kinematics(m, d);
  auto point_of_human = [&](const std::string& joint) -> const mjtNum* {
    for (size_t i = 0; i < map_.targets.size(); ++i)
      if (map_.targets[i].human == joint)
        return target_points_[i].site >= 0 ? d->site_xpos + 3 * target_points_[i].site
                                           : d->xpos + 3 * target_points_[i].body;
    throw Error(map_.path + ": the leg joint '" + joint +
                "' (skeleton.left_leg / right_leg) is not a [targets.*] human joint");
  };
  for (const auto& leg : map_.legs)
    robot_leg_m_ +=
        (Dist(point_of_human(leg[0]), point_of_human(leg[1])) + Dist(point_of_human(leg[1]), point_of_human(leg[2]))) /
        map_.legs.size();
  for (size_t k = 0; k < feet.size(); ++k)
    ankle_flat_z_.push_back(d->xpos[3 * feet[k] + 2] - robot_->FootLowestZ(d, static_cast<int>(k)));
  for (const RobotPoint& p : target_points_) {
    const mjtNum* x = p.site >= 0 ? d->site_xpos + 3 * p.site : d->xpos + 3 * p.body;
    target_zero_.push_back({x[0], x[1], x[2]});
  }
  for (int c = 0; c < 3; ++c) {
    root_zero_[c] = d->xpos[3 * robot_->root_body() + c];
    hip_mid_zero_[c] = (point_of_human(map_.legs[0][0])[c] + point_of_human(map_.legs[1][0])[c]) / 2;
  }
  for (size_t i = 0; i < map_.frames.size(); ++i)
    if (frame_bodies_[i] == robot_->root_body()) root_frame_ = static_cast<int>(i);
  const std::vector<std::string>& joints = robot_->config().joint_names;
  for (const auto& [joint, range] : map_.ranges) {
    const auto it = std::find(joints.begin(), joints.end(), joint);
    if (it == joints.end())
      throw Error(map_.path + ": ik.ranges." + joint + ": not a joint of " + robot_->config().name);
    joint_index_[joint] = static_cast<int>(it - joints.begin());
  }
  for (const PositionTarget& t : map_.targets)
    if (t.rigid && root_frame_ < 0)
      throw Error(map_.path + ": targets." + t.name +
                  " is rigid on the root frame, but no [frames.*] entry is on the root body '" +
                  std::string(mj_id2name(m, mjOBJ_BODY, robot_->root_body())) + "'");
}


MotionClip Retargeter::Retarget(const BvhClip& bvh, const RetargetOptions& options, RetargetReport* report) const {
  Call call(*this, bvh, options);
  call.ResolveJoints();
  call.SourceInMetres();
  call.DropCalibrationFrame();
  call.Resample();
  call.ChooseScale();
  call.AnchorSegments();
  call.ScaleAboutRoot();
  call.Smooth();
  call.FindStance();
  call.PlanFootTargets();
  call.SolveIk();
  call.FixRootHeight();
  MotionClip clip = call.Clip();
  if (report) *report = call.r;
  return clip;
}

int Retargeter::Call::Need(const std::string& joint, const std::string& key) const {
  const int i = bvh.Find(joint);
  if (i >= 0) return i;
  std::string names;
  for (const BvhJoint& j : bvh.joints)
    if (!j.end_site) names += (names.empty() ? "" : ", ") + j.name;
  throw Error(bvh.source + ": joint '" + joint + "' (" + map.path + ": " + key +
              ") is not in the file; its joints: " + names);
}

void Retargeter::Call::ResolveJoints() {
  root = Need(map.root, "skeleton.root");
  for (const PositionTarget& t : map.targets) target_joint.push_back(Need(t.human, "targets." + t.name + ".human"));
  frame_joint.resize(map.frames.size());
  for (size_t i = 0; i < map.frames.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      frame_joint[i][a] = {-1, -1};
      const auto& ax = map.frames[i].axes[a];
      if (ax[0].empty() || ax[0] == "world") continue;
      const std::string key = "frames." + map.frames[i].name + "." + std::string(1, "xyz"[a]);
      frame_joint[i][a] = {Need(ax[0], key), Need(ax[1], key)};
    }
  for (const auto& f : map.feet) foot_joint.push_back({Need(f[0], "skeleton.*_foot"), Need(f[1], "skeleton.*_foot")});
  for (const auto& l : map.legs)
    leg_joint.push_back({Need(l[0], "skeleton.*_leg"), Need(l[1], "skeleton.*_leg"), Need(l[2], "skeleton.*_leg")});
}

// 1. Forward kinematics of every source frame (file units), then metres and z up.
void Retargeter::Call::SourceInMetres() {
  S = bvh.num_frames;
  if (S < 2) throw Error(bvh.source + ": one frame; a clip needs at least 2");
  src.assign(static_cast<size_t>(S) * J * 3, 0.0);
  BvhPose pose;
  for (int f = 0; f < S; ++f) {
    BvhForward(bvh, bvh.values.data() + static_cast<size_t>(f) * bvh.num_channels, &pose);
    std::copy(pose.pos.begin(), pose.pos.end(), src.begin() + static_cast<size_t>(f) * J * 3);
  }
  leg_units = LegLength(src.data(), leg_joint);
  if (!(leg_units > 0)) throw Error(bvh.source + ": the legs (" + map.path + ": skeleton.*_leg) have zero length");
  unit = LengthUnit(leg_units, bvh, map);
  for (size_t i = 0; i < src.size(); i += 3) {
    const double x = src[i] * unit, y = src[i + 1] * unit, z = src[i + 2] * unit;
    if (map.up_axis == 1) {  // Y up (x right, z forward) -> z up: (x, y, z) -> (z, x, y), a proper rotation
      src[i] = z, src[i + 1] = x, src[i + 2] = y;
    } else {
      src[i] = x, src[i + 1] = y, src[i + 2] = z;
    }
  }
}

// A first frame that jumps far more than any motion does is a calibration pose (CMU's conversions
// start with the skeleton's rest pose): it is dropped.
void Retargeter::Call::DropCalibrationFrame() {
  if (S > 3) {
    auto jump = [&](int f) { return RootRelativeJump(src.data() + static_cast<size_t>(f) * J * 3, J, root); };
    std::vector<double> later;
    for (int f = 1; f + 1 < S; ++f) later.push_back(jump(f));
    std::sort(later.begin(), later.end());
    const double typical = later[static_cast<size_t>(0.99 * (later.size() - 1))];
    if (jump(0) > 0.1 && jump(0) > 5 * typical) first = 1;
  }
  if (first > 0) src.erase(src.begin(), src.begin() + static_cast<size_t>(first) * J * 3);
  S_used = S - first;
}

// 2. Resampling to the output rate: frames at k / fps, the last one at or past the clip's end.
void Retargeter::Call::Resample() {
  src_fps = bvh.fps();
  const double duration = (S_used - 1) * bvh.frame_time;
  n = static_cast<int>(std::ceil(duration * options.fps - 1e-9)) + 1;
  stride = static_cast<size_t>(J) * 3;
  P.assign(static_cast<size_t>(n) * stride, 0.0);
  for (int k = 0; k < n; ++k) {
    const double t = std::min(static_cast<double>(S_used - 1), k / options.fps * src_fps);
    const int a = std::min(S_used - 2, static_cast<int>(std::floor(t)));
    const double s = t - a;
    for (size_t c = 0; c < stride; ++c)
      P[k * stride + c] = (1 - s) * src[a * stride + c] + s * src[(a + 1) * stride + c];
  }
}

// 3. Scaling. The scale: robot over human height (height rule) or leg length.
void Retargeter::Call::ChooseScale() {
  const double leg_m = leg_units * unit;
  const bool height_rule = options.height_m > 0 || map.scale_rule == "height";
  height = options.height_m > 0 ? options.height_m
           : map.height_m > 0   ? map.height_m
                                : leg_m / kLegPerHeight;
  scale = height_rule ? map.robot_height_m / height : rt.robot_leg_m_ / leg_m;
}

// Each joint's anchor (the nearest ancestor with a target, or the root) and its segment's multiplier.
void Retargeter::Call::AnchorSegments() {
  joint_target.assign(J, -1);
  anchor.assign(J, -1);
  for (size_t i = 0; i < map.targets.size(); ++i) joint_target[target_joint[i]] = static_cast<int>(i);
  for (int j = 0; j < J; ++j) {
    int a = bvh.joints[j].parent;
    while (a >= 0 && a != root && joint_target[a] < 0) a = bvh.joints[a].parent;
    anchor[j] = a;  // -1 only for the root
  }
  auto robot_point_zero = [&](int joint) {  // robot point of a target joint (or the root body) at the zero pose
    return joint_target[joint] >= 0 ? rt.target_zero_[joint_target[joint]].data() : rt.root_zero_.data();
  };
  mult.assign(J, 1.0);
  for (int j = 0; j < J; ++j) {
    const int i = joint_target[j];
    if (i < 0 || anchor[j] < 0) continue;
    if (map.targets[i].scale > 0) {
      mult[j] = map.targets[i].scale;
      continue;
    }
    const double human_len = Dist(src.data() + 3 * j, src.data() + 3 * anchor[j]) * scale;
    const double robot_len = Dist(robot_point_zero(j), robot_point_zero(anchor[j]));
    mult[j] = human_len > 1e-6 ? robot_len / human_len : 1.0;
    for (const auto& leg : leg_joint)
      if (j == leg[1] || j == leg[2]) mult[j] *= map.leg_reach;
  }
}

// Rigid targets sit on the root frame at the robot's own offsets; every other joint is its anchor's target
// plus the human segment scaled (auto: to the robot's segment length).
void Retargeter::Call::ScaleAboutRoot() {
  const int hip_l = leg_joint[0][0], hip_r = leg_joint[1][0];
  std::vector<double> T(P.size());
  for (int k = 0; k < n; ++k) {
    const double* in = P.data() + k * stride;
    double* out = T.data() + k * stride;
    double rot[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (rt.root_frame_ >= 0) BuildFrame(map.frames[rt.root_frame_], frame_joint[rt.root_frame_], in, 0, rot);
    double mid[3];
    for (int c = 0; c < 3; ++c) mid[c] = scale * (in[3 * hip_l + c] + in[3 * hip_r + c]) / 2;
    for (int j = 0; j < J; ++j) {
      const int i = joint_target[j];
      double* o = out + 3 * j;
      if (i >= 0 && map.targets[i].rigid) {
        double off[3];
        for (int c = 0; c < 3; ++c) off[c] = rt.target_zero_[i][c] - rt.hip_mid_zero_[c];
        mju_mulMatVec(o, rot, off, 3, 3);
        for (int c = 0; c < 3; ++c) o[c] += mid[c];
      } else if (anchor[j] < 0) {
        for (int c = 0; c < 3; ++c) o[c] = scale * in[3 * j + c];
      } else {
        const double* a = out + 3 * anchor[j];
        for (int c = 0; c < 3; ++c) o[c] = a[c] + scale * mult[j] * (in[3 * j + c] - in[3 * anchor[j] + c]);
      }
    }
  }
  P.swap(T);
}

// 4. Zero-lag smoothing of the joint paths.
void Retargeter::Call::Smooth() { SmoothGaussian(&P, n, static_cast<int>(stride), map.smoothing_sigma_frames); }

// 5. Stance phases per foot (foot_contacts.h).
void Retargeter::Call::FindStance() {
  nfeet = foot_joint.size();
  Stance found = DetectStance(Paths(), foot_joint, map, options.fps, options.contacts);
  stance = std::move(found.phases);
  // Vertical frame: the human's stance ankle height goes to the robot's flat-foot ankle height.
  const double ankle_level = found.ankle_level;
  const double dz =
      std::accumulate(rt.ankle_flat_z_.begin(), rt.ankle_flat_z_.end(), 0.0) / rt.ankle_flat_z_.size() - ankle_level;
  for (size_t i = 2; i < P.size(); i += 3) P[i] += dz;
}

// The stance feet's pins, blend weights, headings and stance pitch (foot_contacts.h), and each foot's toe-out
// against the root frame's heading in stance (circular mean).
void Retargeter::Call::PlanFootTargets() {
  plan = PlanFeet(Paths(), foot_joint, stance, map);
  toe_out.assign(nfeet, 0.0);
  for (size_t k = 0; k < nfeet; ++k) {
    double c = 0, sn = 0;
    for (int f = 0; f < n; ++f) {
      if (!stance[k][f]) continue;
      const double* an = at(f, foot_joint[k][0]);
      const double* to = at(f, foot_joint[k][1]);
      const double turn = std::atan2(to[1] - an[1], to[0] - an[0]) - RootYaw(f);
      c += std::cos(turn), sn += std::sin(turn);
    }
    if (c != 0 || sn != 0) toe_out[k] = std::atan2(sn, c);
  }
}

// Heading of the root frame in frame f.
double Retargeter::Call::RootYaw(int f) const {
  if (rt.root_frame_ < 0) return 0.0;
  double mat[9];
  BuildFrame(map.frames[rt.root_frame_], frame_joint[rt.root_frame_], P.data() + f * stride, 0, mat);
  return std::atan2(mat[3], mat[0]);  // the frame's x axis in the world
}

}  // namespace mimicpool
