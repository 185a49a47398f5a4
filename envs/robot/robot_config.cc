#include "envs/robot/robot_config.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <utility>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace mimicpool {
namespace {

// `names` (one per entry of `order`) maps each entry to one whose entry maps back. A name missing from `order`
// (a derived config that changed the list, e.g. g1_reference.toml's key points) leaves the robot without a
// mirror (`unusable` says why); a map that is not its own inverse is an error in the mirror data itself.
std::vector<int> ParseMirrorMap(const ConfigSection& r, const std::string& key, const std::vector<std::string>& order,
                                const std::string& what, std::vector<std::string>* names, std::string* unusable) {
  *names = r.GetStrings(key);
  if (names->size() != order.size()) {
    if (unusable->empty())
      *unusable = r.Where(key) + " has " + std::to_string(names->size()) + " names, robot." + what + " has " +
                  std::to_string(order.size());
    return {};
  }
  std::vector<int> index;
  for (const auto& n : *names) {
    const auto it = std::find(order.begin(), order.end(), n);
    if (it == order.end()) {
      if (unusable->empty()) *unusable = r.Where(key) + ": \"" + n + "\" is not in robot." + what;
      return {};
    }
    index.push_back(static_cast<int>(it - order.begin()));
  }
  for (size_t i = 0; i < index.size(); ++i)
    if (index[index[i]] != static_cast<int>(i))
      throw Error(r.Where(key) + ": " + order[i] + " becomes " + order[index[i]] + ", which becomes " +
                  order[index[index[i]]] + " (mirroring twice must give " + order[i] + " back)");
  return index;
}

void ParseMirror(const ConfigSection& r, RobotConfig* c) {
  const int n = c->num_joints();
  const std::vector<int> j =
      ParseMirrorMap(r, "mirror_joints", c->joint_names, "joints", &c->mirror_joints, &c->mirror_unusable);
  c->mirror_signs = r.GetDoubles("mirror_signs", n, "one per entry of robot.joints");
  ParseMirrorMap(r, "mirror_key_points", c->key_points, "key_points", &c->mirror_key_points, &c->mirror_unusable);
  ParseMirrorMap(r, "mirror_feet", c->feet, "feet", &c->mirror_feet, &c->mirror_unusable);
  if (j.empty()) return;
  for (int i = 0; i < n; ++i) {
    const std::string& name = c->joint_names[i];
    const double s = c->mirror_signs[i];
    if (s != 1.0 && s != -1.0) throw Error(r.Where("mirror_signs") + ": expected 1 or -1 (joint " + name + ")");
    if (c->mirror_signs[j[i]] != s)
      throw Error(r.Where("mirror_signs") + ": " + name + " and its mirror " + c->joint_names[j[i]] +
                  " have different signs");
  }
  // A mirrored observation of the default pose must be the default pose, and the two sides must be driven
  // and rewarded alike, or the mirrored robot is another robot. Values overridden on one side only (a gain
  // experiment) leave the robot without a mirror rather than failing to load: symmetry then refuses to run.
  for (int i = 0; i < n && c->mirror_unusable.empty(); ++i) {
    const std::string& name = c->joint_names[i];
    if (std::abs(c->mirror_signs[i] * c->default_pose[j[i]] - c->default_pose[i]) > 1e-9)
      c->mirror_unusable = "robot.default_pose is not mirror-symmetric at " + name + " and " + c->joint_names[j[i]];
    for (const auto& [key, v] : {std::pair<const char*, const std::vector<double>*>{"kp", &c->kp},
                                 {"kd", &c->kd},
                                 {"torque_limit", &c->torque_limit},
                                 {"tracking_joint_weights", &c->tracking_joint_weights}})
      if (c->mirror_unusable.empty() && (*v)[i] != (*v)[j[i]])
        c->mirror_unusable =
            std::string("robot.") + key + " differs between " + name + " and its mirror " + c->joint_names[j[i]];
  }
}

}  // namespace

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

  if (r.Has("mirror_joints")) ParseMirror(r, &c);

  const ConfigSection p = config.Section("physics");
  c.timestep = p.GetDouble("timestep");
  c.decimation = p.GetInt("decimation");
  if (c.timestep <= 0 || c.timestep > 0.05) throw Error(p.Where("timestep") + ": expected seconds in (0, 0.05]");
  if (c.decimation < 1) throw Error(p.Where("decimation") + ": expected an integer >= 1");
  c.damping = p.GetEnum("pd_damping", PdDamping::kExplicit, kPdDampingNames);
  auto one_of = [&p](const std::string& key, const std::vector<std::string>& names) {
    const std::string v = p.GetString(key, "");
    if (!v.empty() && std::find(names.begin(), names.end(), v) == names.end()) {
      std::string list;
      for (const std::string& n : names) list += (list.empty() ? "\"" : ", \"") + n + "\"";
      throw Error(p.Where(key) + ": expected one of " + list + ", got \"" + v + "\"");
    }
    return v;
  };
  c.solver = one_of("solver", {"newton", "cg", "pgs"});
  c.cone = one_of("cone", {"pyramidal", "elliptic"});
  c.jacobian = one_of("jacobian", {"dense", "sparse", "auto"});
  c.floor_contacts = one_of("floor_contacts", {"all", "feet"});
  if (c.floor_contacts.empty()) c.floor_contacts = "all";
  c.solver_iterations = p.GetInt("solver_iterations", 0);
  c.solver_tolerance = p.GetDouble("solver_tolerance", 0.0);
  if (c.solver_iterations < 0) throw Error(p.Where("solver_iterations") + ": expected an integer >= 1");
  if (!(c.solver_tolerance >= 0 && c.solver_tolerance < 1))
    throw Error(p.Where("solver_tolerance") + ": expected a tolerance in (0, 1)");
  return c;
}

bool KdIsJointDamping(PdDamping d) { return d != PdDamping::kExplicit; }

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
  // The simulator is the robot file's too (its timestep, contacts and solver); the control period is checked
  // against the policy's by CompareRobots.
  if (robot.HasSection("physics")) config->ReplaceSection("physics", robot);
  std::string quoted = "\"";
  for (char c : std::filesystem::absolute(parsed.mjcf_path).string()) {
    if (c == '"' || c == '\\') quoted += '\\';
    quoted += c;
  }
  config->ApplyOverride("robot.mjcf=" + quoted + "\"");
}

}  // namespace mimicpool
