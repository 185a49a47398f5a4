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
// 0.6-0.9 m up: above H2O's 0.5 m criterion, which a robot that tracks the rest from the floor stays under
// for any lift below it), too_fast (arms and legs at 1 rad amplitude, 5-8 Hz), lean (the rigid body pivoting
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
#include "envs/common/random.h"
#include "envs/common/seed.h"
#include "envs/mujoco/quat.h"
#include "envs/robot/robot_checks.h"
#include "motion_data/motion_library.h"
#include "motion_data/synth/synth_internal.h"

namespace mimicpool {

using namespace synth;  // this file is the front of motion_data/synth/

namespace {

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
    case 0:
      axis[1] = 1;
      pivot[0] = c.toe_x;
      sign = 1;
      break;
    case 1:
      axis[1] = 1;
      pivot[0] = c.heel_x;
      sign = -1;
      break;
    case 2:
      axis[0] = 1;
      pivot[1] = c.outer_y[kLeft];
      sign = -1;
      break;
    default:
      axis[0] = 1;
      pivot[1] = c.outer_y[kRight];
      sign = 1;
      break;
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
          const double height = Uni(rng, 0.6, 0.9);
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
