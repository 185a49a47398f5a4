#include "motion_data/retarget/skeleton_map.h"

#include "envs/common/config.h"
#include "envs/common/error.h"

namespace mimicpool {
namespace {

// "from>to", "world" or "" for one frame axis.
std::array<std::string, 2> ParseAxis(const ConfigSection& s, const std::string& key) {
  if (!s.Has(key)) return {"", ""};
  const std::string v = s.GetString(key);
  if (v == "world") return {"world", ""};
  const size_t gt = v.find('>');
  if (gt == std::string::npos || gt == 0 || gt + 1 == v.size())
    throw Error(s.Where(key) +
                ": expected \"<from joint>><to joint>\" (e.g. \"RightUpLeg>LeftUpLeg\") or \"world\", got \"" + v +
                "\"");
  return {v.substr(0, gt), v.substr(gt + 1)};
}

// `scale`: "auto" (0) or a multiplier > 0.
double ReadScale(const ConfigSection& t) {
  if (!t.Has("scale")) return 0.0;
  try {
    const double v = t.GetDouble("scale");
    if (!(v > 0)) throw Error(t.Where("scale") + ": expected \"auto\" or a multiplier > 0");
    return v;
  } catch (const Error&) {
    std::string v;
    try {
      v = t.GetString("scale");
    } catch (const Error&) {
      throw Error(t.Where("scale") + ": expected \"auto\" or a multiplier > 0");
    }
    if (v != "auto") throw Error(t.Where("scale") + ": expected \"auto\" or a multiplier > 0, got \"" + v + "\"");
    return 0.0;
  }
}

// [skeleton]: the map's name, the file's up axis and unit, the root, feet and legs.
void ReadSkeleton(const ConfigSection& sk, SkeletonMap* m) {
  m->name = sk.GetString("name");
  const std::string up = sk.GetString("up_axis", "y");
  if (up == "y")
    m->up_axis = 1;
  else if (up == "z")
    m->up_axis = 2;
  else
    throw Error(sk.Where("up_axis") + ": expected \"y\" or \"z\", got \"" + up + "\"");
  if (sk.Has("unit") && !sk.Has("unit_m")) {
    const std::string unit = sk.GetString("unit");
    m->unit_m = unit == "auto" ? 0.0 : UnitMetres(unit, sk.Where("unit"));
  } else {
    m->unit_m = sk.GetDouble("unit_m", 0.0);
    if (m->unit_m < 0) throw Error(sk.Where("unit_m") + ": expected metres per file unit > 0 (or 0 to detect it)");
  }
  m->root = sk.GetString("root");
  for (const std::string key : {"left_foot", "right_foot"}) {
    const std::vector<std::string> v = sk.GetStrings(key);
    if (v.size() != 2) throw Error(sk.Where(key) + ": expected [ankle joint, toe joint]");
    m->feet.push_back({v[0], v[1]});
  }
  for (const std::string key : {"left_leg", "right_leg"}) {
    const std::vector<std::string> v = sk.GetStrings(key);
    if (v.size() != 3) throw Error(sk.Where(key) + ": expected [hip joint, knee joint, ankle joint]");
    m->legs.push_back({v[0], v[1], v[2]});
  }
}

// [scale]: the scaling rule, the heights and the legs' reach.
void ReadScaling(const ConfigSection& sc, SkeletonMap* m) {
  m->scale_rule = sc.GetString("rule", m->scale_rule);
  if (m->scale_rule != "leg" && m->scale_rule != "height")
    throw Error(sc.Where("rule") + ": expected \"leg\" or \"height\", got \"" + m->scale_rule + "\"");
  m->height_m = sc.GetDouble("height_m", m->height_m);
  m->robot_height_m = sc.GetDouble("robot_height_m", m->robot_height_m);
  m->leg_reach = sc.GetDouble("leg_reach", m->leg_reach);
  if (!(m->leg_reach > 0.5 && m->leg_reach <= 1.0))
    throw Error(sc.Where("leg_reach") + ": expected a fraction in (0.5, 1]");
  if (m->height_m < 0 || !(m->robot_height_m > 0))
    throw Error(sc.Where("height_m") + ": heights must be > 0 (height_m = 0 estimates it)");
}

// [targets.<name>] tables: the position targets (at least one; `path` names the file when none is given).
void ReadTargets(const ConfigSection& targets, const std::string& path, SkeletonMap* m) {
  for (const std::string& name : targets.SubNames()) {
    const ConfigSection t = targets.Sub(name);
    PositionTarget p;
    p.name = name;
    p.human = t.GetString("human");
    p.robot = t.GetString("robot");
    p.weight = t.GetDouble("weight", 1.0);
    p.scale = ReadScale(t);
    p.rigid = t.GetBool("rigid", false);
    p.key_point = t.GetBool("key_point", false);
    if (p.weight < 0) throw Error(t.Where("weight") + ": expected a weight >= 0");
    m->targets.push_back(p);
  }
  if (m->targets.empty()) throw Error(path + ": [targets.<name>] tables: none given; the IK needs position targets");
}

// [frames.<name>] tables: the orientation targets.
void ReadFrames(const ConfigSection& frames, SkeletonMap* m) {
  for (const std::string& name : frames.SubNames()) {
    const ConfigSection t = frames.Sub(name);
    FrameTarget f;
    f.name = name;
    f.robot = t.GetString("robot");
    f.weight = t.GetDouble("weight", 1.0);
    int given = 0;
    for (int k = 0; k < 3; ++k) {
      f.axes[k] = ParseAxis(t, std::string(1, "xyz"[k]));
      given += !f.axes[k][0].empty();
    }
    if (given != 2)
      throw Error(t.Where("x") + ": give exactly two of the axes x, y, z (the third completes the frame)");
    const std::string primary = t.GetString("primary");
    if (primary.size() != 1 || primary.find_first_of("xyz") != 0)
      throw Error(t.Where("primary") + ": expected \"x\", \"y\" or \"z\"");
    f.primary = primary[0] - 'x';
    if (f.axes[f.primary][0].empty() || f.axes[f.primary][0] == "world")
      throw Error(t.Where("primary") + ": the primary axis must be one given by two joints");
    m->frames.push_back(f);
  }
}

// [ik]: iterations, damping, tolerance, the posture and rate weights and the IK's joint ranges.
void ReadIk(const ConfigSection& ik, SkeletonMap* m) {
  m->iterations = ik.GetInt("iterations", m->iterations);
  m->orientation_iterations = ik.GetInt("orientation_iterations", m->orientation_iterations);
  m->damping = ik.GetDouble("damping", m->damping);
  m->tolerance = ik.GetDouble("tolerance", m->tolerance);
  m->posture_weight = ik.GetDouble("posture_weight", m->posture_weight);
  if (m->posture_weight < 0) throw Error(ik.Where("posture_weight") + ": expected a weight >= 0");
  m->rate_weight = ik.GetDouble("rate_weight", m->rate_weight);
  if (m->rate_weight < 0) throw Error(ik.Where("rate_weight") + ": expected a weight >= 0");
  if (m->iterations < 1 || m->orientation_iterations < 0 || !(m->damping > 0))
    throw Error(ik.Where("iterations") + ": expected iterations >= 1, damping > 0");
  if (ik.HasSub("ranges")) {
    const ConfigSection r = ik.Sub("ranges");
    for (const std::string& joint : r.Keys()) {
      const std::vector<double> v = r.GetDoubles(joint, 2, "[low, high] in rad");
      if (!(v[0] < v[1])) throw Error(r.Where(joint) + ": expected low < high");
      m->ranges.push_back({joint, {v[0], v[1]}});
    }
  }
}

// [contact]: stance detection, foot pinning and the targets' smoothing.
void ReadContact(const ConfigSection& c, SkeletonMap* m) {
  m->stance_height_m = c.GetDouble("stance_height_m", m->stance_height_m);
  m->stance_speed_mps = c.GetDouble("stance_speed_mps", m->stance_speed_mps);
  m->min_phase_frames = c.GetInt("min_phase_frames", m->min_phase_frames);
  m->blend_frames = c.GetInt("blend_frames", m->blend_frames);
  m->swing_clearance_m = c.GetDouble("swing_clearance_m", m->swing_clearance_m);
  m->foot_weight = c.GetDouble("foot_weight", m->foot_weight);
  m->swing_foot_weight = c.GetDouble("swing_foot_weight", m->swing_foot_weight);
  m->smoothing_sigma_frames = c.GetDouble("smoothing_sigma_frames", m->smoothing_sigma_frames);
  if (m->min_phase_frames < 1 || m->blend_frames < 0 || m->smoothing_sigma_frames < 0 || m->swing_clearance_m < 0 ||
      !(m->stance_height_m > 0) || !(m->stance_speed_mps > 0))
    throw Error(c.Where("stance_height_m") +
                ": expected positive thresholds, min_phase_frames >= 1, blend_frames >= 0, "
                "smoothing_sigma_frames >= 0");
}

}  // namespace

double UnitMetres(const std::string& unit, const std::string& where) {
  if (unit == "m") return 1.0;
  if (unit == "cm") return 0.01;
  if (unit == "mm") return 0.001;
  if (unit == "inch") return 0.0254;
  throw Error(where +
              ": expected a unit (\"m\", \"cm\", \"mm\", \"inch\", \"auto\") or metres per unit (a number), got \"" +
              unit + "\"");
}

SkeletonMap LoadSkeletonMap(const std::string& path, const std::vector<std::string>& overrides) {
  Config config = Config::Load(path);
  config.ApplyOverrides(overrides);
  SkeletonMap m;
  m.path = path;
  ReadSkeleton(config.Section("skeleton"), &m);
  ReadScaling(config.Section("scale"), &m);
  ReadTargets(config.Section("targets"), path, &m);
  ReadFrames(config.Section("frames"), &m);
  ReadIk(config.Section("ik"), &m);
  ReadContact(config.Section("contact"), &m);
  config.CheckAllUsed();
  return m;
}

}  // namespace mimicpool
