// The generated default dataset (`mimicpool motion synth`): motions a real G1 can do, made from smooth
// parametric trajectories, so training works out of the box without anyone's mocap.
//
// Feasible kinds (SynthOptions::clips_per_kind clips each, 4-10 s, parameters randomised per clip; every
// clip starts and ends at rest in the default pose, and every motion is faded in and out by quintic
// envelopes, so trajectories are at least C1 and velocities never jump):
//   stand           standing with small pelvis drifts, tilts, waist and arm sways
//   arm_raise_one   one arm raised forward, sideways or overhead, 1-3 times
//   arm_raise_both  both arms
//   wave            one arm up, the forearm and hand waving at 1-1.6 Hz
//   arm_circles     one or both arms circling about the shoulder
//   reach_one       one hand reaching to sampled targets, with waist turn, bend and knee dip
//   reach_both      both hands
//   torso_bend      waist pitch forward or back, or waist roll to the side, with hip flexion
//   torso_twist     waist yaw back and forth, arms swinging along
//   squat           1-3 squats, feet flat
//   crouch          one deep crouch held for a while, feet flat
//   weight_shift    the centre of mass moved laterally over one foot and back (quasi-static)
//   step_in_place   alternate steps without travelling
//   walk_forward    0.2-0.5 m/s; walk_backward the same; walk_sideways 0.2-0.3 m/s (the G1's +-0.26 rad
//                   ankle roll limits a foot's lateral reach, so faster sideways steps are not feasible)
//   turn_in_place   stepping while turning at 0.3-0.7 rad/s
// Gait cycles ("step period") are 0.8-1.2 s for one step of each foot, with double-support phases; the
// centre of mass follows a linear inverted pendulum whose ZMP is on the stance sole in single support.
//
// How the legs are solved: each kind prescribes, per frame, the pelvis pose, the waist and arm joints and
// a target pose for each foot (the ankle-roll body: position, and yaw only, so the sole is flat). The 6
// joints of each leg are solved by damped least squares on MuJoCo's body Jacobian (mj_jacBody,
// translation and rotation), warm-started from the previous frame, with the joints clamped to the model's
// ranges inside the loop. Stance feet have fixed targets with the sole on z = 0, so they do not slip;
// swing feet lift (sin^2 height profile) and move horizontally only once the sole is above 1 cm (quintic),
// then come straight down. Balance: the pelvis is then shifted horizontally (IK re-solved) until the
// whole-body centre of mass is where the plan puts it: for the quasi-static kinds, its default position
// over the feet moved as the plan moves the pelvis (a squat or a bend moves the hips back instead of
// tipping over); for the gaits, the inverted pendulum's path (the pelvis absorbs the swing leg). A clip
// whose IK does not converge (2 mm / 0.02 rad), or whose joint or root speeds are implausible (8 rad/s,
// 1.2 m/s), is resampled from the same random stream with amplitudes shrunk by 0.8, deterministically.
//
// Infeasible set (label "infeasible", tagged with the defect): levitation (a normal clip with the root
// 0.3-0.5 m up), too_fast (arms and legs at 1 rad amplitude, 5-8 Hz), lean (the rigid body pivoting
// 0.8-1.2 rad about a foot edge without stepping), flip (a full root turn about x in 1-2 s, in the air),
// teleport (a normal clip whose root jumps 0.5-1 m horizontally at one frame).
#include "motion_data/motion_synth.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "envs/common/error.h"
#include "envs/mujoco/quat.h"
#include "envs/robot/robot_checks.h"
#include "motion_data/motion_library.h"

namespace mimicpool {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2 * kPi;
constexpr double kGravity = 9.81;

// Retries of a clip whose IK or plausibility check fails, each with amplitudes x kRetryShrink.
constexpr int kMaxAttempts = 10;
constexpr double kRetryShrink = 0.8;

// Leg IK. The converged tolerances are far below anything measurable, so planted feet do not creep; the
// failure thresholds are the brief's "does not converge".
constexpr int kIkIterations = 60;
constexpr double kIkDamping2 = 1e-6;  // lambda^2 of the damped least squares (Jacobian entries are ~0.1-1)
constexpr double kIkMaxStep = 0.25;   // rad per iteration and joint: keeps the first frames from overshooting
constexpr double kIkPosTol = 1e-7, kIkRotTol = 1e-6;
constexpr double kIkPosFail = 2e-3, kIkRotFail = 0.02;
constexpr double kBalanceTol = 1e-6;  // m, centre-of-mass tracking (looser shows up as jitter in its acceleration)
constexpr int kBalanceIterations = 30;

// Plausibility limits a feasible clip must meet (with margin under what the tests and CheckClip accept).
constexpr double kMaxJointSpeed = 8.0;  // rad/s
constexpr double kMaxRootSpeed = 1.2;   // m/s
constexpr double kMinFootZ = -0.002;    // m

// ---------------------------------------------------------------------------------------------------
// Random numbers: std::mt19937_64 with the platform-independent Uniform01 (std's distributions are not
// specified bit for bit).

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// One stream per (seed, group, index): a clip does not change when other clips are added or retried.
std::mt19937_64 ClipRng(uint64_t seed, uint64_t group, uint64_t index) {
  return std::mt19937_64(SplitMix64(SplitMix64(SplitMix64(seed) ^ group) ^ index));
}

double Uni(std::mt19937_64& rng, double lo, double hi) { return UniformRange(rng, lo, hi); }
int UniInt(std::mt19937_64& rng, int lo, int hi) {  // inclusive
  return std::min(hi, lo + static_cast<int>(Uniform01(rng) * (hi - lo + 1)));
}
bool Coin(std::mt19937_64& rng) { return Uniform01(rng) < 0.5; }
double RandomSign(std::mt19937_64& rng) { return Coin(rng) ? 1.0 : -1.0; }

// ---------------------------------------------------------------------------------------------------
// Smooth profiles.

// 0 -> 1 on [0, 1] with zero velocity and acceleration at both ends (quintic smootherstep), clamped.
double Smooth(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * x * (x * (6 * x - 15) + 10);
}

// 0 before t0, rising to 1 over `rise`, 1 until t1 - fall, back to 0 at t1.
double Window(double t, double t0, double rise, double t1, double fall) {
  return Smooth((t - t0) / rise) * (1 - Smooth((t - (t1 - fall)) / fall));
}

// A lead-in, `count` identical pulses (rise, hold, fall) separated by gaps, and a lead-out.
struct Pulses {
  double lead = 1, rise = 1, hold = 1, gap = 0.5;
  int count = 1;
  double duration() const { return 2 * lead + count * (2 * rise + hold) + (count - 1) * gap; }
  // Pulse value in [0, 1] at t; *index: the pulse t falls in (or the nearest), *local: time since its start.
  double At(double t, int* index = nullptr, double* local = nullptr) const {
    const double period = 2 * rise + hold + gap;
    const int k = std::clamp(static_cast<int>(std::floor((t - lead) / period)), 0, count - 1);
    const double u = t - lead - k * period;
    if (index) *index = k;
    if (local) *local = u;
    return Window(u, 0, rise, 2 * rise + hold, rise);
  }
};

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

// ---------------------------------------------------------------------------------------------------
// The robot as the generators see it.

enum ArmJoint { kShPitch, kShRoll, kShYaw, kElbow, kWrRoll, kWrPitch, kWrYaw, kArmJoints };
using ArmPose = std::array<double, kArmJoints>;  // in the left arm's sign convention
// Joints whose sign flips between the left and the right arm (the model is mirror-symmetric).
constexpr bool kMirrored[kArmJoints] = {false, true, true, false, true, false, true};

constexpr int kLeft = 0, kRight = 1;

struct Context {
  const Robot* robot = nullptr;
  const mjModel* m = nullptr;
  int nj = 0, root_qpos = 0;
  std::vector<double> def;        // default pose
  double z_stand = 0;             // pelvis height in the default pose with the soles on the floor
  int foot_body[2] = {-1, -1};    // [kLeft], [kRight]
  std::vector<int> foot_geoms[2];
  double home[2][3] = {};         // foot body origins there (the pelvis at x = y = 0)
  double foot_quat[2][4] = {};    // and their orientations (flat)
  double com_home[2] = {};        // whole-body centre of mass there (x, y)
  double com_height = 0;          // and its height
  double sole[2][2] = {};         // centre of each sole relative to its foot body origin (x, y, foot frame)
  double toe_x = 0, heel_x = 0, outer_y[2] = {};  // support-polygon edges (pivots of the "lean" defect)
  std::array<int, 6> leg[2] = {};  // joint indices of each leg, hip to ankle
  std::vector<bool> is_leg;
  int waist_yaw = -1, waist_roll = -1, waist_pitch = -1;
  std::array<int, kArmJoints> arm[2] = {};
};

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
  c.toe_x = -1e9;
  c.heel_x = 1e9;
  c.outer_y[kLeft] = -1e9;
  c.outer_y[kRight] = 1e9;
  for (int side = 0; side < 2; ++side) {
    const int body = c.foot_body[side];
    for (int g : robot.foot_geoms()) {
      if (m->geom_bodyid[g] != body) continue;
      c.foot_geoms[side].push_back(g);
      const mjtNum* p = d->geom_xpos + 3 * g;
      const mjtNum* r = d->geom_xmat + 9 * g;
      const mjtNum* s = m->geom_size + 3 * g;
      const double ext_x = m->geom_type[g] == mjGEOM_BOX
                               ? std::abs(r[0]) * s[0] + std::abs(r[1]) * s[1] + std::abs(r[2]) * s[2]
                               : m->geom_rbound[g];
      const double ext_y = m->geom_type[g] == mjGEOM_BOX
                               ? std::abs(r[3]) * s[0] + std::abs(r[4]) * s[1] + std::abs(r[5]) * s[2]
                               : m->geom_rbound[g];
      c.sole[side][0] = p[0] - d->xpos[3 * body];  // one geom per foot (the G1's box); the last one wins
      c.sole[side][1] = p[1] - d->xpos[3 * body + 1];
      c.toe_x = std::max(c.toe_x, p[0] + ext_x);
      c.heel_x = std::min(c.heel_x, p[0] - ext_x);
      if (side == kLeft) c.outer_y[kLeft] = std::max(c.outer_y[kLeft], p[1] + ext_y);
      if (side == kRight) c.outer_y[kRight] = std::min(c.outer_y[kRight], p[1] - ext_y);
    }
    if (c.foot_geoms[side].empty()) throw Error(where + "a foot body has no collision geom");
    for (int k = 0; k < 3; ++k) c.home[side][k] = d->xpos[3 * body + k];
    for (int k = 0; k < 4; ++k) c.foot_quat[side][k] = d->xquat[4 * body + k];
  }
  c.com_height = d->subtree_com[3 * robot.root_body() + 2];
  c.com_home[0] = d->subtree_com[3 * robot.root_body()];
  c.com_home[1] = d->subtree_com[3 * robot.root_body() + 1];

  // Leg joints: the joints on the chain from each foot up to the root.
  std::vector<int> joint_at_qpos(m->nq, -1);
  for (int i = 0; i < c.nj; ++i) joint_at_qpos[robot.qpos_adr()[i]] = i;
  c.is_leg.assign(c.nj, false);
  for (int side = 0; side < 2; ++side) {
    std::vector<int> chain;
    for (int body = c.foot_body[side]; body > 0 && body != robot.root_body(); body = m->body_parentid[body])
      for (int j = m->body_jntadr[body]; j < m->body_jntadr[body] + m->body_jntnum[body]; ++j)
        if (joint_at_qpos[m->jnt_qposadr[j]] >= 0) chain.push_back(joint_at_qpos[m->jnt_qposadr[j]]);
    std::reverse(chain.begin(), chain.end());  // hip to ankle, as the config orders them
    if (chain.size() != 6)
      throw Error(where + "expected 6 joints between the root and each foot, found " + std::to_string(chain.size()));
    for (int k = 0; k < 6; ++k) {
      c.leg[side][k] = chain[k];
      c.is_leg[chain[k]] = true;
    }
  }

  const std::vector<std::string>& names = robot.config().joint_names;
  auto joint = [&](const std::string& name) {
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end())
      throw Error(where + "the robot has no joint \"" + name +
                  "\" (the generated motions are written for the Unitree G1's 29 joints)");
    return static_cast<int>(it - names.begin());
  };
  c.waist_yaw = joint("waist_yaw_joint");
  c.waist_roll = joint("waist_roll_joint");
  c.waist_pitch = joint("waist_pitch_joint");
  const char* arm_names[kArmJoints] = {"shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
                                       "wrist_roll",     "wrist_pitch",   "wrist_yaw"};
  for (int k = 0; k < kArmJoints; ++k) {
    c.arm[kLeft][k] = joint(std::string("left_") + arm_names[k] + "_joint");
    c.arm[kRight][k] = joint(std::string("right_") + arm_names[k] + "_joint");
  }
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

// ---------------------------------------------------------------------------------------------------
// A plan: what a kind prescribes per frame; the legs are solved from it.

struct Plan {
  double fps = 50;
  int frames = 0;
  bool balance = false;        // shift the pelvis so the centre of mass follows the plan (quasi-static kinds)
  std::vector<double> pelvis;  // (N, 6): x, y, z (m), roll, pitch, yaw (rad; yaw applied first, then pitch, roll)
  std::vector<double> joints;  // (N, J): waist and arms as prescribed; legs are solved (these are ignored)
  std::vector<double> feet;    // (N, 2, 4): target of each foot body origin x, y, z and its yaw; [kLeft], [kRight]
  double time(int f) const { return f / fps; }
  double duration() const { return (frames - 1) / fps; }
  double* pelvis_at(int f) { return &pelvis[6 * f]; }
  double* joints_at(int f) { return &joints[joints.size() / frames * f]; }
  double* foot_at(int f, int side) { return &feet[8 * f + 4 * side]; }
  const double* pelvis_at(int f) const { return &pelvis[6 * f]; }
  const double* joints_at(int f) const { return &joints[joints.size() / frames * f]; }
  const double* foot_at(int f, int side) const { return &feet[8 * f + 4 * side]; }
};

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

// ---------------------------------------------------------------------------------------------------
// Leg IK and the per-clip solve.

struct Solver {
  const Context& c;
  DataPtr data;
  std::vector<mjtNum> jacp, jacr;
  explicit Solver(const Context& context)
      : c(context), data(MakeData(context.m)), jacp(3 * context.m->nv), jacr(3 * context.m->nv) {}

  // Solves both legs of d (root and the other joints set; legs warm) for the foot targets (2 x 4).
  // Leaves d's kinematics (and com) consistent with qpos; returns the worst residuals.
  void SolveLegs(const double* targets, double* pos_err, double* rot_err) {
    const mjModel* m = c.m;
    mjData* d = data.get();
    const int nv = m->nv;
    double target_quat[2][4];
    for (int side = 0; side < 2; ++side) {
      double yaw[4];
      YawQuat(targets[4 * side + 3], yaw);
      mju_mulQuat(target_quat[side], yaw, c.foot_quat[side]);
    }
    for (int it = 0;; ++it) {
      mj_kinematics(m, d);
      mj_comPos(m, d);  // mj_jacBody needs cdof and subtree_com
      double err[2][6];
      bool done[2];
      *pos_err = *rot_err = 0;
      for (int side = 0; side < 2; ++side) {
        const int body = c.foot_body[side];
        for (int k = 0; k < 3; ++k) err[side][k] = targets[4 * side + k] - d->xpos[3 * body + k];
        double inv[4], rel[4];
        mju_negQuat(inv, d->xquat + 4 * body);
        mju_mulQuat(rel, target_quat[side], inv);  // world-frame rotation still to go
        mju_quat2Vel(err[side] + 3, rel, 1);
        const double pe = mju_norm3(err[side]), re = mju_norm3(err[side] + 3);
        done[side] = pe < kIkPosTol && re < kIkRotTol;
        *pos_err = std::max(*pos_err, pe);
        *rot_err = std::max(*rot_err, re);
      }
      if ((done[0] && done[1]) || it == kIkIterations) return;
      for (int side = 0; side < 2; ++side) {
        if (done[side]) continue;
        mj_jacBody(m, d, jacp.data(), jacr.data(), c.foot_body[side]);
        double jac[36];  // 6 x 6: rows = translation, rotation; columns = the leg's joints
        for (int k = 0; k < 6; ++k) {
          const int dof = c.robot->dof_adr()[c.leg[side][k]];
          for (int r = 0; r < 3; ++r) {
            jac[6 * r + k] = jacp[r * nv + dof];
            jac[6 * (r + 3) + k] = jacr[r * nv + dof];
          }
        }
        // dq = J^T (J J^T + lambda^2 I)^-1 e
        double a[36], y[6], dq[6];
        for (int r = 0; r < 6; ++r)
          for (int s = 0; s < 6; ++s) {
            double v = r == s ? kIkDamping2 : 0.0;
            for (int k = 0; k < 6; ++k) v += jac[6 * r + k] * jac[6 * s + k];
            a[6 * r + s] = v;
          }
        mju_cholFactor(a, 6, 1e-12);
        mju_cholSolve(y, a, err[side], 6);
        double largest = 0;
        for (int k = 0; k < 6; ++k) {
          dq[k] = 0;
          for (int r = 0; r < 6; ++r) dq[k] += jac[6 * r + k] * y[r];
          largest = std::max(largest, std::abs(dq[k]));
        }
        const double shrink = largest > kIkMaxStep ? kIkMaxStep / largest : 1.0;
        for (int k = 0; k < 6; ++k) {
          const int i = c.leg[side][k];
          mjtNum& q = d->qpos[c.robot->qpos_adr()[i]];
          q = std::clamp(q + shrink * dq[k], c.robot->range_low()[i], c.robot->range_high()[i]);
        }
      }
    }
  }

  // Solves every frame of the plan into *clip. False (with the reason) when the IK does not converge or
  // the result is not plausible: the caller resamples with smaller amplitudes.
  bool Solve(const Plan& plan, MotionClip* clip, std::string* why) {
    const mjModel* m = c.m;
    const Robot& robot = *c.robot;
    mjData* d = data.get();
    mj_resetData(m, d);
    for (int i = 0; i < c.nj; ++i) d->qpos[robot.qpos_adr()[i]] = c.def[i];
    const int n = plan.frames, nj = c.nj, rq = c.root_qpos;
    clip->fps = plan.fps;
    clip->root_pos.resize(3 * n);
    clip->root_quat.resize(4 * n);
    clip->joint_pos.resize(static_cast<size_t>(nj) * n);
    double shift[2] = {0, 0};  // balance correction of the pelvis, carried over frames (continuity)
    char buf[256];
    for (int f = 0; f < n; ++f) {
      const double* p = plan.pelvis_at(f);
      d->qpos[rq + 0] = p[0] + shift[0];
      d->qpos[rq + 1] = p[1] + shift[1];
      d->qpos[rq + 2] = p[2];
      RpyQuat(p[3], p[4], p[5], d->qpos + rq + 3);
      const double* row = plan.joints_at(f);
      for (int i = 0; i < nj; ++i)
        if (!c.is_leg[i])
          d->qpos[robot.qpos_adr()[i]] = std::clamp(row[i], robot.range_low()[i], robot.range_high()[i]);
      double pos_err = 0, rot_err = 0;
      for (int b = 0;; ++b) {
        SolveLegs(plan.foot_at(f, 0), &pos_err, &rot_err);
        if (!plan.balance) break;
        // The centre of mass should sit where the default pose has it, moved as the plan moves the pelvis.
        const mjtNum* com = d->subtree_com + 3 * robot.root_body();
        const double cy = std::cos(p[5]), sy = std::sin(p[5]);
        const double ex = p[0] + cy * c.com_home[0] - sy * c.com_home[1] - com[0];
        const double ey = p[1] + sy * c.com_home[0] + cy * c.com_home[1] - com[1];
        if (std::hypot(ex, ey) < kBalanceTol || b == kBalanceIterations) break;
        shift[0] += ex;
        shift[1] += ey;
        d->qpos[rq + 0] += ex;
        d->qpos[rq + 1] += ey;
      }
      if (pos_err > kIkPosFail || rot_err > kIkRotFail) {
        std::snprintf(buf, sizeof buf, "IK did not converge at frame %d (%.4f m, %.4f rad)", f, pos_err, rot_err);
        *why = buf;
        return false;
      }
      const double lowest = robot.LowestFootZ(d);
      if (lowest < kMinFootZ) {
        std::snprintf(buf, sizeof buf, "a foot is %.4f m below the floor at frame %d", lowest, f);
        *why = buf;
        return false;
      }
      std::copy(d->qpos + rq, d->qpos + rq + 3, &clip->root_pos[3 * f]);
      std::copy(d->qpos + rq + 3, d->qpos + rq + 7, &clip->root_quat[4 * f]);
      for (int i = 0; i < nj; ++i) clip->joint_pos[static_cast<size_t>(nj) * f + i] = d->qpos[robot.qpos_adr()[i]];
    }
    for (int f = 0; f + 1 < n; ++f) {
      double root = 0, joint = 0;
      for (int k = 0; k < 3; ++k) root += std::pow(clip->root_pos[3 * f + 3 + k] - clip->root_pos[3 * f + k], 2);
      for (int i = 0; i < nj; ++i)
        joint = std::max(joint, std::abs(clip->joint_pos[nj * (f + 1) + i] - clip->joint_pos[nj * f + i]));
      root = std::sqrt(root) * plan.fps;
      joint *= plan.fps;
      if (root > kMaxRootSpeed || joint > kMaxJointSpeed) {
        std::snprintf(buf, sizeof buf, "too fast at frame %d (root %.2f m/s, joint %.2f rad/s)", f, root, joint);
        *why = buf;
        return false;
      }
    }
    return true;
  }
};

// ---------------------------------------------------------------------------------------------------
// Feasible kinds. Each generator samples its parameters from rng (amplitudes times `s`, the retry scale)
// and returns a plan at `fps`.

// What a person standing does anyway: pelvis drifts of 1-3 cm and tilts of a few hundredths of a rad,
// waist and arms drifting, the knees bent 1-3 cm more than in the default pose (which has the legs nearly
// straight, close to the IK's singularity). `amount` scales the sways; all of it fades in and out over
// `ramp` seconds at the clip's ends.
void AddStandingSway(const Context& c, std::mt19937_64& rng, double amount, double ramp, Plan* plan) {
  const double drop = Uni(rng, 0.01, 0.03);
  double amp[6], freq[6], phase[6];
  const double amp_hi[6] = {0.03, 0.03, 0.02, 0.05, 0.05, 0.05};
  for (int k = 0; k < 6; ++k) {
    amp[k] = amount * Uni(rng, k == 2 ? 0.0 : 0.3 * amp_hi[k], amp_hi[k]);
    freq[k] = Uni(rng, 0.1, 0.35);
    phase[k] = Uni(rng, 0, kTwoPi);
  }
  double joint_amp[4], joint_freq[4], joint_phase[4];
  for (int k = 0; k < 4; ++k) {
    joint_amp[k] = amount * Uni(rng, 0.0, k == 0 ? 0.08 : 0.15);
    joint_freq[k] = Uni(rng, 0.1, 0.4);
    joint_phase[k] = Uni(rng, 0, kTwoPi);
  }
  const double duration = plan->duration();
  for (int f = 0; f < plan->frames; ++f) {
    const double t = plan->time(f);
    const double e = Window(t, 0, ramp, duration, ramp);
    double* p = plan->pelvis_at(f);
    for (int k = 0; k < 6; ++k) {
      if (k == 2) continue;
      p[k] += e * amp[k] * std::sin(kTwoPi * freq[k] * t + phase[k]);
    }
    // Height only goes down: the legs are near full length.
    p[2] -= e * (drop + amp[2] * 0.5 * (1 - std::cos(kTwoPi * freq[2] * t)));
    double* row = plan->joints_at(f);
    auto wave = [&](int k) { return e * joint_amp[k] * std::sin(kTwoPi * joint_freq[k] * t + joint_phase[k]); };
    row[c.waist_yaw] += wave(0);
    row[c.waist_pitch] += 0.5 * wave(0);
    for (int side = 0; side < 2; ++side) {
      ArmPose delta{};
      delta[kShPitch] = side == kLeft ? wave(1) : wave(2);
      delta[kElbow] = wave(3);
      AddArm(c, row, side, delta, 1.0);
    }
  }
}

Plan MakeStand(const Context& c, std::mt19937_64& rng, double s, double fps) {
  Plan plan = NewPlan(c, Uni(rng, 4, 10), fps);
  plan.balance = true;
  AddStandingSway(c, rng, s, Uni(rng, 0.8, 1.5), &plan);
  return plan;
}

// A raised-arm target (forward, sideways or overhead), in the left arm's convention.
ArmPose SampleRaisedArm(const Context& c, std::mt19937_64& rng) {
  ArmPose p = DefaultArm(c);
  switch (UniInt(rng, 0, 2)) {
    case 0:  // forward
      p[kShPitch] = -Uni(rng, 1.2, 2.6);
      p[kShRoll] = Uni(rng, 0.15, 0.4);
      p[kElbow] = Uni(rng, 0.0, 0.6);
      break;
    case 1:  // sideways
      p[kShPitch] = -Uni(rng, 0.0, 0.3);
      p[kShRoll] = Uni(rng, 1.0, 2.0);
      p[kElbow] = Uni(rng, 0.0, 0.6);
      break;
    default:  // overhead
      p[kShPitch] = -Uni(rng, 2.5, 2.9);
      p[kShRoll] = Uni(rng, 0.2, 0.5);
      p[kElbow] = Uni(rng, 0.0, 0.3);
      break;
  }
  p[kShYaw] = Uni(rng, -0.3, 0.3);
  p[kWrRoll] = Uni(rng, -0.3, 0.3);
  p[kWrPitch] = Uni(rng, -0.3, 0.3);
  return p;
}

Plan MakeArmRaise(const Context& c, std::mt19937_64& rng, double s, double fps, bool both) {
  const Pulses pulses = SamplePulses(rng, 0.9, 1.5, 0.3, 1.5, 3);
  Plan plan = NewPlan(c, pulses.duration(), fps);
  plan.balance = true;
  AddStandingSway(c, rng, 0.3, pulses.lead, &plan);
  const int side = Coin(rng) ? kLeft : kRight;
  const ArmPose base = DefaultArm(c);
  const ArmPose target = SampleRaisedArm(c, rng);
  ArmPose other = target;
  for (double& v : other) v += Uni(rng, -0.1, 0.1);  // both hands: nearly, not exactly, mirrored
  const ArmPose delta[2] = {Scaled(Sub(target, base), s), Scaled(Sub(other, base), s)};
  for (int f = 0; f < plan.frames; ++f) {
    const double w = pulses.At(plan.time(f));
    double* row = plan.joints_at(f);
    if (both) {
      AddArm(c, row, kLeft, delta[0], w);
      AddArm(c, row, kRight, delta[1], w);
    } else {
      AddArm(c, row, side, delta[0], w);
    }
  }
  return plan;
}

Plan MakeArmRaiseOne(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeArmRaise(c, rng, s, fps, false);
}
Plan MakeArmRaiseBoth(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeArmRaise(c, rng, s, fps, true);
}

Plan MakeWave(const Context& c, std::mt19937_64& rng, double s, double fps) {
  const Pulses pulses = SamplePulses(rng, 0.8, 1.2, 2.0, 5.0, 2);
  Plan plan = NewPlan(c, pulses.duration(), fps);
  plan.balance = true;
  AddStandingSway(c, rng, 0.3, pulses.lead, &plan);
  const int side = Coin(rng) ? kLeft : kRight;
  const ArmPose base = DefaultArm(c);
  ArmPose up = base;
  up[kShPitch] = -Uni(rng, 1.4, 2.4);
  up[kShRoll] = Uni(rng, 0.2, 0.6);
  up[kShYaw] = Uni(rng, -0.2, 0.3);
  up[kElbow] = Uni(rng, 0.6, 1.1);
  const ArmPose raise = Scaled(Sub(up, base), s);
  const double freq = Uni(rng, 1.0, 1.6);
  ArmPose wave{};
  wave[kElbow] = s * Uni(rng, 0.25, 0.45);
  wave[kShYaw] = s * Uni(rng, 0.1, 0.25);
  wave[kWrRoll] = s * Uni(rng, 0.0, 0.3);
  for (int f = 0; f < plan.frames; ++f) {
    double u = 0;
    const double w = pulses.At(plan.time(f), nullptr, &u);
    const double osc = Window(u, pulses.rise, 0.4, pulses.rise + pulses.hold, 0.4) *
                       std::sin(kTwoPi * freq * (u - pulses.rise));
    double* row = plan.joints_at(f);
    AddArm(c, row, side, raise, w);
    AddArm(c, row, side, wave, osc);
  }
  return plan;
}

Plan MakeArmCircles(const Context& c, std::mt19937_64& rng, double s, double fps) {
  const Pulses pulses = SamplePulses(rng, 0.8, 1.2, 3.0, 6.0, 1);
  Plan plan = NewPlan(c, pulses.duration(), fps);
  plan.balance = true;
  AddStandingSway(c, rng, 0.3, pulses.lead, &plan);
  const bool both = Coin(rng);
  const int side = Coin(rng) ? kLeft : kRight;
  const double radius = s * Uni(rng, 0.2, 0.5);
  ArmPose center = DefaultArm(c);
  center[kShPitch] = -Uni(rng, 0.3, 1.2);
  center[kShRoll] = std::max(Uni(rng, 0.6, 1.2), radius + 0.25);  // the circle stays clear of the torso
  center[kElbow] = Uni(rng, 0.1, 0.5);
  const ArmPose raise = Scaled(Sub(center, DefaultArm(c)), s);
  const double omega = kTwoPi * Uni(rng, 0.4, 0.9) * RandomSign(rng);
  const double phase = Uni(rng, 0, kTwoPi);
  for (int f = 0; f < plan.frames; ++f) {
    double u = 0;
    const double w = pulses.At(plan.time(f), nullptr, &u);
    const double cw = Window(u, pulses.rise, 0.5, pulses.rise + pulses.hold, 0.5);
    ArmPose circle{};
    circle[kShPitch] = radius * std::cos(omega * u + phase);
    circle[kShRoll] = radius * std::sin(omega * u + phase);
    double* row = plan.joints_at(f);
    for (int a = 0; a < 2; ++a) {
      if (!both && a != side) continue;
      AddArm(c, row, a, raise, w);
      AddArm(c, row, a, circle, cw);
    }
  }
  return plan;
}

// Reaching: the hand(s) to sampled targets, helped by the waist (turn, bend) and a knee dip.
Plan MakeReach(const Context& c, std::mt19937_64& rng, double s, double fps, bool both) {
  const Pulses pulses = SamplePulses(rng, 0.8, 1.4, 0.3, 1.2, 3);
  Plan plan = NewPlan(c, pulses.duration(), fps);
  plan.balance = true;
  AddStandingSway(c, rng, 0.3, pulses.lead, &plan);
  const int side = Coin(rng) ? kLeft : kRight;
  const double side_sign = side == kLeft ? 1.0 : -1.0;
  struct Target {
    ArmPose arm[2];
    double waist_pitch, waist_yaw, dip, pelvis_pitch;
  };
  std::vector<Target> targets(pulses.count);
  const ArmPose base = DefaultArm(c);
  for (Target& t : targets) {
    for (int a = 0; a < 2; ++a) {
      ArmPose p = base;
      p[kShPitch] = -Uni(rng, 0.5, 1.7);
      p[kShRoll] = Uni(rng, 0.1, 0.6);
      p[kShYaw] = Uni(rng, -0.4, 0.4);
      p[kElbow] = Uni(rng, 0.0, 0.6);
      p[kWrPitch] = Uni(rng, -0.3, 0.3);
      t.arm[a] = Scaled(Sub(p, base), s);
    }
    t.waist_pitch = s * Uni(rng, 0.0, 0.35);
    t.waist_yaw = s * (both ? Uni(rng, -0.1, 0.1) : side_sign * Uni(rng, 0.0, 0.35));
    t.dip = s * Uni(rng, 0.0, 0.08);
    t.pelvis_pitch = s * Uni(rng, 0.0, 0.15);
  }
  for (int f = 0; f < plan.frames; ++f) {
    int k = 0;
    const double w = pulses.At(plan.time(f), &k);
    const Target& t = targets[k];
    double* row = plan.joints_at(f);
    for (int a = 0; a < 2; ++a)
      if (both || a == side) AddArm(c, row, a, t.arm[a], w);
    row[c.waist_pitch] += w * t.waist_pitch;
    row[c.waist_yaw] += w * t.waist_yaw;
    double* p = plan.pelvis_at(f);
    p[2] -= w * t.dip;
    p[4] += w * t.pelvis_pitch;
  }
  return plan;
}

Plan MakeReachOne(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeReach(c, rng, s, fps, false);
}
Plan MakeReachBoth(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeReach(c, rng, s, fps, true);
}

Plan MakeTorsoBend(const Context& c, std::mt19937_64& rng, double s, double fps) {
  const Pulses pulses = SamplePulses(rng, 1.0, 1.8, 0.3, 1.5, 3);
  Plan plan = NewPlan(c, pulses.duration(), fps);
  plan.balance = true;
  AddStandingSway(c, rng, 0.3, pulses.lead, &plan);
  const int mode = UniInt(rng, 0, 3);  // forward, backward, sideways, mixed
  struct Target {
    double pitch, roll, pelvis_pitch, dip;
  };
  std::vector<Target> targets(pulses.count);
  for (Target& t : targets) {
    t.pitch = mode == 0 ? Uni(rng, 0.2, 0.5) : mode == 1 ? -Uni(rng, 0.15, 0.35) : mode == 3 ? Uni(rng, -0.2, 0.45) : 0;
    t.roll = mode == 2 ? RandomSign(rng) * Uni(rng, 0.15, 0.45) : mode == 3 ? Uni(rng, -0.35, 0.35) : 0;
    t.pelvis_pitch = t.pitch > 0.1 ? Uni(rng, 0.0, 0.3) : 0.0;  // deep forward bends flex the hips too
    t.dip = Uni(rng, 0.0, 0.04);
    t.pitch *= s;
    t.roll *= s;
    t.pelvis_pitch *= s;
    t.dip *= s;
  }
  const double arm_hang = Uni(rng, 0.5, 1.0);  // arms keep hanging (partly) as the torso tilts
  for (int f = 0; f < plan.frames; ++f) {
    int k = 0;
    const double w = pulses.At(plan.time(f), &k);
    const Target& t = targets[k];
    double* row = plan.joints_at(f);
    row[c.waist_pitch] += w * t.pitch;
    row[c.waist_roll] += w * t.roll;
    ArmPose hang{};
    hang[kShPitch] = -arm_hang * (t.pitch + t.pelvis_pitch);
    AddArm(c, row, kLeft, hang, w);
    AddArm(c, row, kRight, hang, w);
    double* p = plan.pelvis_at(f);
    p[2] -= w * t.dip;
    p[4] += w * t.pelvis_pitch;
  }
  return plan;
}

Plan MakeTorsoTwist(const Context& c, std::mt19937_64& rng, double s, double fps) {
  Plan plan = NewPlan(c, Uni(rng, 4, 10), fps);
  plan.balance = true;
  const double ramp = Uni(rng, 0.8, 1.5);
  AddStandingSway(c, rng, 0.3, ramp, &plan);
  const double amp = s * Uni(rng, 0.4, 1.0);
  const double freq = Uni(rng, 0.15, 0.4);
  const double sign = RandomSign(rng);
  const double counter = Uni(rng, 0.0, 0.1);    // the pelvis turns a little the other way
  const double arm_swing = Uni(rng, 0.1, 0.4);  // the arms swing along with the twist
  const double duration = plan.duration();
  for (int f = 0; f < plan.frames; ++f) {
    const double t = plan.time(f);
    const double x = Window(t, 0, ramp, duration, ramp) * sign * std::sin(kTwoPi * freq * t);
    double* row = plan.joints_at(f);
    row[c.waist_yaw] += amp * x;
    ArmPose swing{};
    swing[kShPitch] = arm_swing * x;
    AddArm(c, row, kLeft, swing, 1.0);
    AddArm(c, row, kRight, swing, -1.0);
    plan.pelvis_at(f)[5] -= counter * x;
  }
  return plan;
}

// Squats and crouches: the pelvis goes down with the feet flat; the hips flex (pelvis pitch), the arms
// come forward, and the balance shift moves the hips back so the centre of mass stays over the feet.
Plan MakeSquatLike(const Context& c, std::mt19937_64& rng, double s, double fps, bool crouch) {
  const Pulses pulses = crouch ? SamplePulses(rng, 1.5, 2.5, 1.0, 3.0, 1) : SamplePulses(rng, 1.0, 1.8, 0.2, 1.0, 3);
  Plan plan = NewPlan(c, pulses.duration(), fps);
  plan.balance = true;
  AddStandingSway(c, rng, 0.2, pulses.lead, &plan);
  const double depth = s * (crouch ? Uni(rng, 0.22, 0.32) : Uni(rng, 0.10, 0.22));
  const double pitch = depth * Uni(rng, 0.8, 1.6);     // rad of pelvis pitch
  const double waist = depth * Uni(rng, 0.0, 0.6);     // rad of waist pitch
  const double arms = Uni(rng, 0.3, 1.3) * depth / 0.25;  // rad of shoulder pitch forward
  for (int f = 0; f < plan.frames; ++f) {
    const double w = pulses.At(plan.time(f));
    double* p = plan.pelvis_at(f);
    p[2] -= w * depth;
    p[4] += w * pitch;
    double* row = plan.joints_at(f);
    row[c.waist_pitch] += w * waist;
    ArmPose forward{};
    forward[kShPitch] = -arms;
    forward[kElbow] = -0.5 * arms * (crouch ? 1.0 : 0.5);
    AddArm(c, row, kLeft, forward, w);
    AddArm(c, row, kRight, forward, w);
  }
  return plan;
}

Plan MakeSquat(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeSquatLike(c, rng, s, fps, false);
}
Plan MakeCrouch(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeSquatLike(c, rng, s, fps, true);
}

// Weight shift: the centre of mass moves (slowly, so statics holds) over one foot and back, once or twice.
Plan MakeWeightShift(const Context& c, std::mt19937_64& rng, double s, double fps) {
  const Pulses pulses = SamplePulses(rng, 2.0, 3.0, 0.5, 1.5, 2);  // slow: the ZMP stays on the sole
  Plan plan = NewPlan(c, pulses.duration(), fps);
  plan.balance = true;
  AddStandingSway(c, rng, 0.2, pulses.lead, &plan);
  const int first = Coin(rng) ? kLeft : kRight;
  const bool alternate = Coin(rng);
  std::vector<double> shift(pulses.count), dip(pulses.count);
  for (int k = 0; k < pulses.count; ++k) {
    const int side = alternate && k % 2 ? 1 - first : first;
    shift[k] = s * Uni(rng, 0.6, 0.85) * (c.home[side][1] + c.sole[side][1] - c.com_home[1]);
    dip[k] = Uni(rng, 0.02, 0.05);
  }
  for (int f = 0; f < plan.frames; ++f) {
    int k = 0;
    const double w = pulses.At(plan.time(f), &k);
    double* p = plan.pelvis_at(f);
    p[1] += w * shift[k];
    p[2] -= w * dip[k];
  }
  return plan;
}

// Centre-of-mass path of a linear inverted pendulum, x'' = omega^2 (x - p), whose ZMP follows p (sampled
// every h seconds), from x = p at the first sample to x = p at the last: a two-point boundary value
// problem, stable where integrating forward is not, solved by finite differences (tridiagonal, Thomas).
std::vector<double> PendulumPath(const std::vector<double>& p, double h, double omega) {
  const int n = static_cast<int>(p.size());
  std::vector<double> x(p);
  if (n < 3) return x;
  const double k = omega * omega * h * h, diag = -(2 + k);
  // x[i-1] + diag x[i] + x[i+1] = -k p[i] for the interior i = 1 .. n-2.
  std::vector<double> cp(n, 0.0), dp(n, 0.0);
  for (int i = 1; i <= n - 2; ++i) {
    double rhs = -k * p[i];
    if (i == 1) rhs -= x[0];
    if (i == n - 2) rhs -= x[n - 1];
    const double denom = diag - (i > 1 ? cp[i - 1] : 0.0);
    cp[i] = 1.0 / denom;
    dp[i] = (rhs - (i > 1 ? dp[i - 1] : 0.0)) / denom;
  }
  x[n - 2] = dp[n - 2];
  for (int i = n - 3; i >= 1; --i) x[i] = dp[i] - cp[i] * x[i + 1];
  return x;
}

// Gaits: stepping with double support. Footsteps follow a nominal pelvis path that progresses smoothly;
// the centre of mass follows the inverted pendulum whose ZMP stays on the stance sole and moves across
// during double support, so single support is dynamically balanced (the pelvis carries the correction).
struct Gait {
  double vx = 0, vy = 0, yaw_rate = 0;  // m/s in the heading frame, rad/s, while walking
  double period = 1;                    // s, one full cycle: each foot swings once
  double double_support = 0.15;         // s, both feet down between two swings
  double lift = 0.07;                   // m, swing height of the sole
  double drop = 0.05;                   // m, pelvis lowered while stepping (knees bent)
  double arm_swing = 0.2;               // rad of shoulder pitch
  int first = kLeft;                    // the foot that swings first
  double target_duration = 6;           // s
};

Plan MakeGait(const Context& c, const Gait& g, double fps) {
  const double period = g.period, swing = period / 2 - g.double_support;
  const double t_start = 0.75 * period + 0.4;  // first lift: after the knees bend and the weight shifts
  const double t_after = t_start;              // standing after the last landing
  const double fixed = t_start + t_after + period / 2 + swing;
  // At least 3 cycles and 4 s; about the sampled duration otherwise.
  int cycles = std::max(3, static_cast<int>(std::floor((g.target_duration - fixed) / period)) + 1);
  while (fixed + (cycles - 1) * period < 4) ++cycles;
  const double t_stop = t_start + (cycles - 1) * period + period / 2 + swing;  // last landing
  const double duration = t_stop + t_after;
  Plan plan = NewPlan(c, duration, fps);
  plan.balance = true;

  // Progress of the nominal path: the integral of a speed envelope that is 0 before the first lift and
  // after the last landing (so the first and last steps are shorter), smooth in between.
  const double ramp = std::min(period, (t_stop - t_start) / 2);
  auto speed = [&](double t) { return Smooth((t - t_start) / ramp) * (1 - Smooth((t - (t_stop - ramp)) / ramp)); };
  const double dt = 1e-3;
  const int steps = static_cast<int>(std::ceil(duration / dt)) + 2;
  std::vector<double> progress(steps + 1, 0.0);
  for (int k = 0; k < steps; ++k) progress[k + 1] = progress[k] + 0.5 * dt * (speed(k * dt) + speed((k + 1) * dt));
  auto progress_at = [&](double t) {
    const double x = std::clamp(t / dt, 0.0, static_cast<double>(steps));
    const int i = std::min(static_cast<int>(x), steps - 1);
    return progress[i] + (x - i) * (progress[i + 1] - progress[i]);
  };
  // Nominal path: straight lines (vx, vy from heading 0) or turning in place.
  auto path = [&](double t, double* xy_yaw) {
    const double p = progress_at(t);
    xy_yaw[0] = g.vx * p;
    xy_yaw[1] = g.vy * p;
    xy_yaw[2] = g.yaw_rate * p;
  };
  auto rotate = [](double yaw, const double* v, double* out) {
    out[0] = std::cos(yaw) * v[0] - std::sin(yaw) * v[1];
    out[1] = std::sin(yaw) * v[0] + std::cos(yaw) * v[1];
  };
  std::vector<double> lifts[2];
  for (int k = 0; k < cycles; ++k) {
    lifts[g.first].push_back(t_start + k * period);
    lifts[1 - g.first].push_back(t_start + k * period + period / 2);
  }
  // Each stance phase puts the foot where the nominal path is at the middle of that stance.
  std::vector<std::array<double, 3>> stance[2];
  for (int side = 0; side < 2; ++side) {
    for (int k = 0; k <= cycles; ++k) {
      const double begin = k == 0 ? 0.0 : lifts[side][k - 1] + swing;
      const double end = k == cycles ? duration : lifts[side][k];
      double pose[3], off[2];
      path(std::clamp(0.5 * (begin + end), t_start, t_stop), pose);
      rotate(pose[2], c.home[side], off);
      stance[side].push_back({pose[0] + off[0], pose[1] + off[1], pose[2]});
    }
  }
  // Stance index of a foot at t: its swings completed by then.
  auto stance_of = [&](int side, double t) -> const std::array<double, 3>& {
    int k = 0;
    while (k < cycles && lifts[side][k] + swing <= t) ++k;
    return stance[side][k];
  };
  auto sole = [&](int side, const std::array<double, 3>& foot, double* out) {
    double off[2];
    rotate(foot[2], c.sole[side], off);
    out[0] = foot[0] + off[0];
    out[1] = foot[1] + off[1];
  };
  auto rest = [&](double t, double* out) {  // where the centre of mass sits standing still
    double pose[3], off[2];
    path(t, pose);
    rotate(pose[2], c.com_home, off);
    out[0] = pose[0] + off[0];
    out[1] = pose[1] + off[1];
  };
  // ZMP reference: at the centre of mass standing, on the stance sole in single support, moving across
  // (smoothly) in double support, and back to the middle after the last landing.
  const double shift = 0.5;  // s to move the ZMP onto the first stance foot, and back at the end
  auto lift_of = [&](int i) { return t_start + (i / 2) * period + (i % 2) * period / 2; };  // swings in time order
  auto foot_of = [&](int i) { return i % 2 == 0 ? g.first : 1 - g.first; };
  auto zmp = [&](double t, double* out) {
    const int last = 2 * cycles - 1;
    int j = -1;  // the last swing begun by t
    while (j < last && lift_of(j + 1) <= t) ++j;
    double a[2], b[2];
    if (j < 0) {
      rest(0, a);
      sole(1 - foot_of(0), stance_of(1 - foot_of(0), t), b);
      const double w = Smooth((t - (t_start - shift)) / shift);
      out[0] = a[0] + w * (b[0] - a[0]);
      out[1] = a[1] + w * (b[1] - a[1]);
      return;
    }
    const int sw = foot_of(j), st = 1 - sw;
    sole(st, stance_of(st, t), a);
    if (t < lift_of(j) + swing) {
      out[0] = a[0];
      out[1] = a[1];
      return;
    }
    double w;
    if (j < last) {
      sole(sw, stance_of(sw, t), b);
      w = Smooth((t - (lift_of(j) + swing)) / (lift_of(j + 1) - lift_of(j) - swing));
    } else {
      rest(t_stop, b);
      w = Smooth((t - t_stop) / shift);
    }
    out[0] = a[0] + w * (b[0] - a[0]);
    out[1] = a[1] + w * (b[1] - a[1]);
  };
  const double h = 0.002;
  const int grid = static_cast<int>(std::ceil(duration / h)) + 1;
  std::vector<double> zx(grid), zy(grid);
  for (int i = 0; i < grid; ++i) {
    double z[2];
    zmp(std::min(i * h, duration), z);
    zx[i] = z[0];
    zy[i] = z[1];
  }
  const double omega = std::sqrt(kGravity / (c.com_height - g.drop));
  const std::vector<double> cx = PendulumPath(zx, h, omega), cy = PendulumPath(zy, h, omega);
  auto com_at = [&](double t, double* out) {
    const double x = std::clamp(t / h, 0.0, grid - 1.0);
    const int i = std::min(static_cast<int>(x), grid - 2);
    const double u = x - i;
    // The pendulum starts and ends nearly at rest; the window makes it exactly so (C1 at the ends).
    const double w = Window(t, 0, 0.3, duration, 0.3);
    const double* zmp_path[2] = {zx.data(), zy.data()};
    const double* com_path[2] = {cx.data(), cy.data()};
    for (int k = 0; k < 2; ++k) {
      const double* z = zmp_path[k];
      const double* x_com = com_path[k];
      const double dev = (1 - u) * (x_com[i] - z[i]) + u * (x_com[i + 1] - z[i + 1]);
      out[k] = (1 - u) * z[i] + u * z[i + 1] + w * dev;
    }
  };

  const double t_mid = t_start + swing / 2;  // middle of the first swing
  const double walk_sign = g.vx < 0 ? -1.0 : 1.0;
  const double edge = 0.15;  // fraction of the swing spent lifting straight up (and coming straight down)
  for (int f = 0; f < plan.frames; ++f) {
    const double t = plan.time(f);
    double pose[3], com[2], off[2];
    path(t, pose);
    com_at(t, com);
    rotate(pose[2], c.com_home, off);
    double* p = plan.pelvis_at(f);
    // The balance shift of the solve puts the centre of mass at pelvis + R(yaw) com_home: this pelvis
    // puts it on the pendulum.
    p[0] = com[0] - off[0];
    p[1] = com[1] - off[1];
    p[2] = c.z_stand - g.drop * Window(t, 0, t_start - 0.2, duration, t_after - 0.2);
    p[5] = pose[2];
    for (int side = 0; side < 2; ++side) {
      const int k = static_cast<int>(std::upper_bound(lifts[side].begin(), lifts[side].end(), t) - lifts[side].begin());
      double* foot = plan.foot_at(f, side);
      if (k > 0 && t < lifts[side][k - 1] + swing) {
        const double tau = (t - lifts[side][k - 1]) / swing;
        const double s = Smooth((tau - edge) / (1 - 2 * edge));
        const auto& a = stance[side][k - 1];
        const auto& b = stance[side][k];
        foot[0] = a[0] + s * (b[0] - a[0]);
        foot[1] = a[1] + s * (b[1] - a[1]);
        foot[2] = c.home[side][2] + g.lift * std::pow(std::sin(kPi * tau), 2);
        foot[3] = a[2] + s * (b[2] - a[2]);
      } else {
        const auto& a = stance[side][k];
        foot[0] = a[0];
        foot[1] = a[1];
        foot[2] = c.home[side][2];
        foot[3] = a[2];
      }
    }
    // Arms swing against the legs: the left arm forward (negative pitch) while the right foot is ahead.
    const double arm = g.arm_swing * speed(t) * std::sin(kTwoPi * (t - t_mid) / period) * walk_sign *
                       (g.first == kRight ? 1.0 : -1.0);
    ArmPose swing_delta{};
    swing_delta[kShPitch] = arm;
    double* row = plan.joints_at(f);
    AddArm(c, row, kLeft, swing_delta, -1.0);
    AddArm(c, row, kRight, swing_delta, 1.0);
  }
  return plan;
}

// Parameters every gait samples; speeds are set by the kind.
Gait SampleGait(std::mt19937_64& rng, double s) {
  Gait g;
  g.period = Uni(rng, 0.8, 1.2);
  g.double_support = Uni(rng, 0.2, 0.35) * g.period / 2;
  g.lift = 0.05 + s * Uni(rng, 0.0, 0.04);  // >= 5 cm: the sole clears 1 cm before the foot moves sideways
  g.drop = Uni(rng, 0.03, 0.05);
  g.arm_swing = Uni(rng, 0.0, 0.1);
  g.first = Coin(rng) ? kLeft : kRight;
  g.target_duration = Uni(rng, 4, 10);
  return g;
}

// Shortens the cycle (down to 0.8 s) so one foot travels at most `stride` per swing.
void CapStride(Gait* g, double speed, double stride) {
  if (speed * g->period > stride) g->period = std::max(0.8, stride / speed);
  g->double_support = std::min(g->double_support, 0.35 * g->period / 2);
}

Plan MakeStepInPlace(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeGait(c, SampleGait(rng, s), fps);
}

Plan MakeWalk(const Context& c, std::mt19937_64& rng, double s, double fps, double direction) {
  Gait g = SampleGait(rng, s);
  const double v = s * Uni(rng, 0.2, 0.5);
  g.vx = direction * v;
  g.arm_swing = Uni(rng, 0.1, 0.3) * v / 0.5;
  CapStride(&g, v, direction > 0 ? 0.5 : 0.4);
  return MakeGait(c, g, fps);
}

Plan MakeWalkForward(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeWalk(c, rng, s, fps, 1.0);
}
Plan MakeWalkBackward(const Context& c, std::mt19937_64& rng, double s, double fps) {
  return MakeWalk(c, rng, s, fps, -1.0);
}

Plan MakeWalkSideways(const Context& c, std::mt19937_64& rng, double s, double fps) {
  Gait g = SampleGait(rng, s);
  const double v = s * Uni(rng, 0.2, 0.3);
  g.vy = RandomSign(rng) * v;
  g.first = g.vy > 0 ? kLeft : kRight;  // the leading foot steps out first, the other closes in
  CapStride(&g, v, 0.25);
  return MakeGait(c, g, fps);
}

Plan MakeTurnInPlace(const Context& c, std::mt19937_64& rng, double s, double fps) {
  Gait g = SampleGait(rng, s);
  const double rate = s * Uni(rng, 0.3, 0.7);
  g.yaw_rate = RandomSign(rng) * rate;
  g.first = g.yaw_rate > 0 ? kLeft : kRight;  // the foot on the turning side opens first
  CapStride(&g, rate, 0.7);
  return MakeGait(c, g, fps);
}

using Generator = Plan (*)(const Context&, std::mt19937_64&, double, double);
struct Kind {
  const char* name;
  Generator make;
};

const Kind kKinds[] = {
    {"stand", MakeStand},
    {"arm_raise_one", MakeArmRaiseOne},
    {"arm_raise_both", MakeArmRaiseBoth},
    {"wave", MakeWave},
    {"arm_circles", MakeArmCircles},
    {"reach_one", MakeReachOne},
    {"reach_both", MakeReachBoth},
    {"torso_bend", MakeTorsoBend},
    {"torso_twist", MakeTorsoTwist},
    {"squat", MakeSquat},
    {"crouch", MakeCrouch},
    {"weight_shift", MakeWeightShift},
    {"step_in_place", MakeStepInPlace},
    {"walk_forward", MakeWalkForward},
    {"walk_backward", MakeWalkBackward},
    {"walk_sideways", MakeWalkSideways},
    {"turn_in_place", MakeTurnInPlace},
};
constexpr int kNumKinds = sizeof(kKinds) / sizeof(kKinds[0]);

int KindIndex(const std::string& name) {
  for (int k = 0; k < kNumKinds; ++k)
    if (name == kKinds[k].name) return k;
  throw Error("motion synth: no kind \"" + name + "\"");
}

// A feasible clip of a kind: sampled, solved, and resampled smaller until it is feasible.
MotionClip GenerateFeasible(const Context& c, Solver* solver, int kind, std::mt19937_64& rng, double fps) {
  double scale = 1;
  std::string why;
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt, scale *= kRetryShrink) {
    const Plan plan = kKinds[kind].make(c, rng, scale, fps);
    MotionClip clip;
    if (solver->Solve(plan, &clip, &why)) return clip;
  }
  throw Error(std::string("motion synth: no feasible \"") + kKinds[kind].name + "\" clip after " +
              std::to_string(kMaxAttempts) + " attempts; last: " + why);
}

// ---------------------------------------------------------------------------------------------------
// Infeasible clips.

// Root pose and joints per frame, from the default pose standing still.
MotionClip StandingClip(const Context& c, double duration, double fps) {
  MotionClip clip;
  clip.fps = fps;
  const int n = static_cast<int>(std::lround(duration * fps)) + 1;
  for (int f = 0; f < n; ++f) {
    clip.root_pos.insert(clip.root_pos.end(), {0.0, 0.0, c.z_stand});
    clip.root_quat.insert(clip.root_quat.end(), {1.0, 0.0, 0.0, 0.0});
    clip.joint_pos.insert(clip.joint_pos.end(), c.def.begin(), c.def.end());
  }
  return clip;
}

// Arms and legs oscillating at up to 1 rad amplitude, 5-8 Hz: joint speeds of 30-50 rad/s. The root is
// raised just enough that no frame puts a foot below the floor (the defect is the speed, nothing else).
MotionClip MakeTooFast(const Context& c, std::mt19937_64& rng, double fps) {
  const double duration = Uni(rng, 4, 8);
  MotionClip clip = StandingClip(c, duration, fps);
  const Robot& robot = *c.robot;
  const double freq = Uni(rng, 5, 8);
  std::vector<int> joints;
  for (int side = 0; side < 2; ++side) {
    for (int k : {0, 1, 3, 4}) joints.push_back(c.leg[side][k]);  // hip pitch and roll, knee, ankle pitch
    for (int k : {kShPitch, kShRoll, kElbow}) joints.push_back(c.arm[side][k]);
  }
  std::sort(joints.begin(), joints.end());
  std::vector<double> amp, center, phase;
  for (int i : joints) {
    const double lo = robot.range_low()[i], hi = robot.range_high()[i];
    const double a = std::min(1.0, 0.5 * (hi - lo) - 0.02);
    amp.push_back(a);
    center.push_back(std::clamp(c.def[i], lo + a + 0.01, hi - a - 0.01));
    phase.push_back(Uni(rng, 0, kTwoPi));
  }
  const int n = clip.num_frames(), nj = c.nj;
  DataPtr data = MakeData(c.m);
  mjData* d = data.get();
  double lowest = 1e9;
  for (int f = 0; f < n; ++f) {
    const double t = f / fps;
    const double e = Window(t, 0.5, 0.3, duration - 0.5, 0.3);
    double* row = &clip.joint_pos[static_cast<size_t>(nj) * f];
    for (size_t j = 0; j < joints.size(); ++j) {
      const int i = joints[j];
      row[i] = c.def[i] + e * (center[j] - c.def[i]) + e * amp[j] * std::sin(kTwoPi * freq * t + phase[j]);
    }
    SetClipPose(robot, clip, f, d);
    mj_kinematics(c.m, d);
    lowest = std::min(lowest, robot.LowestFootZ(d));
  }
  if (lowest < 0)
    for (int f = 0; f < n; ++f) clip.root_pos[3 * f + 2] -= lowest;
  return clip;
}

// The rigid default pose pivoting 0.8-1.2 rad about an edge of the support polygon (toes, heels or the
// outer edge of a foot) and back, without stepping: the centre of mass far outside the support.
MotionClip MakeLean(const Context& c, std::mt19937_64& rng, double fps) {
  const double lead = Uni(rng, 0.5, 1.0), rise = Uni(rng, 1.0, 2.0), hold = Uni(rng, 1.0, 2.0),
               fall = Uni(rng, 1.0, 2.0), tail = Uni(rng, 0.5, 1.0);
  const double duration = lead + rise + hold + fall + tail;
  const double angle = Uni(rng, 0.8, 1.2);
  const int direction = UniInt(rng, 0, 3);  // forward, backward, left, right
  double axis[3] = {0, 0, 0}, pivot[3] = {0, 0, 0}, sign = 1;
  switch (direction) {
    case 0: axis[1] = 1; pivot[0] = c.toe_x; sign = 1; break;
    case 1: axis[1] = 1; pivot[0] = c.heel_x; sign = -1; break;
    case 2: axis[0] = 1; pivot[1] = c.outer_y[kLeft]; sign = -1; break;
    default: axis[0] = 1; pivot[1] = c.outer_y[kRight]; sign = 1; break;
  }
  MotionClip clip = StandingClip(c, duration, fps);
  for (int f = 0; f < clip.num_frames(); ++f) {
    const double t = f / fps;
    const double theta = sign * angle * Window(t, lead, rise, lead + rise + hold + fall, fall);
    double q[4], rel[3], out[3];
    mju_axisAngle2Quat(q, axis, theta);
    for (int k = 0; k < 3; ++k) rel[k] = clip.root_pos[3 * f + k] - pivot[k];
    mju_rotVecQuat(out, rel, q);
    for (int k = 0; k < 3; ++k) clip.root_pos[3 * f + k] = pivot[k] + out[k];
    std::copy(q, q + 4, &clip.root_quat[4 * f]);
  }
  return clip;
}

// A full turn of the root about its x axis in 1-2 s (a cartwheel), high enough that the body clears the
// floor: rising 0.3-0.5 m before, coming back down after.
MotionClip MakeFlip(const Context& c, std::mt19937_64& rng, double fps) {
  const double lead = Uni(rng, 1.0, 2.0), lift = 0.5, spin = Uni(rng, 1.0, 2.0), tail = Uni(rng, 1.0, 2.0);
  const double height = Uni(rng, 0.3, 0.5), sign = RandomSign(rng);
  const double duration = lead + 2 * lift + spin + tail;
  MotionClip clip = StandingClip(c, duration, fps);
  for (int f = 0; f < clip.num_frames(); ++f) {
    const double t = f / fps;
    clip.root_pos[3 * f + 2] += height * Window(t, lead, lift, lead + 2 * lift + spin, lift);
    const double theta = sign * kTwoPi * Smooth((t - lead - lift) / spin);
    // Continuous in w (it ends at -1, the same rotation as +1): no jump in the stored quaternion.
    clip.root_quat[4 * f] = std::cos(theta / 2);
    clip.root_quat[4 * f + 1] = std::sin(theta / 2);
  }
  return clip;
}

// ---------------------------------------------------------------------------------------------------

std::string Numbered(const std::string& base, int i) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "_%03d", i);
  return base + buf;
}

}  // namespace

std::vector<std::string> SynthKinds() {
  std::vector<std::string> names;
  for (const Kind& k : kKinds) names.push_back(k.name);
  return names;
}

MotionDataset SynthesizeDataset(const Robot& robot, const SynthOptions& options) {
  for (const std::string& name : options.kinds) KindIndex(name);  // unknown kinds are an error up front
  if (!(options.fps > 0)) throw Error("motion synth: fps must be > 0, got " + std::to_string(options.fps));
  if (options.clips_per_kind < 0 || options.infeasible_per_kind < 0)
    throw Error("motion synth: clips_per_kind and infeasible_per_kind must be >= 0");
  if (!(options.test_fraction >= 0 && options.test_fraction <= 1))
    throw Error("motion synth: test_fraction must be in [0, 1], got " + std::to_string(options.test_fraction));
  const Context c = MakeContext(robot);
  Solver solver(c);
  MotionDataset dataset;
  dataset.robot = robot.config().name;
  dataset.joint_names = robot.config().joint_names;

  // Held-out clips: every 1/test_fraction-th clip in kind order, so they spread over the kinds
  // (with 4 clips per kind and 0.25: the last clip of each kind).
  int counter = 0;
  auto is_test = [&](int g) {
    return std::floor((g + 1) * options.test_fraction + 1e-9) > std::floor(g * options.test_fraction + 1e-9);
  };
  for (int k = 0; k < kNumKinds; ++k) {
    if (!options.kinds.empty() &&
        std::find(options.kinds.begin(), options.kinds.end(), kKinds[k].name) == options.kinds.end())
      continue;
    for (int i = 0; i < options.clips_per_kind; ++i) {
      std::mt19937_64 rng = ClipRng(options.seed, k, i);
      MotionClip clip = GenerateFeasible(c, &solver, k, rng, options.fps);
      clip.name = Numbered(kKinds[k].name, i);
      clip.source = std::string("synth:") + kKinds[k].name;
      clip.tags = {kKinds[k].name};
      clip.label = kLabelFeasible;
      clip.split = is_test(counter++) ? "test" : "train";
      dataset.clips.push_back(std::move(clip));
    }
  }

  if (options.infeasible) {
    const char* defects[] = {"levitation", "too_fast", "lean", "flip", "teleport"};
    // Normal clips the levitation and teleport defects are applied to.
    const char* lifted_bases[] = {"stand", "arm_raise_both", "wave",        "reach_one",
                                  "squat", "step_in_place",  "walk_forward"};
    const char* jump_bases[] = {"stand", "arm_raise_one", "arm_raise_both", "wave", "arm_circles", "torso_twist"};
    for (int k = 0; k < 5; ++k) {
      const std::string defect = defects[k];
      for (int i = 0; i < options.infeasible_per_kind; ++i) {
        std::mt19937_64 rng = ClipRng(options.seed, 1000 + k, i);
        MotionClip clip;
        if (defect == "levitation") {
          const int base = KindIndex(lifted_bases[UniInt(rng, 0, 6)]);
          clip = GenerateFeasible(c, &solver, base, rng, options.fps);
          const double height = Uni(rng, 0.3, 0.5);
          for (int f = 0; f < clip.num_frames(); ++f) clip.root_pos[3 * f + 2] += height;
        } else if (defect == "too_fast") {
          clip = MakeTooFast(c, rng, options.fps);
        } else if (defect == "lean") {
          clip = MakeLean(c, rng, options.fps);
        } else if (defect == "flip") {
          clip = MakeFlip(c, rng, options.fps);
        } else {
          const int base = KindIndex(jump_bases[UniInt(rng, 0, 5)]);
          clip = GenerateFeasible(c, &solver, base, rng, options.fps);
          const int n = clip.num_frames();
          const int at = UniInt(rng, static_cast<int>(0.35 * n), static_cast<int>(0.65 * n));
          const double length = Uni(rng, 0.5, 1.0), heading = Uni(rng, 0, kTwoPi);
          for (int f = at; f < n; ++f) {
            clip.root_pos[3 * f] += length * std::cos(heading);
            clip.root_pos[3 * f + 1] += length * std::sin(heading);
          }
        }
        clip.fps = options.fps;
        clip.name = Numbered("infeasible_" + defect, i);
        clip.source = "synth:infeasible_" + defect;
        clip.tags = {defect};
        clip.label = kLabelInfeasible;
        clip.split = "train";
        dataset.clips.push_back(std::move(clip));
      }
    }
  }
  return dataset;
}

}  // namespace mimicpool
