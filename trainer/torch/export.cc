#include "trainer/torch/export.h"

#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {

torch::jit::Module BuildPolicyModule(ActorCritic model) {
  torch::NoGradGuard ng;
  torch::jit::Module m("MimicpoolPolicy");
  m.register_buffer("obs_mean", model->actor_norm->mean().to(torch::kFloat32).clone());
  m.register_buffer("obs_std", model->actor_norm->std().to(torch::kFloat32).clone());
  const Mlp& mlp = model->actor;
  std::ostringstream src;
  src << "def forward(self, obs):\n";
  src << "    x = torch.clamp((obs - self.obs_mean) / self.obs_std, -10.0, 10.0)\n";
  const auto& lin = mlp->linears();
  for (size_t i = 0; i < lin.size(); ++i) {
    m.register_parameter("w" + std::to_string(i), lin[i]->weight.detach().clone(), false);
    m.register_parameter("b" + std::to_string(i), lin[i]->bias.detach().clone(), false);
    src << "    x = torch.linear(x, self.w" << i << ", self.b" << i << ")\n";
    if (i + 1 == lin.size()) break;
    if (mlp->layer_norm()) {
      const auto& ln = mlp->norms()[i];
      m.register_parameter("ln_w" + std::to_string(i), ln->weight.detach().clone(), false);
      m.register_parameter("ln_b" + std::to_string(i), ln->bias.detach().clone(), false);
      src << "    x = torch.layer_norm(x, [" << lin[i]->weight.size(0) << "], self.ln_w" << i << ", self.ln_b" << i
          << ", 1e-05)\n";
    }
    const std::string& act = mlp->activation();
    src << "    x = torch." << (act == "silu" ? "silu" : act == "elu" ? "elu" : act == "relu" ? "relu" : "tanh") << "(x)\n";
  }
  src << "    return x\n";
  m.define(src.str());
  m.eval();
  return m;
}

std::string DeploymentJson(const TrackingShared& shared, const std::string& group, int iteration,
                           const std::string& config_toml) {
  const RobotConfig& rc = shared.config.robot;
  nlohmann::json j;
  j["format"] = "mimicpool-policy";
  j["format_version"] = 1;
  j["robot"] = rc.name;
  j["iteration"] = iteration;
  j["joint_names"] = rc.joint_names;
  j["default_pose"] = rc.default_pose;
  j["action_scale"] = rc.action_scale;
  j["action"] = "joint targets q* = default_pose + action_scale * action, robot joint order; the trainer clips each "
                "action to +-action_clip and zeroes fixed_joints before use, and last_action in the observation is "
                "that processed action (zeros on the first frame of an episode)";
  j["action_clip"] = shared.config.action_clip;
  j["kp"] = rc.kp;
  j["kd"] = rc.kd;
  j["torque_limit"] = rc.torque_limit;
  j["control_period_s"] = rc.control_dt();
  j["physics_timestep_s"] = rc.timestep;
  j["fixed_joints"] = shared.config.fixed_joints;
  j["observation_group"] = group;
  j["quaternion_convention"] = "wxyz";
  const nlohmann::json layout = nlohmann::json::parse(shared.layout.ToJson());
  j["observation"] = layout["groups"][group];
  j["observation"]["history"] =
      group == "student" ? "proprio_history holds the last " + std::to_string(shared.config.obs.history) +
                               " proprioception frames (oldest first), kept by the caller: after each step append the "
                               "current frame's 5 proprio terms (base_ang_vel .. last_action, as fed) and drop the oldest; "
                               "at the start of an episode every history slot holds the first frame"
                         : "none";
  j["future_steps"] = shared.config.obs.future_steps;
  j["key_points"] = rc.key_points;
  j["config_toml"] = config_toml;
  return j.dump(2);
}

int Export(const ExportOptions& o) {
  LoadedPolicy p = LoadRunPolicy(o.run_dir);
  const std::string group = o.group.empty() ? p.setup.train.run.actor_group : o.group;
  if (group != p.setup.train.run.actor_group)
    throw Error("export --group " + group + ": this run's actor reads the '" + p.setup.train.run.actor_group +
                "' group (a teacher run exports 'teacher', a distilled student 'student')");
  const std::string out = o.out.empty() ? o.run_dir + "/policy.pt" : o.out;
  torch::jit::Module m = BuildPolicyModule(p.model);
  WriteAtomically(out, [&](const std::string& tmp) { m.save(tmp); });
  const std::string json_path = fs::path(out).replace_extension(".json").string();
  WriteTextAtomically(json_path, DeploymentJson(*p.shared, group, p.iteration, p.setup.config.Dump()));
  std::printf("exported %s (iteration %d, group %s, %ld inputs -> %d actions) and %s\n", out.c_str(), p.iteration,
              group.c_str(), static_cast<long>(p.shared->spec.obs_groups[p.shared->spec.GroupIndex(group)].dim),
              p.shared->spec.action_dim, json_path.c_str());
  return 0;
}

}  // namespace mimicpool
