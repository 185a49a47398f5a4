#include "envs/tasks/tracking/tracking_task.h"

#include <cstdio>
#include <sstream>
#include <string>

namespace mimicpool {

TrackingTask::TrackingTask(std::shared_ptr<TrackingShared> shared) : shared_(std::move(shared)) {
  robot_ = shared_->robot;
  spec_ = shared_->spec;
  layout_ = shared_->obs.layout;
}

std::unique_ptr<TaskEnv> TrackingTask::MakeEnv(uint64_t seed, int env_index) const {
  return std::make_unique<TrackingEnv>(shared_, seed, env_index);
}

TaskPolicyFields TrackingTask::PolicyFields(const std::string& group) const {
  const TrackingConfig& c = shared_->config;
  TaskPolicyFields f;
  std::string base = "default_pose";
  if (c.residual_actions()) {
    std::ostringstream when;  // the frame whose joint angles the action is added to
    if (c.action_lead_s > 0)
      when << c.action_lead_s << " s after the step's end (action_lead_s; not the frame fed)";
    else
      when << "fed (the step's end)";
    base = "the reference joint angles q of the frame " + when.str();
  }
  f.action = "joint targets q* = " + base +
             " + action_scale * action, robot joint order (fixed joints: default_pose); the trainer clips "
             "each action to +-action_clip and zeroes fixed_joints before use, and last_action in the "
             "observation is that processed action (zeros on the first frame of an episode)";
  f.action_clip = c.action_clip;
  f.tracks_reference = true;
  f.action_base = kActionBaseNames.Name(c.action_base);
  f.action_lead_s = c.action_lead_s;
  f.fixed_joints = c.fixed_joints;
  f.future_steps = c.obs.future_steps;
  f.yaw_rate_frame = kYawRateFrameNames.Name(c.obs.root_yaw_rate);
  f.key_points = c.robot.key_points;
  f.eval_failure_distance_m = c.termination.eval_body_error;
  layout_.DescribeGroup(group, &f);
  f.obs_history =
      group == "student"
          ? "proprio_history holds the last " + std::to_string(c.obs.history) +
                " proprioception frames (oldest first), kept by the caller: after each step append the "
                "current frame's 5 proprio terms (base_ang_vel .. last_action, as fed) and drop the oldest; "
                "at the start of an episode every history slot holds the first frame"
          : "none";
  return f;
}

std::string TrackingTask::ActionText() const {
  char line[200];
  std::snprintf(line, sizeof line, "actions: %d floats, joint targets q* = %s + %.3g x action (robot joint order)",
                robot_->num_joints(), shared_->config.residual_actions() ? "reference q" : "default_pose",
                shared_->config.robot.action_scale);
  return line;
}

TrackingConfig TrackingConfigFor(const Config& config, const TaskOptions& options) {
  TrackingConfig c = ParseTrackingConfig(config);
  if (options.evaluation) c.mode = TaskMode::kEval;
  if (!options.randomize) {
    c.dr.DisableAll();
    c.obs.noise = false;
  }
  if (options.datasets) c.datasets = *options.datasets;
  if (options.splits) c.splits = *options.splits;
  return c;
}

std::shared_ptr<Task> MakeTrackingTask(const Config& config, const TaskOptions& options) {
  return std::make_shared<TrackingTask>(
      MakeTrackingShared(TrackingConfigFor(config, options), options.motions, options.load_motions));
}

}  // namespace mimicpool
