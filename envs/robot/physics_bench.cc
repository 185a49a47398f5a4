#include "envs/robot/physics_bench.h"

#include <atomic>
#include <chrono>
#include <thread>

#include "envs/common/error.h"
#include "envs/robot/pd_controller.h"
#include "envs/robot/robot_checks.h"

namespace mimicpool {
namespace {

// Steps one standing robot `steps` times; returns false on a MuJoCo error.
void RunStanding(const Robot& robot, mjData* d, int steps) {
  const mjModel* m = robot.model();
  const RobotConfig& cfg = robot.config();
  const PdGains gains = NominalGains(cfg);
  const int rq = m->jnt_qposadr[m->body_jntadr[robot.root_body()]];
  const int rv = m->jnt_dofadr[m->body_jntadr[robot.root_body()]];
  double base[7];
  for (int k = 0; k < 7; ++k) base[k] = d->qpos[rq + k];
  std::string err;
  for (int s = 0; s < steps; ++s) {
    ApplyPd(robot, gains, cfg.default_pose.data(), nullptr, d);
    if (!Guarded([&] { mj_step(m, d); }, &err)) throw Error(err);
    for (int k = 0; k < 7; ++k) d->qpos[rq + k] = base[k];
    for (int k = 0; k < 6; ++k) d->qvel[rv + k] = 0;
  }
}

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

double PhysicsStepsPerSecond(const Robot& robot, int steps) {
  DataPtr d = MakeData(robot.model());
  PlaceOnFloor(robot, d.get());
  RunStanding(robot, d.get(), 200);  // warm caches and contacts
  const auto t0 = std::chrono::steady_clock::now();
  RunStanding(robot, d.get(), steps);
  return steps / Seconds(t0);
}

std::vector<PhysicsBenchRow> BenchPhysics(const Robot& robot, int max_threads, double seconds) {
  // Calibrate the step count so each point runs for about `seconds`.
  const double single_rate = PhysicsStepsPerSecond(robot, 2000);
  const int steps = std::max(1000, static_cast<int>(single_rate * seconds));
  std::vector<PhysicsBenchRow> rows;
  double one_thread = 0;
  for (int t = 1; t <= max_threads; ++t) {
    std::vector<DataPtr> datas;
    for (int i = 0; i < t; ++i) {
      datas.push_back(MakeData(robot.model()));
      PlaceOnFloor(robot, datas.back().get());
    }
    std::vector<std::thread> workers;
    std::atomic<int> failures{0};
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < t; ++i)
      workers.emplace_back([&, i] {
        try {
          RunStanding(robot, datas[i].get(), steps);
        } catch (...) {
          ++failures;
        }
      });
    for (auto& w : workers) w.join();
    const double elapsed = Seconds(t0);
    if (failures) throw Error("bench physics: the simulation failed on " + std::to_string(failures.load()) + " thread(s)");
    PhysicsBenchRow row;
    row.threads = t;
    row.steps = steps;
    row.steps_per_second = static_cast<double>(steps) * t / elapsed;
    if (t == 1) one_thread = row.steps_per_second;
    row.efficiency = row.steps_per_second / (t * one_thread);
    rows.push_back(row);
  }
  return rows;
}

}  // namespace mimicpool
