// motion synth: the stepping kinds (step in place, walks, turn) on a linear-inverted-pendulum centre of mass.
#include "motion_data/synth/synth_internal.h"

namespace mimicpool {
namespace synth {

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
    const double arm =
        g.arm_swing * speed(t) * std::sin(kTwoPi * (t - t_mid) / period) * walk_sign * (g.first == kRight ? 1.0 : -1.0);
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

}  // namespace synth
}  // namespace mimicpool
