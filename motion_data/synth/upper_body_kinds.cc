// motion synth: the kinds without steps (stand, arms, reach, torso, squat, crouch, weight shift).
#include "motion_data/synth/synth_internal.h"

namespace mimicpool {
namespace synth {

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
    const double osc =
        Window(u, pulses.rise, 0.4, pulses.rise + pulses.hold, 0.4) * std::sin(kTwoPi * freq * (u - pulses.rise));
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
  const double pitch = depth * Uni(rng, 0.8, 1.6);        // rad of pelvis pitch
  const double waist = depth * Uni(rng, 0.0, 0.6);        // rad of waist pitch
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

}  // namespace synth
}  // namespace mimicpool
