#include "envs/tasks/amo/amo_config.h"

#include <algorithm>
#include <cmath>

#include "envs/common/error.h"

namespace mimicpool {

namespace {

void GetRange(const ConfigSection& s, const char* key, double out[2]) {
  const std::vector<double> v = s.GetDoubles(key, std::vector<double>{out[0], out[1]});
  if (v.size() != 2) throw Error(s.Where(key) + ": expected [MIN, MAX]");
  if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || v[0] > v[1])
    throw Error(s.Where(key) + ": expected [MIN, MAX] with MIN <= MAX, got [" + std::to_string(v[0]) + ", " +
                std::to_string(v[1]) + "]");
  out[0] = v[0];
  out[1] = v[1];
}

}  // namespace

AmoTaskConfig ParseAmoTaskConfig(const Config& config) {
  AmoTaskConfig c;
  c.robot = ParseRobotConfig(config);
  if (c.robot.joint_names.size() <= 15)
    throw Error(config.source() + ": the amo task needs 15 lower-body joints followed by arms");
  const ConfigSection t = config.Section("task");
  c.max_episode_s = t.GetDouble("max_episode_s", c.max_episode_s);
  if (!(c.max_episode_s > 0)) throw Error(t.Where("max_episode_s") + ": expected seconds > 0");
  c.action_scale = t.GetDouble("action_scale", c.action_scale);
  if (!(c.action_scale > 0)) throw Error(t.Where("action_scale") + ": expected > 0");
  c.action_clip = t.GetDouble("action_clip", c.action_clip);
  if (!(c.action_clip > 0) || !std::isfinite(c.action_clip))
    throw Error(t.Where("action_clip") + ": expected a finite value > 0 (policy units)");
  c.reset_joint_noise = t.GetDouble("reset_joint_noise", c.reset_joint_noise);
  GetRange(t, "command_interval_s", c.command_interval_s);
  if (!(c.command_interval_s[0] > 0)) throw Error(t.Where("command_interval_s") + ": expected seconds > 0");
  c.standing_share = t.GetDouble("standing_share", c.standing_share);
  if (!(c.standing_share >= 0 && c.standing_share <= 1)) throw Error(t.Where("standing_share") + ": expected 0..1");
  c.module = t.GetString("module", c.module);
  if (t.Has("arm_motions")) c.arm_motions = t.GetStrings("arm_motions");
  c.history = t.GetInt("history", c.history);
  if (c.history < 0) throw Error(t.Where("history") + ": expected frames >= 0");
  c.noise = t.GetBool("noise", c.noise);

  const ConfigSection cm = config.Section("commands");
  GetRange(cm, "vx", c.vx);
  GetRange(cm, "vy", c.vy);
  GetRange(cm, "yaw_rate", c.yaw_rate);
  GetRange(cm, "height", c.height);
  GetRange(cm, "roll", c.roll);
  GetRange(cm, "pitch", c.pitch);
  GetRange(cm, "yaw", c.yaw);
  if (!(c.height[0] > 0)) throw Error(cm.Where("height") + ": expected heights above 0 m");
  c.default_height = cm.GetDouble("default_height", c.default_height);

  const ConfigSection cu = config.Section("curriculum");
  c.height_from = cu.GetInt("height_from", static_cast<int>(c.height_from));
  c.torso_from = cu.GetInt("torso_from", static_cast<int>(c.torso_from));
  c.arms_from = cu.GetInt("arms_from", static_cast<int>(c.arms_from));
  for (const char* k : {"height_from", "torso_from", "arms_from"})
    if (cu.Has(k) && cu.GetInt(k) < 0) throw Error(cu.Where(k) + ": expected env steps >= 0");
  c.gait_frequency = GetSchedule(cu, "gait_frequency", c.gait_frequency);
  c.stance_rate = GetSchedule(cu, "stance_rate", c.stance_rate);
  if (!(std::min(c.gait_frequency.start, c.gait_frequency.end) > 0))
    throw Error(cu.Where("gait_frequency") + ": expected frequencies above 0 Hz");
  if (std::min(c.stance_rate.start, c.stance_rate.end) < 0 || std::max(c.stance_rate.start, c.stance_rate.end) > 1)
    throw Error(cu.Where("stance_rate") + ": expected shares 0..1");

  c.reward_terms = ReadRewardTerms(AmoRewardTable(), config.Section("rewards"), &c.rewards);
  c.min_height = config.Section("termination").GetDouble("min_height", c.min_height);
  c.dr = ParseDrConfig(config.Section("domain_randomization"));
  return c;
}

}  // namespace mimicpool
