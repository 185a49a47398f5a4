// The G1 motion-tracking task (TWIST's teacher/student setting) as an env of the generic pool.
#pragma once

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "envs/randomization/randomizer.h"
#include "envs/robot/foot_motion.h"
#include "envs/robot/robot_sim.h"
#include "envs/tasks/episode_record.h"
#include "envs/tasks/h2o_metrics.h"
#include "envs/tasks/task.h"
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
  TrackingObs obs;
  EnvSpec spec;
  std::unique_ptr<Randomizer> randomizer;
  bool time_parts = false;  // benchmark instrumentation
  // Info slots this task writes (names in spec.info_names): the episode record's, then its own.
  EpisodeSlots episode;
  int info_progress = 0, info_clip = 0, info_body_error = 0, info_hand_push = 0;
  // Evaluation mode: H2O metric sums of the finished episode (EvalSums::kNames), then per-body error sums.
  int info_eval0 = 0, info_eval_body0 = 0;
};

// Builds the shared part: robot, motion library (from config.datasets unless `motions` is given), layout,
// spec. With load_motions = false and no library, an empty library stands in (layout and export only).
std::shared_ptr<TrackingShared> MakeTrackingShared(const TrackingConfig& config,
                                                   std::shared_ptr<MotionLibrary> motions = nullptr,
                                                   bool load_motions = true);

class TrackingEnv : public TaskEnv {
 public:
  TrackingEnv(std::shared_ptr<TrackingShared> shared, uint64_t seed, int env_index);

  void Reset(const StepSlot& slot) override;
  void Step(const float* action, const StepSlot& slot) override;
  void AfterStep() override;
  std::string SaveState() const override;
  void LoadState(const std::string& state) override;

  // The next episode plays `clip` from `start_time` (s) instead of a sampled clip and time (evaluation
  // plays every clip from frame 0; tests start an env at a chosen state).
  void QueueClip(int clip, double start_time = 0.0) override {
    queued_clip_ = clip;
    queued_time_ = start_time;
  }
  int clip() const { return clip_; }
  double clip_time() const { return time_; }
  const mjData* data() const override { return sim_.data(); }
  const mjModel* model() const override { return sim_.model(); }
  // The reference root pose and joint angles at clip_time() (what the last step was rewarded against).
  bool ReferenceQpos(std::vector<double>* qpos) const override;
  const DrSample& dr() const { return dr_; }
  const TrackedState& state() const { return state_; }
  const ReferenceState& reference() const { return ref_; }
  bool hand_push_active() const { return pushes_.hand_active(); }

 private:
  void StartEpisode();
  // Reads or writes everything the next Step depends on (see StateArchive in the .cc).
  void SerializeState(StateArchive& ar);
  void ReadState();
  const ReferenceState& ReadReference(double t, ReferenceState* ref, unsigned fields) const;
  void WriteObservations(const StepSlot& slot);
  void WriteGroup(int group, float* row);
  void ApplyRootAssist(double dt);
  // The parts of Step, in its order: action, pushes and assist, physics, state at the step's end, reward
  // terms, end checks, and the info row of an ending episode.
  void ApplyAction(const float* action, double dt);
  bool ApplyExternalForces(double dt, double share);
  bool Simulate(double share);
  void UpdateState(double dt);
  double AddRewardTerms(double dt);
  StepEnd CheckEnd(double dt);
  void FinishEpisode(StepEnd end, bool physics_ok, float* info);
  double DrShare() const;
  double Noise(double amplitude);

  std::shared_ptr<TrackingShared> shared_;
  const Robot& robot_;
  const TrackingConfig& cfg_;
  int env_index_;
  std::mt19937_64 rng_;
  RobotSim sim_;
  DrSample dr_;

  // Episode.
  int clip_ = 0, queued_clip_ = -1;
  double queued_time_ = 0;
  double time_ = 0, start_time_ = 0;
  // Training env steps since the env was made: the clock of the root assist and of the randomisation
  // curriculum (saved when either is on).
  long train_steps_ = 0;
  EpisodeRecord record_;        // steps, return and reward sums of the episode
  std::vector<double> action_;  // this step's action as applied
  std::vector<double> history_;        // proprio frames, oldest first
  bool fill_history_ = false;          // set by a reset: fill history_ with the next frame
  FootMotion feet_;
  TrackedState state_;
  ReferenceState ref_, scratch_ref_;
  mutable MotionFrame frame_;
  // Observation writing.
  ObsSource obs_src_;
  std::vector<double> obs_scratch_;
  int student_group_ = -1, history_term_ = -1, student_proprio_offset_ = 0;
  PushState pushes_;
  std::vector<double> torque_noise_;
  // Pending motion-library update (applied in AfterStep, in env order).
  int pending_clip_ = -1;
  double pending_fraction_ = 0, pending_fail_time_ = -1;  // fail time: s from the clip's start, -1 none
  H2oMetrics eval_;  // evaluation mode only
};

}  // namespace mimicpool
