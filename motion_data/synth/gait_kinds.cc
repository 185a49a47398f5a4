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

namespace {

// When each part of a gait clip happens, and where the feet go.
struct GaitSchedule {
  double period = 1, swing = 0;  // s: a full cycle; one swing (half a cycle less the double support)
  double t_start = 0;            // s, first lift
  double t_after = 0;            // s of standing after the last landing
  double t_stop = 0;             // s, last landing
  double duration = 0;           // s
  int cycles = 0;
  // Progress of the nominal path, sampled every dt (IntegrateProgress); ramp: rise and fall of its speed.
  double ramp = 0, dt = 1e-3;
  int steps = 0;
  std::vector<double> progress;
  // Lift times of each foot, and each stance (x, y, yaw): before the first swing, between two, after the last.
  std::vector<double> lifts[2];
  std::vector<std::array<double, 3>> stance[2];
};

// The timing of the steps: at least 3 cycles and 4 s; about the sampled duration otherwise.
GaitSchedule ScheduleGait(const Gait& g) {
  const double period = g.period, swing = period / 2 - g.double_support;
  const double t_start = 0.75 * period + 0.4;  // first lift: after the knees bend and the weight shifts
  const double t_after = t_start;              // standing after the last landing
  const double fixed = t_start + t_after + period / 2 + swing;
  int cycles = std::max(3, static_cast<int>(std::floor((g.target_duration - fixed) / period)) + 1);
  while (fixed + (cycles - 1) * period < 4) ++cycles;
  GaitSchedule sc;
  sc.period = period;
  sc.swing = swing;
  sc.t_start = t_start;
  sc.t_after = t_after;
  sc.cycles = cycles;
  sc.t_stop = t_start + (cycles - 1) * period + period / 2 + swing;
  sc.duration = sc.t_stop + t_after;
  return sc;
}

// Speed envelope of the nominal path: 0 before the first lift and after the last landing (so the first
// and last steps are shorter), smooth in between.
double Speed(const GaitSchedule& sc, double t) {
  return Smooth((t - sc.t_start) / sc.ramp) * (1 - Smooth((t - (sc.t_stop - sc.ramp)) / sc.ramp));
}

// Progress of the nominal path: the integral of Speed (trapezoids).
void IntegrateProgress(GaitSchedule* sc) {
  sc->ramp = std::min(sc->period, (sc->t_stop - sc->t_start) / 2);
  sc->steps = static_cast<int>(std::ceil(sc->duration / sc->dt)) + 2;
  sc->progress.assign(sc->steps + 1, 0.0);
  for (int k = 0; k < sc->steps; ++k)
    sc->progress[k + 1] = sc->progress[k] + 0.5 * sc->dt * (Speed(*sc, k * sc->dt) + Speed(*sc, (k + 1) * sc->dt));
}

// Progress at t, linear between the samples.
double ProgressAt(const GaitSchedule& sc, double t) {
  const double x = std::clamp(t / sc.dt, 0.0, static_cast<double>(sc.steps));
  const int i = std::min(static_cast<int>(x), sc.steps - 1);
  return sc.progress[i] + (x - i) * (sc.progress[i + 1] - sc.progress[i]);
}

// Nominal path: straight lines (vx, vy from heading 0) or turning in place.
void PathAt(const Gait& g, const GaitSchedule& sc, double t, double* xy_yaw) {
  const double p = ProgressAt(sc, t);
  xy_yaw[0] = g.vx * p;
  xy_yaw[1] = g.vy * p;
  xy_yaw[2] = g.yaw_rate * p;
}

// out = R(yaw) v in the horizontal plane.
void Rotate(double yaw, const double* v, double* out) {
  out[0] = std::cos(yaw) * v[0] - std::sin(yaw) * v[1];
  out[1] = std::sin(yaw) * v[0] + std::cos(yaw) * v[1];
}

// Lifts alternate between the feet, half a cycle apart. Each stance phase puts the foot where the nominal
// path is at the middle of that stance.
void PlaceFootsteps(const Context& c, const Gait& g, GaitSchedule* sc) {
  for (int k = 0; k < sc->cycles; ++k) {
    sc->lifts[g.first].push_back(sc->t_start + k * sc->period);
    sc->lifts[1 - g.first].push_back(sc->t_start + k * sc->period + sc->period / 2);
  }
  for (int side = 0; side < 2; ++side) {
    for (int k = 0; k <= sc->cycles; ++k) {
      const double begin = k == 0 ? 0.0 : sc->lifts[side][k - 1] + sc->swing;
      const double end = k == sc->cycles ? sc->duration : sc->lifts[side][k];
      double pose[3], off[2];
      PathAt(g, *sc, std::clamp(0.5 * (begin + end), sc->t_start, sc->t_stop), pose);
      Rotate(pose[2], c.home[side], off);
      sc->stance[side].push_back({pose[0] + off[0], pose[1] + off[1], pose[2]});
    }
  }
}

// Stance of a foot at t: the one after its swings completed by then.
const std::array<double, 3>& StanceOf(const GaitSchedule& sc, int side, double t) {
  int k = 0;
  while (k < sc.cycles && sc.lifts[side][k] + sc.swing <= t) ++k;
  return sc.stance[side][k];
}

// Centre of the sole of a foot standing at `foot`.
void SoleAt(const Context& c, int side, const std::array<double, 3>& foot, double* out) {
  double off[2];
  Rotate(foot[2], c.sole[side], off);
  out[0] = foot[0] + off[0];
  out[1] = foot[1] + off[1];
}

// Where the centre of mass sits standing still at t.
void RestAt(const Context& c, const Gait& g, const GaitSchedule& sc, double t, double* out) {
  double pose[3], off[2];
  PathAt(g, sc, t, pose);
  Rotate(pose[2], c.com_home, off);
  out[0] = pose[0] + off[0];
  out[1] = pose[1] + off[1];
}

// The swings in time order: when the i-th begins, and which foot makes it.
double LiftOf(const GaitSchedule& sc, int i) { return sc.t_start + (i / 2) * sc.period + (i % 2) * sc.period / 2; }
int FootOf(const Gait& g, int i) { return i % 2 == 0 ? g.first : 1 - g.first; }

// ZMP reference: at the centre of mass standing, on the stance sole in single support, moving across
// (smoothly) in double support, and back to the middle after the last landing.
void ZmpAt(const Context& c, const Gait& g, const GaitSchedule& sc, double t, double* out) {
  const double shift = 0.5;  // s to move the ZMP onto the first stance foot, and back at the end
  const int last = 2 * sc.cycles - 1;
  int j = -1;  // the last swing begun by t
  while (j < last && LiftOf(sc, j + 1) <= t) ++j;
  double a[2], b[2];
  if (j < 0) {
    RestAt(c, g, sc, 0, a);
    SoleAt(c, 1 - FootOf(g, 0), StanceOf(sc, 1 - FootOf(g, 0), t), b);
    const double w = Smooth((t - (sc.t_start - shift)) / shift);
    out[0] = a[0] + w * (b[0] - a[0]);
    out[1] = a[1] + w * (b[1] - a[1]);
    return;
  }
  const int sw = FootOf(g, j), st = 1 - sw;
  SoleAt(c, st, StanceOf(sc, st, t), a);
  if (t < LiftOf(sc, j) + sc.swing) {
    out[0] = a[0];
    out[1] = a[1];
    return;
  }
  double w;
  if (j < last) {
    SoleAt(c, sw, StanceOf(sc, sw, t), b);
    w = Smooth((t - (LiftOf(sc, j) + sc.swing)) / (LiftOf(sc, j + 1) - LiftOf(sc, j) - sc.swing));
  } else {
    RestAt(c, g, sc, sc.t_stop, b);
    w = Smooth((t - sc.t_stop) / shift);
  }
  out[0] = a[0] + w * (b[0] - a[0]);
  out[1] = a[1] + w * (b[1] - a[1]);
}

// The ZMP reference and the centre of mass of the pendulum over it (x, y), sampled every h.
struct ComPath {
  double h = 0.002;  // s
  int grid = 0;
  std::vector<double> zx, zy, cx, cy;
};

ComPath PlanComPath(const Context& c, const Gait& g, const GaitSchedule& sc) {
  ComPath path;
  path.grid = static_cast<int>(std::ceil(sc.duration / path.h)) + 1;
  path.zx.resize(path.grid);
  path.zy.resize(path.grid);
  for (int i = 0; i < path.grid; ++i) {
    double z[2];
    ZmpAt(c, g, sc, std::min(i * path.h, sc.duration), z);
    path.zx[i] = z[0];
    path.zy[i] = z[1];
  }
  const double omega = std::sqrt(kGravity / (c.com_height - g.drop));
  path.cx = PendulumPath(path.zx, path.h, omega);
  path.cy = PendulumPath(path.zy, path.h, omega);
  return path;
}

// Centre of mass at t, linear between the samples.
void ComAt(const ComPath& path, double duration, double t, double* out) {
  const double x = std::clamp(t / path.h, 0.0, path.grid - 1.0);
  const int i = std::min(static_cast<int>(x), path.grid - 2);
  const double u = x - i;
  // The pendulum starts and ends nearly at rest; the window makes it exactly so (C1 at the ends).
  const double w = Window(t, 0, 0.3, duration, 0.3);
  const double* zmp_path[2] = {path.zx.data(), path.zy.data()};
  const double* com_path[2] = {path.cx.data(), path.cy.data()};
  for (int k = 0; k < 2; ++k) {
    const double* z = zmp_path[k];
    const double* x_com = com_path[k];
    const double dev = (1 - u) * (x_com[i] - z[i]) + u * (x_com[i + 1] - z[i + 1]);
    out[k] = (1 - u) * z[i] + u * z[i + 1] + w * dev;
  }
}

// One foot at t: on its stance, or on the way from one stance to the next.
void PlaceFoot(const Context& c, const Gait& g, const GaitSchedule& sc, int side, double t, double* foot) {
  const double edge = 0.15;  // fraction of the swing spent lifting straight up (and coming straight down)
  const std::vector<double>& lifts = sc.lifts[side];
  const int k = static_cast<int>(std::upper_bound(lifts.begin(), lifts.end(), t) - lifts.begin());
  if (k > 0 && t < lifts[k - 1] + sc.swing) {
    const double tau = (t - lifts[k - 1]) / sc.swing;
    const double s = Smooth((tau - edge) / (1 - 2 * edge));
    const auto& a = sc.stance[side][k - 1];
    const auto& b = sc.stance[side][k];
    foot[0] = a[0] + s * (b[0] - a[0]);
    foot[1] = a[1] + s * (b[1] - a[1]);
    foot[2] = c.home[side][2] + g.lift * std::pow(std::sin(kPi * tau), 2);
    foot[3] = a[2] + s * (b[2] - a[2]);
  } else {
    const auto& a = sc.stance[side][k];
    foot[0] = a[0];
    foot[1] = a[1];
    foot[2] = c.home[side][2];
    foot[3] = a[2];
  }
}

// Every frame of the plan: pelvis, feet and arm swing.
void FillFrames(const Context& c, const Gait& g, const GaitSchedule& sc, const ComPath& pendulum, Plan* plan) {
  const double t_mid = sc.t_start + sc.swing / 2;  // middle of the first swing
  const double walk_sign = g.vx < 0 ? -1.0 : 1.0;
  for (int f = 0; f < plan->frames; ++f) {
    const double t = plan->time(f);
    double pose[3], com[2], off[2];
    PathAt(g, sc, t, pose);
    ComAt(pendulum, sc.duration, t, com);
    Rotate(pose[2], c.com_home, off);
    double* p = plan->pelvis_at(f);
    // The balance shift of the solve puts the centre of mass at pelvis + R(yaw) com_home: this pelvis
    // puts it on the pendulum.
    p[0] = com[0] - off[0];
    p[1] = com[1] - off[1];
    p[2] = c.z_stand - g.drop * Window(t, 0, sc.t_start - 0.2, sc.duration, sc.t_after - 0.2);
    p[5] = pose[2];
    for (int side = 0; side < 2; ++side) PlaceFoot(c, g, sc, side, t, plan->foot_at(f, side));
    // Arms swing against the legs: the left arm forward (negative pitch) while the right foot is ahead.
    const double arm = g.arm_swing * Speed(sc, t) * std::sin(kTwoPi * (t - t_mid) / sc.period) * walk_sign *
                       (g.first == kRight ? 1.0 : -1.0);
    ArmPose swing_delta{};
    swing_delta[kShPitch] = arm;
    double* row = plan->joints_at(f);
    AddArm(c, row, kLeft, swing_delta, -1.0);
    AddArm(c, row, kRight, swing_delta, 1.0);
  }
}

}  // namespace

Plan MakeGait(const Context& c, const Gait& g, double fps) {
  GaitSchedule sc = ScheduleGait(g);
  Plan plan = NewPlan(c, sc.duration, fps);
  plan.balance = true;
  IntegrateProgress(&sc);
  PlaceFootsteps(c, g, &sc);
  const ComPath pendulum = PlanComPath(c, g, sc);
  FillFrames(c, g, sc, pendulum, &plan);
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
