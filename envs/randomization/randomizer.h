// Domain randomisation: terms with a switch and a range, sampled per env at reset (pushes on their
// own intervals), written only into the env's own mjModel copy and PD gains. Knows model fields, not
// tasks. Every sampled value is kept in DrSample so the teacher can observe it.
#pragma once

#include <random>
#include <string>
#include <vector>

#include "envs/common/config.h"
#include "envs/common/linear_schedule.h"
#include "envs/robot/pd_controller.h"
#include "envs/robot/robot.h"
#include "envs/robot/robot_sim.h"

namespace mimicpool {

struct RangeTerm {
  bool enabled = false;
  double low = 0, high = 0;
};

struct DrConfig {
  RangeTerm friction{false, 0.1, 2.0};    // sliding friction coefficient of every geom (MuJoCo takes the max of a pair)
  RangeTerm base_mass{false, -3.0, 3.0};  // kg added to the root body
  RangeTerm link_mass{false, 0.7, 1.3};   // multiplier of every other body's mass and inertia
  RangeTerm base_com{false, -0.1, 0.1};   // m, offset of the root's centre of mass (each axis)
  RangeTerm kp{false, 0.75, 1.25};        // multiplier per joint
  RangeTerm kd{false, 0.75, 1.25};        // multiplier per joint
  RangeTerm motor_strength{false, 0.8, 1.2};   // multiplier of the torque limit and PD torque, per joint
  RangeTerm gravity{false, -0.1, 0.1};         // m/s^2 added to each gravity component
  RangeTerm torque_noise{false, 0.0, 0.1};     // high: fraction of the torque limit, uniform +-, per step
  RangeTerm control_delay{false, 0.02, 0.06};  // s, per env, rounded to substeps
  // The feet's contact geometry, per episode: the modelled box, or the capsules or the spheres the MJCF
  // also carries on each foot (disabled there: geoms named <foot geom>_capsule_N / _sphere_N), drawn with
  // equal odds; `range` is their radius (m), drawn per episode, the sole kept at the box's. Other G1 models
  // touch the floor through capsules (mjlab) or small spheres (Unitree's). Not observed; `scale` leaves it.
  RangeTerm foot_geometry{false, 0.005, 0.02};
  // Base pushes: a velocity change of up to `max` m/s (x, y), every [interval.low, interval.high] s.
  RangeTerm push_interval{false, 4.0, 5.0};
  double push_max_velocity = 0.5;
  // End-effector pushes: a force of [force.low, force.high] N in a random direction on each hand, held for
  // [duration.low, duration.high] s, starting every [interval.low, interval.high] s.
  RangeTerm hand_push_interval{false, 2.0, 4.0};
  RangeTerm hand_push_force{false, 0.0, 20.0};
  RangeTerm hand_push_duration{false, 1.0, 3.0};
  std::vector<std::string> hand_bodies;  // empty: the robot's hands (robot.hands)
  // A curriculum: the share of every drawn deviation from nominal that is applied, by the env's training
  // steps (`scale = [START, END, FROM_STEP, TO_STEP]`; evaluation takes END). Nominal: friction 1, masses and
  // gains as modelled, no CoM offset, gravity, delay or torque noise; pushes scale their velocity and force.
  LinearSchedule scale{1.0, 1.0, 0, 0};
  bool scheduled() const { return scale.start != 1.0 || scale.end != 1.0; }

  // Every term off (evaluation without randomisation).
  void DisableAll();
  // Whether an enabled term writes model fields (DrTerms()), so that each env needs its own mjModel copy.
  bool ModifiesModel() const;
};

// The randomisation terms, each once: its `[domain_randomization.<key>]` (enabled, range) and whether it
// writes model fields. The episode terms are drawn at every reset (Randomizer::Sample), the pushes on their
// own intervals (StepPushes), the torque noise every control step (by the task). Motor strength widens the actuators' ctrlrange (else MuJoCo would clip a
// stronger motor back to the nominal limit); Kd lives in the model's joint damping when the PD damping is
// implicit. The draws themselves are Randomizer::Sample's, in a fixed order (the random stream of a config
// does not depend on which terms are on).
struct DrTermInfo {
  const char* key;
  RangeTerm DrConfig::*term;
  bool writes_model;
};
const std::vector<DrTermInfo>& DrTerms();

DrConfig ParseDrConfig(const ConfigSection& section);

// The robot simulation an env needs under `dr`: its own model copy where a term writes model fields, an
// action history as long as the longest control delay; actions clipped to +-action_clip (policy units).
RobotSimOptions SimOptionsFor(const DrConfig& dr, double action_clip,
                              const std::vector<std::string>& fixed_joints = {});

// The values drawn for one env (nominal when a term is off).
struct DrSample {
  double friction = 1.0, base_mass = 0.0, link_mass = 1.0;
  double base_com[3] = {0, 0, 0};
  double gravity[3] = {0, 0, 0};
  std::vector<double> kp_scale, kd_scale, strength;  // per joint
  int delay_substeps = 0;
  int foot_variant = 0;      // 0 box, 1 capsules, 2 spheres (foot_geometry)
  double foot_radius = 0;    // m, of the capsules or spheres
};

// Observed DR parameters (privileged): friction, base mass, link mass, CoM (3), gravity (3), delay (s),
// mean Kp scale, mean Kd scale, motor strength per joint.
int DrObservationDim(int num_joints);
void WriteDrObservation(const DrSample& s, double substep_dt, float* out);

// Push state of one env (interval terms: base velocity kicks and end-effector forces). Persists across
// episodes, so a push due on a reset step is not lost.
struct PushState {
  int base_countdown = 0;                 // control steps to the next base push
  int hand_countdown = 0, hand_left = 0;  // steps to the next hand push; steps the current one still acts
  std::vector<double> hand_force;         // N, 3 per hand body
  bool hand_active() const { return hand_left > 0; }
};

class StateArchive;
// Exact resume of a sample and a push state (a loaded sample is re-applied with Randomizer::Apply). The foot
// geometry is kept only where its term is on (`foot_geometry`), so earlier checkpoints still load.
void SerializeDrSample(StateArchive& ar, DrSample& s, bool foot_geometry = false);
void SerializePushState(StateArchive& ar, PushState& p);

class Randomizer {
 public:
  Randomizer(const DrConfig& config, const Robot& robot);
  const DrConfig& config() const { return config_; }
  // Draws a new sample for one env, `share` of each drawn deviation from nominal applied (DrConfig::scale;
  // the same draws at any share, so the random stream does not depend on it).
  DrSample Sample(std::mt19937_64& rng, double share = 1.0) const;
  // Writes the sample into `model` (the env's own copy; nullptr when no model term is on) and `gains`.
  void Apply(const DrSample& s, mjModel* model, PdGains* gains) const;
  // Sizes `p` and draws the first push times (per env, so that pushes do not hit every env on one step).
  void InitPushes(std::mt19937_64& rng, double control_dt, PushState* p) const;
  // Before a control step: a base push due now changes the root velocity (qvel[root_dof], [root_dof + 1]);
  // a hand push due now draws its force and duration, both kicks and forces scaled by `share`. Then the hand
  // forces are applied (ApplyHandForces).
  void StepPushes(std::mt19937_64& rng, double control_dt, int root_dof, mjData* d, PushState* p,
                  double share = 1.0) const;
  // Writes the active hand forces (or zeros) into d->xfrc_applied.
  void ApplyHandForces(const PushState& p, mjData* d) const;
  // After the control step's physics.
  static void EndPushStep(PushState* p) {
    if (p->hand_left > 0) --p->hand_left;
  }
  // Hand bodies (ids) for end-effector pushes.
  const std::vector<int>& hand_bodies() const { return hand_bodies_; }

 private:
  DrConfig config_;
  const Robot& robot_;
  std::vector<int> hand_bodies_, friction_geoms_;
  // Per foot variant (box, capsules, spheres): its geoms on both feet; the sole height of each (m, geom frame
  // of the foot body: the nominal pos z minus the nominal radius) for the radius draw.
  std::vector<int> foot_variant_geoms_[3];
  std::vector<double> foot_sole_z_[3];
};

}  // namespace mimicpool
