// The feet between control steps, for the tasks' foot terms: each foot body's horizontal displacement and
// speed, and its air time (reported once, on the step it lands).
#pragma once

#include <cmath>
#include <vector>

#include <mujoco/mujoco.h>

#include "envs/robot/robot.h"

namespace mimicpool {

struct FootMotion {
  std::vector<double> prev_xy;   // per foot: x, y of its body at the last step (m, world); saved by the task
  std::vector<double> air_time;  // per foot: s since it left the floor; saved by the task where it reads it
  // What the last Step measured.
  std::vector<double> dxy;                    // per foot: x, y displacement (m)
  std::vector<double> speed_xy;               // per foot: horizontal speed (m/s)
  std::vector<double> air_time_at_touchdown;  // per foot: the air time that ended this step (s), else 0

  // Every figure zero, for `nf` feet.
  void Size(size_t nf) {
    prev_xy.assign(2 * nf, 0.0);
    air_time.assign(nf, 0.0);
    dxy.assign(2 * nf, 0.0);
    speed_xy.assign(nf, 0.0);
    air_time_at_touchdown.assign(nf, 0.0);
  }
  // The feet where they are now, on the floor for no time.
  void Start(const Robot& robot, const mjData* d) {
    Size(robot.feet().size());
    for (size_t f = 0; f < robot.feet().size(); ++f) {
      prev_xy[2 * f] = d->xpos[3 * robot.feet()[f]];
      prev_xy[2 * f + 1] = d->xpos[3 * robot.feet()[f] + 1];
    }
  }

  // One control step of `dt` s; `contact` per foot (> 0: on the floor).
  void Step(const Robot& robot, const mjData* d, const std::vector<double>& contact, double dt) {
    for (size_t f = 0; f < robot.feet().size(); ++f) {
      const double* p = d->xpos + 3 * robot.feet()[f];
      dxy[2 * f] = p[0] - prev_xy[2 * f];
      dxy[2 * f + 1] = p[1] - prev_xy[2 * f + 1];
      speed_xy[f] = std::hypot(dxy[2 * f], dxy[2 * f + 1]) / dt;
      prev_xy[2 * f] = p[0];
      prev_xy[2 * f + 1] = p[1];
      air_time_at_touchdown[f] = 0;
      if (contact[f] > 0) {
        if (air_time[f] > 0) air_time_at_touchdown[f] = air_time[f];
        air_time[f] = 0;
      } else {
        air_time[f] += dt;
      }
    }
  }
};

}  // namespace mimicpool
