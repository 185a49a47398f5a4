// The G1 motion-tracking task (TWIST's teacher/student setting) as an Env of the generic pool.
#pragma once

#include <array>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "envs/core/env.h"
#include "envs/core/env_pool.h"
#include "envs/core/spec.h"
#include "envs/randomization/randomizer.h"
#include "envs/robot/pd_controller.h"
#include "envs/tasks/tracking/h2o_metrics.h"
#include "envs/tasks/tracking/observations.h"
#include "envs/tasks/tracking/rewards.h"
#include "envs/tasks/tracking/tracking_config.h"
#include "motion_data/motion_library.h"

namespace mimicpool {

class StateArchive;

// What every env of one pool shares (read-only during a parallel step, except through AfterStep).
struct TrackingShared {
  TrackingConfig config;
  std::shared_ptr<const Robot> robot;
  std::shared_ptr<MotionLibrary> motions;
  ObsLayout layout;
  EnvSpec spec;
  std::unique_ptr<Randomizer> randomizer;
  std::vector<double> reward_weights;
  std::vector<uint8_t> fixed_joint;  // 1 = held at the default pose
  bool time_parts = false;  // benchmark instrumentation
  int info_done = 0, info_time_out = 0, info_length = 0, info_return = 0, info_progress = 0, info_clip = 0,
      info_physics = 0, info_body_error = 0, info_hand_push = 0, info_rew0 = 0, info_term0 = 0;
  // Evaluation mode: H2O metric sums of the finished episode (EvalSums::kNames), then per-body error sums.
  int info_eval0 = 0, info_eval_body0 = 0;
};

// Builds the shared part: robot, motion library (from config.datasets unless `motions` is given), layout,
// spec. With load_motions = false and no library, an empty library stands in (layout and export only).
std::shared_ptr<TrackingShared> MakeTrackingShared(const TrackingConfig& config,
                                                   std::shared_ptr<MotionLibrary> motions = nullptr,
                                                   bool load_motions = true);

// Wall time spent in each part of Step (filled only when TrackingShared::time_parts is set).
struct StepTimes {
  double physics = 0, observations = 0, rewards = 0, resets = 0;  // seconds
  double mj_step = 0;  // the part of `physics` inside mj_step itself (the rest: PD, pushes, kinematics)
};

class TrackingEnv : public Env {
 public:
  TrackingEnv(std::shared_ptr<TrackingShared> shared, uint64_t seed, int env_index);

  void Reset(const StepSlot& slot) override;
  void Step(const float* action, const StepSlot& slot) override;
  void AfterStep() override;
  std::string SaveState() const override;
  void LoadState(const std::string& state) override;

  // The next episode plays `clip` from `start_time` (s) instead of a sampled clip and time (evaluation
  // plays every clip from frame 0; tests start an env at a chosen state).
  void QueueClip(int clip, double start_time = 0.0) {
    queued_clip_ = clip;
    queued_time_ = start_time;
  }
  int clip() const { return clip_; }
  double clip_time() const { return time_; }
  const mjData* data() const { return data_.get(); }
  const mjModel* model() const { return model_; }
  const DrSample& dr() const { return dr_; }
  const TrackedState& state() const { return state_; }
  const ReferenceState& reference() const { return ref_; }
  // Counts since construction.
  long physics_resets() const { return physics_resets_; }
  bool hand_push_active() const { return hand_push_left_ > 0; }
  const StepTimes& times() const { return times_; }

 private:
  void StartEpisode();
  // Reads or writes everything the next Step depends on (see StateArchive in the .cc).
  void SerializeState(StateArchive& ar);
  void ApplyPushes();
  bool Simulate(const double* action);
  void ReadState();
  void ReadReference(double t, ReferenceState* ref, unsigned fields) const;
  void WriteObservations(const StepSlot& slot);
  void WriteProprio(float* out, bool noisy);
  void WriteReferenceFrame(const ReferenceState& r, bool key_points, float* out) const;
  double Noise(double amplitude);

  std::shared_ptr<TrackingShared> shared_;
  const Robot& robot_;
  const TrackingConfig& cfg_;
  int env_index_;
  std::mt19937_64 rng_;
  ModelPtr own_model_;       // only when domain randomisation changes model fields
  const mjModel* model_;     // own_model_ or the robot's
  DataPtr data_;
  PdGains gains_;
  DrSample dr_;
  int root_qpos_ = 0, root_dof_ = 0;

  // Episode.
  int clip_ = 0, queued_clip_ = -1;
  double queued_time_ = 0;
  double time_ = 0, start_time_ = 0;
  int steps_ = 0;
  double episode_return_ = 0;
  std::array<double, kNumRewardTerms> episode_terms_{};
  std::vector<std::vector<double>> past_actions_;  // [0] = current, for the control delay
  std::vector<double> history_;                    // proprio frames, oldest first
  bool fill_history_ = false;                      // set by a reset: fill history_ with the next frame
  std::vector<double> prev_foot_xy_, air_time_;
  TrackedState state_;
  ReferenceState ref_, scratch_ref_;
  mutable MotionFrame frame_;
  // Pushes persist across episodes (a push due on a reset step is not lost).
  int base_push_countdown_ = 0;
  int hand_push_countdown_ = 0, hand_push_left_ = 0;
  std::vector<double> hand_force_;  // 3 per hand body
  std::vector<double> torque_noise_;
  // Pending motion-library update (applied in AfterStep, in env order).
  int pending_clip_ = -1;
  double pending_fraction_ = 0;
  long physics_resets_ = 0;
  StepTimes times_;
  H2oMetrics eval_;  // evaluation mode only
};

// A pool of tracking envs; env i seeds its RNG from (seed, first_env_index + i). A training process of a
// multi-process run passes rank x num_envs, so that every env of the run has its own stream.
std::unique_ptr<EnvPool> MakeTrackingPool(std::shared_ptr<TrackingShared> shared, int num_envs, int num_threads,
                                          uint64_t seed, int first_env_index = 0);

}  // namespace mimicpool
