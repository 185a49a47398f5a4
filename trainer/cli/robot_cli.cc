#include "trainer/cli/robot_cli.h"

#include <cstdio>
#include <memory>
#include <string>

#include "envs/common/threads.h"
#include "envs/robot/physics_bench.h"
#include "envs/robot/robot.h"
#include "envs/robot/robot_checks.h"

namespace mimicpool {
namespace {

std::shared_ptr<const Robot> LoadRobot(const RobotOptions& o) { return o.Load(); }

// Largest stack use over one second of standing: shows how much of <size nstack> is needed.
int MaxStackUse(const Robot& robot) {
  DataPtr d = MakeData(robot.model());
  PlaceOnFloor(robot, d.get());
  const int steps = static_cast<int>(1.0 / robot.config().timestep);
  for (int s = 0; s < steps; ++s) mj_step(robot.model(), d.get());
  return d->maxuse_stack;
}

int RunInfo(const RobotOptions& o) {
  auto robot = LoadRobot(o);
  const mjModel* m = robot->model();
  const RobotConfig& c = robot->config();
  std::printf("robot %s  (%s)\n", c.name.c_str(), c.mjcf_path.c_str());
  std::printf("nq %d  nv %d  nu %d  bodies %d (%d under the world)  geoms %d  sites %d\n", m->nq, m->nv, m->nu,
              m->nbody, m->nbody - 1, m->ngeom, m->nsite);
  std::printf("total mass %.3f kg\n", robot->total_mass());
  std::printf("physics dt %.4f s x %d substeps = control period %.3f s (%.0f Hz), PD damping %s\n", c.timestep,
              c.decimation, c.control_dt(), 1.0 / c.control_dt(), kPdDampingNames.Name(c.damping));
  const int stack_used = MaxStackUse(*robot);
  std::printf("memory per mjData %.1f KB (buffer %.1f KB, stack %.1f KB; %.1f KB of stack used in 1 s standing)\n",
              DataBytes(m) / 1024.0, m->nbuffer / 1024.0, m->nstack * sizeof(mjtNum) / 1024.0,
              stack_used * sizeof(mjtNum) / 1024.0);
  std::printf("\nbodies:");
  for (int b = 1; b < m->nbody; ++b) std::printf("%s %s", b % 6 == 1 ? "\n " : "", mj_id2name(m, mjOBJ_BODY, b));
  std::printf("\n\n%-3s %-28s %9s %9s %8s %7s %6s %8s\n", "#", "joint", "low", "high", "default", "kp", "kd",
              "tau_max");
  for (int i = 0; i < robot->num_joints(); ++i)
    std::printf("%-3d %-28s %9.4f %9.4f %8.3f %7.1f %6.2f %8.1f\n", i, c.joint_names[i].c_str(), robot->range_low()[i],
                robot->range_high()[i], c.default_pose[i], c.kp[i], c.kd[i], c.torque_limit[i]);
  std::printf("\nkey points:");
  for (const auto& p : robot->key_points()) std::printf(" %s(%s)", p.name.c_str(), p.is_site ? "site" : "body");
  std::printf("\nfeet:");
  for (const auto& f : c.feet) std::printf(" %s", f.c_str());
  std::printf("\ntorso (contact ends an episode): %s   imu site: %s\n", c.torso_body.c_str(), c.imu_site.c_str());
  return 0;
}

int RunHold(const RobotOptions& o) {
  auto robot = LoadRobot(o);
  const RobotConfig& c = robot->config();
  std::printf("check 1: pelvis held in the air, every joint started 0.3 rad from the default pose\n");
  std::printf("         dt %.4f s, %d substeps per control step, PD damping %s\n\n", c.timestep, c.decimation,
              kPdDampingNames.Name(c.damping));
  const HoldResult h = RunFixedBaseHold(*robot);
  std::printf("%-28s %10s %12s %14s\n", "joint", "settle [s]", "err@1s [rad]", "max 1-2s [rad]");
  for (const auto& j : h.joints) {
    char settle[16];
    if (j.settle_time >= 0)
      std::snprintf(settle, sizeof settle, "%.3f", j.settle_time);
    else
      std::snprintf(settle, sizeof settle, "never");
    std::printf("%-28s %10s %12.4f %14.4f%s\n", j.name.c_str(), settle, j.error_at_1s, j.max_error_late,
                j.max_error_late >= h.tolerance ? "  FAIL" : "");
  }
  std::printf("\ncost: %.3f ms of wall time per control step (one thread)\n", h.wall_ms_per_policy_step);
  std::printf("check 1 %s: every joint within %.2f rad of its target from 1 s on: %s\n\n",
              h.passed ? "PASSED" : "FAILED", h.tolerance, h.passed ? "yes" : "no");

  std::printf("check 2 (informational): standing on the floor from the default pose under joint PD alone\n");
  const StandResult s = RunStanding(*robot);
  std::printf("%8s %10s %10s %10s\n", "t [s]", "height [m]", "drift [m]", "tilt [rad]");
  for (const auto& p : s.samples) std::printf("%8.2f %10.3f %10.3f %10.3f\n", p.time, p.height, p.drift, p.tilt);
  if (s.fell)
    std::printf("fell after %.2f s (expected: joint PD cannot balance a humanoid; that is the policy's job)\n",
                s.time_up);
  else
    std::printf("stayed up for the whole %.1f s\n", s.time_up);
  if (!h.passed) std::fprintf(stderr, "mimicpool robot hold: check 1 failed (see the table above)\n");
  return h.passed ? 0 : 1;
}

struct BenchOptions {
  RobotOptions robot;
  int threads = 0;
  double seconds = 2.0;
  std::string compare;
};

void PrintBench(const char* label, const std::vector<PhysicsBenchRow>& rows) {
  for (const auto& r : rows)
    std::printf("| %-22s | %7d | %12.0f | %10.0f | %10.2f |\n", label, r.threads, r.steps_per_second,
                r.steps_per_second / r.threads, r.efficiency);
}

int RunBenchPhysics(const BenchOptions& o) {
  const int threads = o.threads > 0 ? o.threads : ConfiguredThreads();
  auto robot = LoadRobot(o.robot);
  std::printf("raw mj_step throughput, robot standing under PD (pelvis held), dt %.4f s, one mjData per thread\n\n",
              robot->config().timestep);
  std::printf("| %-22s | %7s | %12s | %10s | %10s |\n", "model", "threads", "steps/s", "per thread", "efficiency");
  std::printf("|%s|%s|%s|%s|%s|\n", std::string(24, '-').c_str(), std::string(9, '-').c_str(),
              std::string(14, '-').c_str(), std::string(12, '-').c_str(), std::string(12, '-').c_str());
  const auto ours = BenchPhysics(*robot, threads, o.seconds);
  PrintBench("this model", ours);
  if (!o.compare.empty()) {
    auto other = Robot::Load(LoadRobotConfig(o.compare, o.robot.overrides));
    const auto theirs = BenchPhysics(*other, threads, o.seconds);
    PrintBench("--compare model", theirs);
    std::printf("\nthis model / compared model, 1 thread: %.2fx\n",
                ours[0].steps_per_second / theirs[0].steps_per_second);
  }
  return 0;
}

}  // namespace

void RobotOptions::Add(CLI::App* cmd) {
  cmd->add_option("--robot", config, "robot config file (TOML)")->capture_default_str();
  cmd->add_option("--set", overrides, "override a config value, e.g. --set physics.timestep=0.005 (repeatable)");
}

std::shared_ptr<const Robot> RobotOptions::Load() const { return Robot::Load(LoadRobotConfig(config, overrides)); }

void AddRobotCommands(CLI::App& app, CLI::App& bench, Commands& commands) {
  CLI::App* robot = app.add_subcommand("robot", "inspect and check the robot model");
  robot->require_subcommand(1);

  auto info_opts = std::make_shared<RobotOptions>();
  CLI::App* info = robot->add_subcommand("info", "model sizes, joints with ranges, gains and limits, mass, memory");
  info_opts->Add(info);
  commands.push_back({info, [info_opts] { return RunInfo(*info_opts); }});

  auto hold_opts = std::make_shared<RobotOptions>();
  CLI::App* hold = robot->add_subcommand("hold", "check the model, gains and control settings together");
  hold_opts->Add(hold);
  commands.push_back({hold, [hold_opts] { return RunHold(*hold_opts); }});

  auto bench_opts = std::make_shared<BenchOptions>();
  CLI::App* phys = bench.add_subcommand("physics", "raw mj_step throughput on 1..N threads");
  bench_opts->robot.Add(phys);
  phys->add_option("--threads", bench_opts->threads, "largest thread count (default: --threads of mimicpool)");
  phys->add_option("--seconds", bench_opts->seconds, "wall time per measurement")->capture_default_str();
  phys->add_option("--compare", bench_opts->compare,
                   "robot config of another model, measured in the same run (e.g. configs/robots/g1_reference.toml)");
  commands.push_back({phys, [bench_opts] { return RunBenchPhysics(*bench_opts); }});
}

}  // namespace mimicpool
