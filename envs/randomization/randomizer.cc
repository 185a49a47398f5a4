#include "envs/randomization/randomizer.h"

#include <algorithm>
#include <cmath>

#include "envs/common/error.h"
#include "envs/common/random.h"
#include "envs/common/state_archive.h"

namespace mimicpool {
namespace {

inline double Draw(const RangeTerm& t, std::mt19937_64& rng) { return UniformRange(rng, t.low, t.high); }

// `share` of v's deviation from nominal; v itself at share 1, bit for bit (not recomputed from nominal).
inline double Shrink(double v, double nominal, double share) {
  return share == 1.0 ? v : nominal + share * (v - nominal);
}

RangeTerm ParseTerm(const ConfigSection& s, const std::string& name, const RangeTerm& fallback) {
  const ConfigSection t = s.Sub(name);
  RangeTerm r;
  r.enabled = t.GetBool("enabled", fallback.enabled);
  const std::vector<double> range = t.GetDoubles("range", std::vector<double>{fallback.low, fallback.high});
  if (range.size() != 2 || range[0] > range[1])
    throw Error(t.Where("range") + ": expected [low, high] with low <= high");
  r.low = range[0];
  r.high = range[1];
  return r;
}

}  // namespace

RobotSimOptions SimOptionsFor(const DrConfig& dr, double action_clip, const std::vector<std::string>& fixed_joints) {
  RobotSimOptions o;
  o.own_model = dr.ModifiesModel();
  o.max_delay_s = dr.control_delay.high;
  o.action_clip = action_clip;
  o.fixed_joints = fixed_joints;
  return o;
}

const std::vector<DrTermInfo>& DrTerms() {
  static const std::vector<DrTermInfo> terms = {
      {"friction", &DrConfig::friction, true},
      {"base_mass", &DrConfig::base_mass, true},
      {"link_mass", &DrConfig::link_mass, true},
      {"base_com", &DrConfig::base_com, true},
      {"kp", &DrConfig::kp, false},
      {"kd", &DrConfig::kd, true},
      {"motor_strength", &DrConfig::motor_strength, true},
      {"gravity", &DrConfig::gravity, true},
      {"torque_noise", &DrConfig::torque_noise, false},
      {"control_delay", &DrConfig::control_delay, false},
      {"foot_geometry", &DrConfig::foot_geometry, true},
      {"push_interval", &DrConfig::push_interval, false},
      {"hand_push_interval", &DrConfig::hand_push_interval, false},
  };
  return terms;
}

void DrConfig::DisableAll() {
  for (const DrTermInfo& t : DrTerms()) (this->*t.term).enabled = false;
}

bool DrConfig::ModifiesModel() const {
  for (const DrTermInfo& t : DrTerms())
    if (t.writes_model && (this->*t.term).enabled) return true;
  return false;
}

DrConfig ParseDrConfig(const ConfigSection& s) {
  DrConfig c;
  for (const DrTermInfo& t : DrTerms()) c.*t.term = ParseTerm(s, t.key, c.*t.term);
  // The terms' own parameters.
  if (c.foot_geometry.enabled && !(c.foot_geometry.low > 0 && c.foot_geometry.low <= c.foot_geometry.high))
    throw Error(s.Where("foot_geometry") + ": range: expected radii 0 < low <= high (m)");
  c.push_max_velocity = s.Sub("push_interval").GetDouble("max_velocity", c.push_max_velocity);
  c.hand_push_force = ParseTerm(s, "hand_push_force", c.hand_push_force);
  c.hand_push_duration = ParseTerm(s, "hand_push_duration", c.hand_push_duration);
  // One switch for the end-effector pushes: the interval term's.
  c.hand_push_force.enabled = c.hand_push_duration.enabled = c.hand_push_interval.enabled;
  if (s.Has("hand_bodies")) c.hand_bodies = s.GetStrings("hand_bodies");
  c.scale = GetShareSchedule(s, "scale", c.scale);
  return c;
}

int DrObservationDim(int num_joints) { return 1 + 1 + 1 + 3 + 3 + 1 + 2 + num_joints; }

void WriteDrObservation(const DrSample& s, double substep_dt, float* out) {
  int k = 0;
  out[k++] = static_cast<float>(s.friction);
  out[k++] = static_cast<float>(s.base_mass);
  out[k++] = static_cast<float>(s.link_mass);
  for (double v : s.base_com) out[k++] = static_cast<float>(v);
  for (double v : s.gravity) out[k++] = static_cast<float>(v);
  out[k++] = static_cast<float>(s.delay_substeps * substep_dt);
  double kp = 0, kd = 0;
  for (size_t j = 0; j < s.kp_scale.size(); ++j) {
    kp += s.kp_scale[j];
    kd += s.kd_scale[j];
  }
  out[k++] = static_cast<float>(kp / s.kp_scale.size());
  out[k++] = static_cast<float>(kd / s.kd_scale.size());
  for (double v : s.strength) out[k++] = static_cast<float>(v);
}

Randomizer::Randomizer(const DrConfig& config, const Robot& robot) : config_(config), robot_(robot) {
  const mjModel* m = robot.model();
  for (const std::string& name : config.hand_bodies.empty() ? robot.config().hands : config.hand_bodies) {
    const int b = mj_name2id(m, mjOBJ_BODY, name.c_str());
    if (b < 0) throw Error("domain_randomization.hand_bodies: \"" + name + "\": the model has no such body");
    hand_bodies_.push_back(b);
  }
  if (config.hand_push_interval.enabled && hand_bodies_.empty())
    throw Error(
        "domain_randomization.hand_push_interval is enabled, but neither robot.hands nor "
        "domain_randomization.hand_bodies names a body to push");
  for (int g = 0; g < m->ngeom; ++g)
    if (m->geom_contype[g] || m->geom_conaffinity[g]) friction_geoms_.push_back(g);
  if (!config.foot_geometry.enabled) return;
  // The variants: the feet's colliding geoms (the box), and the disabled ones named after them.
  for (int g : robot.foot_geoms()) {
    foot_variant_geoms_[0].push_back(g);
    foot_sole_z_[0].push_back(0);
    const char* name = mj_id2name(m, mjOBJ_GEOM, g);
    for (int v = 1; v <= 2; ++v)
      for (int k = 0;; ++k) {
        const std::string n = std::string(name ? name : "") + (v == 1 ? "_capsule_" : "_sphere_") + std::to_string(k);
        const int h = mj_name2id(m, mjOBJ_GEOM, n.c_str());
        if (h < 0) break;
        foot_variant_geoms_[v].push_back(h);
        foot_sole_z_[v].push_back(m->geom_pos[3 * h + 2] - m->geom_size[3 * h]);
        friction_geoms_.push_back(h);
      }
  }
  if (foot_variant_geoms_[1].empty() || foot_variant_geoms_[2].empty())
    throw Error(
        "domain_randomization.foot_geometry: the robot's feet carry no capsule or no sphere variant (disabled "
        "geoms named <foot geom>_capsule_N and <foot geom>_sphere_N in the MJCF)");
}

DrSample Randomizer::Sample(std::mt19937_64& rng, double share) const {
  const int n = robot_.num_joints();
  DrSample s;
  s.kp_scale.assign(n, 1.0);
  s.kd_scale.assign(n, 1.0);
  s.strength.assign(n, 1.0);
  // Every draw happens whether or not its term is on, so switching one term does not shift the others'
  // random streams.
  const double friction = Draw(config_.friction, rng);
  const double base_mass = Draw(config_.base_mass, rng);
  const double link_mass = Draw(config_.link_mass, rng);
  double com[3], grav[3];
  for (double& v : com) v = Draw(config_.base_com, rng);
  for (double& v : grav) v = Draw(config_.gravity, rng);
  const double delay = Draw(config_.control_delay, rng);
  if (config_.friction.enabled) s.friction = Shrink(friction, 1.0, share);
  if (config_.base_mass.enabled) s.base_mass = Shrink(base_mass, 0.0, share);
  if (config_.link_mass.enabled) s.link_mass = Shrink(link_mass, 1.0, share);
  for (int k = 0; k < 3; ++k) {
    if (config_.base_com.enabled) s.base_com[k] = Shrink(com[k], 0.0, share);
    if (config_.gravity.enabled) s.gravity[k] = Shrink(grav[k], 0.0, share);
  }
  if (config_.control_delay.enabled)
    s.delay_substeps = static_cast<int>(std::lround(Shrink(delay, 0.0, share) / robot_.config().timestep));
  for (int j = 0; j < n; ++j) {
    const double kp = Draw(config_.kp, rng), kd = Draw(config_.kd, rng), st = Draw(config_.motor_strength, rng);
    if (config_.kp.enabled) s.kp_scale[j] = Shrink(kp, 1.0, share);
    if (config_.kd.enabled) s.kd_scale[j] = Shrink(kd, 1.0, share);
    if (config_.motor_strength.enabled) s.strength[j] = Shrink(st, 1.0, share);
  }
  // Added after the others and drawn only when on, so that the streams of configs without it stay as they were.
  if (config_.foot_geometry.enabled) {
    s.foot_variant = std::uniform_int_distribution<int>(0, 2)(rng);
    s.foot_radius = Draw(config_.foot_geometry, rng);
  }
  return s;
}

void Randomizer::Apply(const DrSample& s, mjModel* model, PdGains* gains) const {
  const RobotConfig& rc = robot_.config();
  const int n = robot_.num_joints();
  gains->kp.resize(n);
  gains->kd.resize(n);
  gains->torque_limit.resize(n);
  for (int j = 0; j < n; ++j) {
    // Motor strength scales what the motor delivers: the PD torque and its limit together.
    gains->kp[j] = rc.kp[j] * s.kp_scale[j] * s.strength[j];
    gains->kd[j] = rc.kd[j] * s.kd_scale[j] * s.strength[j];
    gains->torque_limit[j] = rc.torque_limit[j] * s.strength[j];
  }
  if (!model) return;
  const mjModel* nominal = robot_.model();
  for (int j = 0; j < n; ++j) {
    const int a = robot_.actuator()[j];
    model->actuator_ctrlrange[2 * a] = -gains->torque_limit[j];
    model->actuator_ctrlrange[2 * a + 1] = gains->torque_limit[j];
    if (KdIsJointDamping(rc.damping)) model->dof_damping[robot_.dof_adr()[j]] = gains->kd[j];
  }
  for (int g : friction_geoms_)
    model->geom_friction[3 * g] = config_.friction.enabled ? s.friction : nominal->geom_friction[3 * g];
  const int root = robot_.root_body();
  for (int b = 1; b < model->nbody; ++b) {
    const double scale = b == root ? 1.0 : s.link_mass;
    model->body_mass[b] = nominal->body_mass[b] * scale;
    for (int k = 0; k < 3; ++k) model->body_inertia[3 * b + k] = nominal->body_inertia[3 * b + k] * scale;
  }
  const double m0 = nominal->body_mass[root];
  model->body_mass[root] = m0 + s.base_mass;
  for (int k = 0; k < 3; ++k) {
    model->body_inertia[3 * root + k] = nominal->body_inertia[3 * root + k] * (m0 + s.base_mass) / m0;
    model->body_ipos[3 * root + k] = nominal->body_ipos[3 * root + k] + s.base_com[k];
    model->opt.gravity[k] = nominal->opt.gravity[k] + s.gravity[k];
  }
  if (!config_.foot_geometry.enabled) return;
  // One variant collides (with the box's contact filter), the others are switched off; a capsule's or
  // sphere's radius moves its centre so that its lowest point stays on the box's sole.
  const int on_type = nominal->geom_contype[foot_variant_geoms_[0][0]],
            on_affinity = nominal->geom_conaffinity[foot_variant_geoms_[0][0]];
  for (int v = 0; v < 3; ++v)
    for (size_t i = 0; i < foot_variant_geoms_[v].size(); ++i) {
      const int g = foot_variant_geoms_[v][i];
      model->geom_contype[g] = v == s.foot_variant ? on_type : 0;
      model->geom_conaffinity[g] = v == s.foot_variant ? on_affinity : 0;
      if (v == 0 || v != s.foot_variant) continue;
      model->geom_size[3 * g] = s.foot_radius;
      model->geom_pos[3 * g + 2] = foot_sole_z_[v][i] + s.foot_radius;
      // The bounding sphere: a capsule's half-length (size[1]) plus its radius, a sphere's radius.
      model->geom_rbound[g] = s.foot_radius + (v == 1 ? nominal->geom_size[3 * g + 1] : 0.0);
    }
}

void SerializeDrSample(StateArchive& ar, DrSample& s, bool foot_geometry) {
  ar.Value(s.friction);
  ar.Value(s.base_mass);
  ar.Value(s.link_mass);
  ar.Array(s.base_com, 3);
  ar.Array(s.gravity, 3);
  ar.Vector(s.kp_scale);
  ar.Vector(s.kd_scale);
  ar.Vector(s.strength);
  ar.Value(s.delay_substeps);
  if (foot_geometry) {
    ar.Value(s.foot_variant);
    ar.Value(s.foot_radius);
  }
}

void SerializePushState(StateArchive& ar, PushState& p) {
  ar.Value(p.base_countdown);
  ar.Value(p.hand_countdown);
  ar.Value(p.hand_left);
  ar.Vector(p.hand_force);
}

void Randomizer::InitPushes(std::mt19937_64& rng, double dt, PushState* p) const {
  p->hand_force.assign(3 * hand_bodies_.size(), 0.0);
  p->base_countdown = static_cast<int>(UniformRange(rng, config_.push_interval.low, config_.push_interval.high) / dt);
  p->hand_countdown =
      static_cast<int>(UniformRange(rng, config_.hand_push_interval.low, config_.hand_push_interval.high) / dt);
}

void Randomizer::StepPushes(std::mt19937_64& rng, double dt, int root_dof, mjData* d, PushState* p,
                            double share) const {
  const DrConfig& c = config_;
  if (c.push_interval.enabled && --p->base_countdown <= 0) {
    d->qvel[root_dof] += Shrink(UniformNoise(rng, c.push_max_velocity), 0.0, share);
    d->qvel[root_dof + 1] += Shrink(UniformNoise(rng, c.push_max_velocity), 0.0, share);
    p->base_countdown = static_cast<int>(UniformRange(rng, c.push_interval.low, c.push_interval.high) / dt);
  }
  if (c.hand_push_interval.enabled && p->hand_left <= 0 && --p->hand_countdown <= 0) {
    p->hand_left =
        std::max(1, static_cast<int>(UniformRange(rng, c.hand_push_duration.low, c.hand_push_duration.high) / dt));
    for (size_t h = 0; h < p->hand_force.size() / 3; ++h) {
      // A uniformly random direction, a uniformly drawn magnitude.
      double v[3];
      double norm = 0;
      do {
        for (double& x : v) x = 2 * Uniform01(rng) - 1;
        norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      } while (norm > 1 || norm < 1e-3);
      const double f = Shrink(UniformRange(rng, c.hand_push_force.low, c.hand_push_force.high), 0.0, share);
      for (int k = 0; k < 3; ++k) p->hand_force[3 * h + k] = f * v[k] / norm;
    }
    p->hand_countdown = static_cast<int>(UniformRange(rng, c.hand_push_interval.low, c.hand_push_interval.high) / dt);
  }
  ApplyHandForces(*p, d);
}

void Randomizer::ApplyHandForces(const PushState& p, mjData* d) const {
  for (size_t h = 0; h < hand_bodies_.size(); ++h)
    for (int k = 0; k < 3; ++k)
      d->xfrc_applied[6 * hand_bodies_[h] + k] = p.hand_left > 0 ? p.hand_force[3 * h + k] : 0.0;
}

}  // namespace mimicpool
