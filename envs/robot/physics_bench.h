// Raw MuJoCo throughput of a robot model: the ceiling the env pool is measured against.
#pragma once

#include <vector>

#include "envs/robot/robot.h"

namespace mimicpool {

struct PhysicsBenchRow {
  int threads = 1;
  int steps = 0;                // per thread
  double steps_per_second = 0;  // all threads together
  double efficiency = 1;        // steps/s / (threads x steps/s on one thread)
};

// Runs mj_step on `threads` independent mjData (one per thread, shared mjModel), the robot standing on
// the floor under PD towards its default pose with the pelvis held (so it never falls and every step
// has foot contacts), for about `seconds` of wall time per thread count in 1..max_threads.
std::vector<PhysicsBenchRow> BenchPhysics(const Robot& robot, int max_threads, double seconds = 2.0);

// Steps/s of one thread over `steps` steps (used by the table and by the env bench).
double PhysicsStepsPerSecond(const Robot& robot, int steps);

}  // namespace mimicpool
