#include "envs/robot/robot_config.h"

#include <filesystem>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool {

RobotConfig ParseRobotConfig(const Config& config) {
  const ConfigSection r = config.Section("robot");
  RobotConfig c;
  c.name = r.GetString("name");
  c.mjcf_path = ResolveRelative(config.SourceDir(), ExpandEnvironment(r.GetString("mjcf"), r.Where("mjcf")));
  c.joint_names = r.GetStrings("joints");
  const int n = c.num_joints();
  if (n == 0) throw Error(r.Where("joints") + ": expected at least one joint name");
  const std::string per_joint = "one per entry of robot.joints";
  c.default_pose = r.GetDoubles("default_pose", n, per_joint);
  c.kp = r.GetDoubles("kp", n, per_joint);
  c.kd = r.GetDoubles("kd", n, per_joint);
  c.torque_limit = r.GetDoubles("torque_limit", n, per_joint);
  for (int i = 0; i < n; ++i) {
    if (c.kp[i] < 0 || c.kd[i] < 0)
      throw Error(r.Where(c.kp[i] < 0 ? "kp" : "kd") + ": gains must be >= 0 (joint " + c.joint_names[i] + ")");
    if (c.torque_limit[i] <= 0) throw Error(r.Where("torque_limit") + ": must be > 0 (joint " + c.joint_names[i] + ")");
  }
  c.action_scale = r.GetDouble("action_scale");
  c.root_body = r.GetString("root_body");
  c.imu_site = r.GetString("imu_site");
  c.key_points = r.GetStrings("key_points");
  c.feet = r.GetStrings("feet");
  c.torso_body = r.GetString("torso_body");
  // Optional (configs of runs made before they existed lack them): no hands; every joint weighs 1.
  if (r.Has("hands")) c.hands = r.GetStrings("hands");
  c.tracking_joint_weights = r.Has("tracking_joint_weights") ? r.GetDoubles("tracking_joint_weights", n, per_joint)
                                                             : std::vector<double>(n, 1.0);
  for (int i = 0; i < n; ++i)
    if (!(c.tracking_joint_weights[i] >= 0))
      throw Error(r.Where("tracking_joint_weights") + ": weights must be >= 0 (joint " + c.joint_names[i] + ")");
  c.root_height = r.GetDouble("root_height");
  if (!(c.root_height > 0)) throw Error(r.Where("root_height") + ": expected a height > 0 (m)");

  const ConfigSection p = config.Section("physics");
  c.timestep = p.GetDouble("timestep");
  c.decimation = p.GetInt("decimation");
  if (c.timestep <= 0 || c.timestep > 0.05) throw Error(p.Where("timestep") + ": expected seconds in (0, 0.05]");
  if (c.decimation < 1) throw Error(p.Where("decimation") + ": expected an integer >= 1");
  const std::string damping = p.GetString("pd_damping", "explicit");
  if (damping == "explicit") {
    c.damping = PdDamping::kExplicit;
  } else if (damping == "implicit") {
    c.damping = PdDamping::kImplicit;
  } else {
    throw Error(p.Where("pd_damping") + ": expected \"explicit\" or \"implicit\", got \"" + damping + "\"");
  }
  return c;
}

RobotConfig LoadRobotConfig(const std::string& path, const std::vector<std::string>& overrides) {
  Config config = Config::Load(ResolveDataPath(path));
  config.ApplyOverrides(overrides);
  RobotConfig c = ParseRobotConfig(config);
  config.CheckAllUsed();
  return c;
}

void ReplaceRobotSection(Config* config, const std::string& path) {
  const Config robot = Config::Load(ResolveDataPath(path));
  const RobotConfig parsed = ParseRobotConfig(robot);  // checks it, and resolves the MJCF against its file
  config->ReplaceSection("robot", robot);
  std::string quoted = "\"";
  for (char c : std::filesystem::absolute(parsed.mjcf_path).string()) {
    if (c == '"' || c == '\\') quoted += '\\';
    quoted += c;
  }
  config->ApplyOverride("robot.mjcf=" + quoted + "\"");
}

}  // namespace mimicpool
