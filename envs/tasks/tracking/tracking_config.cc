#include "envs/tasks/tracking/tracking_config.h"

#include <algorithm>
#include <cmath>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool {
namespace {

// [task]: the mode, episode length, how actions are clipped and what they are added to, the fixed joints.
void ReadTask(const ConfigSection& t, TrackingConfig* c) {
  const std::string name = t.GetString("name", "tracking");
  if (name != "tracking") throw Error(t.Where("name") + ": the tracking task's config says \"" + name + "\"");
  c->mode = t.GetEnum("mode", c->mode, kTaskModeNames);
  c->max_episode_s = t.GetDouble("max_episode_s", c->max_episode_s);
  c->action_clip = t.GetDouble("action_clip", c->action_clip);
  if (!(c->max_episode_s > 0)) throw Error(t.Where("max_episode_s") + ": expected seconds > 0");
  if (!(c->action_clip > 0) || !std::isfinite(c->action_clip))
    throw Error(t.Where("action_clip") + ": expected a finite value > 0");
  c->action_base = t.GetEnum("action_base", c->action_base, kActionBaseNames);
  c->action_lead_s = t.GetDouble("action_lead_s", c->action_lead_s);
  if (!(c->action_lead_s >= 0 && c->action_lead_s <= 1))
    throw Error(t.Where("action_lead_s") + ": expected seconds in [0, 1]");
  if (c->action_lead_s > 0 && !c->residual_actions())
    throw Error(t.Where("action_lead_s") + ": a lead needs action_base = \"reference\"");
  if (t.Has("fixed_joints")) c->fixed_joints = t.GetStrings("fixed_joints");
  for (const auto& j : c->fixed_joints)
    if (std::find(c->robot.joint_names.begin(), c->robot.joint_names.end(), j) == c->robot.joint_names.end())
      throw Error(t.Where("fixed_joints") + ": \"" + j + "\" is not in robot.joints");
}

// [motion]: the clips, their velocity smoothing and sharing, reference state initialisation, where episodes start.
void ReadMotion(const ConfigSection& m, TrackingConfig* c) {
  if (m.Has("datasets")) c->datasets = m.GetStrings("datasets");
  if (m.Has("splits")) c->splits = m.GetStrings("splits");
  c->velocity_smoothing = m.GetInt("velocity_smoothing", c->velocity_smoothing);
  if (c->velocity_smoothing < 1 || c->velocity_smoothing % 2 == 0)
    throw Error(m.Where("velocity_smoothing") + ": expected an odd window >= 1");
  c->share_dir = m.GetString("share_dir", c->share_dir);
  c->rsi_joint_noise = m.GetDouble("rsi_joint_noise", c->rsi_joint_noise);
  c->rsi_height_offset = m.GetDouble("rsi_height_offset", c->rsi_height_offset);
  SegmentOptions& so = c->segments;
  so.bin_s = m.GetDouble("segment_bin_s", so.bin_s);
  so.uniform = m.GetDouble("segment_uniform", so.uniform);
  so.alpha = m.GetDouble("segment_alpha", so.alpha);
  so.kernel_bins = m.GetInt("segment_kernel_bins", so.kernel_bins);
  so.kernel_decay = m.GetDouble("segment_kernel_decay", so.kernel_decay);
  so.first_frame = m.GetDouble("first_frame_starts", so.first_frame);
  if (!(so.first_frame >= 0 && so.first_frame < 1))
    throw Error(m.Where("first_frame_starts") + ": expected a fraction in [0, 1)");
  if (!(so.bin_s >= 0)) throw Error(m.Where("segment_bin_s") + ": expected seconds >= 0 (0 = uniform start times)");
  if (!(so.uniform > 0)) throw Error(m.Where("segment_uniform") + ": expected a weight > 0");
  if (!(so.alpha > 0 && so.alpha <= 1)) throw Error(m.Where("segment_alpha") + ": expected a rate in (0, 1]");
  if (so.kernel_bins < 0) throw Error(m.Where("segment_kernel_bins") + ": expected a bin count >= 0");
  if (!(so.kernel_decay > 0)) throw Error(m.Where("segment_kernel_decay") + ": expected a factor > 0");
}

// [observations]: the future reference steps, the history, the optional terms, scales and sensor noise.
void ReadObservations(const ConfigSection& o, ObservationConfig* obs) {
  std::vector<int> steps = {1};
  for (int k = 5; k <= 95; k += 5) steps.push_back(k);
  obs->future_steps = o.GetPositiveInts("future_steps", steps, "policy steps ahead");
  obs->history = o.GetInt("history", obs->history);
  if (obs->history < 0) throw Error(o.Where("history") + ": expected >= 0");
  obs->projected_gravity = o.GetBool("projected_gravity", obs->projected_gravity);
  obs->root_offset = o.GetBool("root_offset", obs->root_offset);
  obs->root_yaw_rate = o.GetEnum("yaw_rate_frame", obs->root_yaw_rate, kYawRateFrameNames);
  obs->noise = o.GetBool("noise", obs->noise);
  obs->ang_vel_scale = o.GetDouble("ang_vel_scale", obs->ang_vel_scale);
  obs->joint_vel_scale = o.GetDouble("joint_vel_scale", obs->joint_vel_scale);
  obs->noise_ang_vel = o.GetDouble("noise_ang_vel", obs->noise_ang_vel);
  obs->noise_gravity = o.GetDouble("noise_gravity", obs->noise_gravity);
  obs->noise_joint_pos = o.GetDouble("noise_joint_pos", obs->noise_joint_pos);
  obs->noise_joint_vel = o.GetDouble("noise_joint_vel", obs->noise_joint_vel);
}

// [rewards]: each term's weight and parameters (RewardTable()), then the per-joint weights.
void ReadRewards(const ConfigSection& r, TrackingConfig* c) {
  const int nj = c->robot.num_joints();
  c->reward_terms = ReadRewardTerms(RewardTable(), r, &c->rewards);
  RewardParams& p = c->rewards;
  // The robot's joint weights (robot.tracking_joint_weights) unless the task sets its own.
  p.joint_weights = r.GetDoubles("joint_weights", c->robot.tracking_joint_weights);
  if (static_cast<int>(p.joint_weights.size()) != nj)
    throw Error(r.Where("joint_weights") + ": expected " + std::to_string(nj) + " numbers (one per robot joint), got " +
                std::to_string(p.joint_weights.size()));
}

// [termination]: the contact and tracking-error limits that end an episode.
void ReadTermination(const ConfigSection& e, TerminationConfig* tc) {
  tc->torso_contact = e.GetBool("torso_contact", tc->torso_contact);
  tc->height_error = e.GetDouble("height_error", tc->height_error);
  tc->roll_pitch = e.GetDouble("roll_pitch", tc->roll_pitch);
  tc->root_speed = e.GetDouble("root_speed", tc->root_speed);
  tc->key_body_error = e.GetDouble("key_body_error", tc->key_body_error);
  tc->max_body_error = e.GetDouble("max_body_error", tc->max_body_error);
  tc->mean_body_error = e.GetDouble("mean_body_error", tc->mean_body_error);
  tc->eval_body_error = e.GetDouble("eval_body_error", tc->eval_body_error);
  if (!(tc->eval_body_error > 0) || !std::isfinite(tc->eval_body_error))
    throw Error(e.Where("eval_body_error") + ": expected a finite distance > 0 (m)");
}

}  // namespace

TrackingConfig ParseTrackingConfig(const Config& config) {
  TrackingConfig c;
  c.robot = ParseRobotConfig(config);
  ReadTask(config.Section("task"), &c);
  ReadMotion(config.Section("motion"), &c);
  ReadObservations(config.Section("observations"), &c.obs);
  ReadRewards(config.Section("rewards"), &c);
  ReadTermination(config.Section("termination"), &c.termination);
  c.assist = ParseRootAssist(config.Section("assist"));
  c.dr = ParseDrConfig(config.Section("domain_randomization"));
  return c;
}

TrackingConfig LoadTrackingConfig(const std::string& path, const std::vector<std::string>& overrides) {
  Config config = Config::Load(ResolveDataPath(path));
  config.ApplyOverrides(overrides);
  TrackingConfig c = ParseTrackingConfig(config);
  // A task file may also hold the trainer's settings (configs/tasks/teacher_*.toml).
  config.CheckAllUsed({"ppo", "network", "run", "distill", "mining"});
  return c;
}

}  // namespace mimicpool
