// motion synth: the robot as the generators see it, plans, smooth pulses.
#include "motion_data/synth/synth_internal.h"

namespace mimicpool {
namespace synth {

// As many pulses (up to max_count) as fit a clip of a random 4-10 s.
Pulses SamplePulses(std::mt19937_64& rng, double rise_lo, double rise_hi, double hold_lo, double hold_hi,
                    int max_count) {
  Pulses p;
  const double target = Uni(rng, 4, 10);
  p.lead = Uni(rng, 0.6, 1.2);
  p.rise = Uni(rng, rise_lo, rise_hi);
  p.hold = Uni(rng, hold_lo, hold_hi);
  p.gap = Uni(rng, 0.2, 0.8);
  const int fit = static_cast<int>(std::floor((target - 2 * p.lead + p.gap) / (2 * p.rise + p.hold + p.gap)));
  p.count = std::clamp(fit, 1, max_count);
  if (p.duration() < 4) p.lead += (4 - p.duration()) / 2;
  if (p.duration() > 10) p.hold = std::max(0.0, p.hold - (p.duration() - 10) / p.count);  // one long pulse
  return p;
}

namespace {

// Each foot's collision geoms, sole centre, home position and orientation in the default pose (d), and the
// support polygon's edges. Needs c->foot_body.
void MeasureFeet(const Robot& robot, const mjData* d, const std::string& where, Context* c) {
  const mjModel* m = robot.model();
  c->toe_x = -1e9;
  c->heel_x = 1e9;
  c->outer_y[kLeft] = -1e9;
  c->outer_y[kRight] = 1e9;
  for (int side = 0; side < 2; ++side) {
    const int body = c->foot_body[side];
    for (int g : robot.foot_geoms()) {
      if (m->geom_bodyid[g] != body) continue;
      c->foot_geoms[side].push_back(g);
      const mjtNum* p = d->geom_xpos + 3 * g;
      const mjtNum* r = d->geom_xmat + 9 * g;
      const mjtNum* s = m->geom_size + 3 * g;
      const double ext_x = m->geom_type[g] == mjGEOM_BOX
                               ? std::abs(r[0]) * s[0] + std::abs(r[1]) * s[1] + std::abs(r[2]) * s[2]
                               : m->geom_rbound[g];
      const double ext_y = m->geom_type[g] == mjGEOM_BOX
                               ? std::abs(r[3]) * s[0] + std::abs(r[4]) * s[1] + std::abs(r[5]) * s[2]
                               : m->geom_rbound[g];
      c->sole[side][0] = p[0] - d->xpos[3 * body];  // one geom per foot (the G1's box); the last one wins
      c->sole[side][1] = p[1] - d->xpos[3 * body + 1];
      c->toe_x = std::max(c->toe_x, p[0] + ext_x);
      c->heel_x = std::min(c->heel_x, p[0] - ext_x);
      if (side == kLeft) c->outer_y[kLeft] = std::max(c->outer_y[kLeft], p[1] + ext_y);
      if (side == kRight) c->outer_y[kRight] = std::min(c->outer_y[kRight], p[1] - ext_y);
    }
    if (c->foot_geoms[side].empty()) throw Error(where + "a foot body has no collision geom");
    for (int k = 0; k < 3; ++k) c->home[side][k] = d->xpos[3 * body + k];
    for (int k = 0; k < 4; ++k) c->foot_quat[side][k] = d->xquat[4 * body + k];
  }
}

// Leg joints: the joints on the chain from each foot up to the root. Needs c->nj and c->foot_body.
void FindLegJoints(const Robot& robot, const std::string& where, Context* c) {
  const mjModel* m = robot.model();
  std::vector<int> joint_at_qpos(m->nq, -1);
  for (int i = 0; i < c->nj; ++i) joint_at_qpos[robot.qpos_adr()[i]] = i;
  c->is_leg.assign(c->nj, false);
  for (int side = 0; side < 2; ++side) {
    std::vector<int> chain;
    for (int body = c->foot_body[side]; body > 0 && body != robot.root_body(); body = m->body_parentid[body])
      for (int j = m->body_jntadr[body]; j < m->body_jntadr[body] + m->body_jntnum[body]; ++j)
        if (joint_at_qpos[m->jnt_qposadr[j]] >= 0) chain.push_back(joint_at_qpos[m->jnt_qposadr[j]]);
    std::reverse(chain.begin(), chain.end());  // hip to ankle, as the config orders them
    if (chain.size() != 6)
      throw Error(where + "expected 6 joints between the root and each foot, found " + std::to_string(chain.size()));
    for (int k = 0; k < 6; ++k) {
      c->leg[side][k] = chain[k];
      c->is_leg[chain[k]] = true;
    }
  }
}

// The waist and arm joints, by the G1's joint names.
void FindNamedJoints(const Robot& robot, const std::string& where, Context* c) {
  const std::vector<std::string>& names = robot.config().joint_names;
  auto joint = [&](const std::string& name) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end())
      throw Error(where + "the robot has no joint \"" + name +
                  "\" (the generated motions are written for the Unitree G1's 29 joints)");
    return static_cast<int>(it - names.begin());
  };
  c->waist_yaw = joint("waist_yaw_joint");
  c->waist_roll = joint("waist_roll_joint");
  c->waist_pitch = joint("waist_pitch_joint");
  const char* arm_names[kArmJoints] = {"shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
                                       "wrist_roll",     "wrist_pitch",   "wrist_yaw"};
  for (int k = 0; k < kArmJoints; ++k) {
    c->arm[kLeft][k] = joint(std::string("left_") + arm_names[k] + "_joint");
    c->arm[kRight][k] = joint(std::string("right_") + arm_names[k] + "_joint");
  }
}

}  // namespace

Context MakeContext(const Robot& robot) {
  const std::string where = "motion synth: ";
  Context c;
  c.robot = &robot;
  c.m = robot.model();
  const mjModel* m = c.m;
  c.nj = robot.num_joints();
  c.root_qpos = m->jnt_qposadr[m->body_jntadr[robot.root_body()]];
  c.def = robot.config().default_pose;
  if (static_cast<int>(c.def.size()) != c.nj) throw Error(where + "the robot config's default_pose has the wrong size");

  DataPtr data = MakeData(m);
  mjData* d = data.get();
  PlaceOnFloor(robot, d);  // default pose, soles on z = 0, pelvis at x = y = 0; runs mj_forward
  c.z_stand = d->qpos[c.root_qpos + 2];
  if (robot.feet().size() != 2)
    throw Error(where + "the robot config must name 2 feet, it names " + std::to_string(robot.feet().size()));
  int a = robot.feet()[0], b = robot.feet()[1];
  if (d->xpos[3 * a + 1] < d->xpos[3 * b + 1]) std::swap(a, b);  // left = the one at +y
  c.foot_body[kLeft] = a;
  c.foot_body[kRight] = b;
  MeasureFeet(robot, d, where, &c);
  c.com_height = d->subtree_com[3 * robot.root_body() + 2];
  c.com_home[0] = d->subtree_com[3 * robot.root_body()];
  c.com_home[1] = d->subtree_com[3 * robot.root_body() + 1];
  FindLegJoints(robot, where, &c);
  FindNamedJoints(robot, where, &c);
  return c;
}

double ArmSign(int side, int k) { return side == kRight && kMirrored[k] ? -1.0 : 1.0; }

ArmPose DefaultArm(const Context& c) {
  ArmPose p;
  for (int k = 0; k < kArmJoints; ++k) p[k] = c.def[c.arm[kLeft][k]];
  return p;
}

// row += w * delta on one arm (delta in the left arm's convention).
void AddArm(const Context& c, double* row, int side, const ArmPose& delta, double w) {
  for (int k = 0; k < kArmJoints; ++k) row[c.arm[side][k]] += w * ArmSign(side, k) * delta[k];
}

ArmPose Sub(const ArmPose& a, const ArmPose& b) {
  ArmPose r;
  for (int k = 0; k < kArmJoints; ++k) r[k] = a[k] - b[k];
  return r;
}

ArmPose Scaled(const ArmPose& a, double s) {
  ArmPose r;
  for (int k = 0; k < kArmJoints; ++k) r[k] = a[k] * s;
  return r;
}

// The default pose standing still for `duration` seconds.
Plan NewPlan(const Context& c, double duration, double fps) {
  Plan plan;
  plan.fps = fps;
  plan.frames = static_cast<int>(std::lround(duration * fps)) + 1;
  plan.pelvis.assign(6 * plan.frames, 0.0);
  plan.joints.resize(static_cast<size_t>(c.nj) * plan.frames);
  plan.feet.resize(8 * plan.frames);
  for (int f = 0; f < plan.frames; ++f) {
    plan.pelvis_at(f)[2] = c.z_stand;
    std::copy(c.def.begin(), c.def.end(), plan.joints_at(f));
    for (int side = 0; side < 2; ++side) {
      double* foot = plan.foot_at(f, side);
      foot[0] = c.home[side][0];
      foot[1] = c.home[side][1];
      foot[2] = c.home[side][2];
      foot[3] = 0;
    }
  }
  return plan;
}

void YawQuat(double yaw, double* q) {
  q[0] = std::cos(yaw / 2);
  q[1] = q[2] = 0;
  q[3] = std::sin(yaw / 2);
}

// Quaternion of yaw (z), then pitch (y), then roll (x) (intrinsic ZYX, as quat::ToRollPitchYaw).
void RpyQuat(double roll, double pitch, double yaw, double* q) {
  const double qy[4] = {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)};
  const double qp[4] = {std::cos(pitch / 2), 0, std::sin(pitch / 2), 0};
  const double qr[4] = {std::cos(roll / 2), std::sin(roll / 2), 0, 0};
  double t[4];
  mju_mulQuat(t, qy, qp);
  mju_mulQuat(q, t, qr);
}

}  // namespace synth
}  // namespace mimicpool
