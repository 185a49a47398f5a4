// Internals of `mimicpool motion synth` shared by its files (motion_data/synth/): constants, random draws,
// smooth profiles, the robot as the generators see it (Context), plans, the leg solver and the kinds.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "envs/common/error.h"
#include "envs/common/random.h"
#include "envs/common/seed.h"
#include "envs/mujoco/quat.h"
#include "envs/robot/robot_checks.h"
#include "motion_data/motion_library.h"

namespace mimicpool {
namespace synth {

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

// One stream per (seed, group, index): a clip does not change when other clips are added or retried.
inline std::mt19937_64 ClipRng(uint64_t seed, uint64_t group, uint64_t index) {
  // MixSeed(x, 0) is SplitMix64 of x.
  return std::mt19937_64(MixSeed(MixSeed(MixSeed(seed, 0) ^ group, 0) ^ index, 0));
}

inline double Uni(std::mt19937_64& rng, double lo, double hi) { return UniformRange(rng, lo, hi); }
inline int UniInt(std::mt19937_64& rng, int lo, int hi) {  // inclusive
  return std::min(hi, lo + static_cast<int>(Uniform01(rng) * (hi - lo + 1)));
}
inline bool Coin(std::mt19937_64& rng) { return Uniform01(rng) < 0.5; }
inline double RandomSign(std::mt19937_64& rng) { return Coin(rng) ? 1.0 : -1.0; }

// ---------------------------------------------------------------------------------------------------
// Smooth profiles.

// 0 -> 1 on [0, 1] with zero velocity and acceleration at both ends (quintic smootherstep), clamped.
inline double Smooth(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * x * (x * (6 * x - 15) + 10);
}

// 0 before t0, rising to 1 over `rise`, 1 until t1 - fall, back to 0 at t1.
inline double Window(double t, double t0, double rise, double t1, double fall) {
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
                    int max_count);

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
  std::vector<double> def;      // default pose
  double z_stand = 0;           // pelvis height in the default pose with the soles on the floor
  int foot_body[2] = {-1, -1};  // [kLeft], [kRight]
  std::vector<int> foot_geoms[2];
  double home[2][3] = {};       // foot body origins there (the pelvis at x = y = 0)
  double foot_quat[2][4] = {};  // and their orientations (flat)
  double com_home[2] = {};      // whole-body centre of mass there (x, y)
  double com_height = 0;        // and its height
  double sole[2][2] = {};       // centre of each sole relative to its foot body origin (x, y, foot frame)
  double toe_x = 0, heel_x = 0, outer_y[2] = {};  // support-polygon edges (pivots of the "lean" defect)
  std::array<int, 6> leg[2] = {};                 // joint indices of each leg, hip to ankle
  std::vector<bool> is_leg;
  int waist_yaw = -1, waist_roll = -1, waist_pitch = -1;
  std::array<int, kArmJoints> arm[2] = {};
};

Context MakeContext(const Robot& robot);
double ArmSign(int side, int k);
ArmPose DefaultArm(const Context& c);
// row += w * delta on one arm (delta in the left arm's convention).
void AddArm(const Context& c, double* row, int side, const ArmPose& delta, double w);
ArmPose Sub(const ArmPose& a, const ArmPose& b);
ArmPose Scaled(const ArmPose& a, double s);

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
Plan NewPlan(const Context& c, double duration, double fps);
void YawQuat(double yaw, double* q);
// Quaternion of yaw (z), then pitch (y), then roll (x) (intrinsic ZYX, as quat::ToRollPitchYaw).
void RpyQuat(double roll, double pitch, double yaw, double* q);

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
  void SolveLegs(const double* targets, double* pos_err, double* rot_err);

  // Solves every frame of the plan into *clip. False (with the reason) when the IK does not converge or
  // the result is not plausible: the caller resamples with smaller amplitudes.
  bool Solve(const Plan& plan, MotionClip* clip, std::string* why);
};

// The feasible kinds (upper_body_kinds.cc, gait_kinds.cc): each samples its parameters from rng (amplitudes
// times `s`, the retry scale) and returns a plan at `fps`.
Plan MakeStand(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeArmRaiseOne(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeArmRaiseBoth(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeWave(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeArmCircles(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeReachOne(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeReachBoth(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeTorsoBend(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeTorsoTwist(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeSquat(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeCrouch(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeWeightShift(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeStepInPlace(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeWalkForward(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeWalkBackward(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeWalkSideways(const Context& c, std::mt19937_64& rng, double s, double fps);
Plan MakeTurnInPlace(const Context& c, std::mt19937_64& rng, double s, double fps);

}  // namespace synth
}  // namespace mimicpool
