#include "trainer/torch/export.h"

#include <cstdio>
#include <filesystem>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/files.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {

namespace {

// Registers an MLP's weights on `m` under `prefix` and writes its forward pass from `in` into `out` as
// TorchScript lines.
void EmitMlp(torch::jit::Module& m, const Mlp& mlp, const std::string& prefix, const std::string& in,
             const std::string& out, std::ostringstream& src) {
  const auto& lin = mlp->linears();
  std::string x = in;
  for (size_t i = 0; i < lin.size(); ++i) {
    const std::string w = prefix + "w" + std::to_string(i), b = prefix + "b" + std::to_string(i);
    m.register_parameter(w, lin[i]->weight.detach().clone(), false);
    m.register_parameter(b, lin[i]->bias.detach().clone(), false);
    src << "    " << out << " = torch.linear(" << x << ", self." << w << ", self." << b << ")\n";
    x = out;
    if (i + 1 == lin.size()) break;
    if (mlp->layer_norm()) {
      const auto& ln = mlp->norms()[i];
      const std::string lw = prefix + "ln_w" + std::to_string(i), lb = prefix + "ln_b" + std::to_string(i);
      m.register_parameter(lw, ln->weight.detach().clone(), false);
      m.register_parameter(lb, ln->bias.detach().clone(), false);
      src << "    " << out << " = torch.layer_norm(" << out << ", [" << lin[i]->weight.size(0) << "], self." << lw
          << ", self." << lb << ", 1e-05)\n";
    }
    // The activations' config names are torch's function names.
    src << "    " << out << " = torch." << kActivationNames.Name(mlp->activation()) << "(" << out << ")\n";
  }
}

}  // namespace

torch::jit::Module BuildPolicyModule(ActorCritic model) {
  torch::NoGradGuard ng;
  torch::jit::Module m("MimicpoolPolicy");
  m.register_buffer("obs_mean", model->actor_norm->mean().to(torch::kFloat32).clone());
  m.register_buffer("obs_std", model->actor_norm->std().to(torch::kFloat32).clone());
  std::ostringstream src;
  src << "def forward(self, obs):\n";
  src << "    x = torch.clamp((obs - self.obs_mean) / self.obs_std, -10.0, 10.0)\n";
  // The state estimator (if any) runs inside: its estimate joins the normalised observation.
  if (model->has_estimator()) {
    EmitMlp(m, model->estimator, "est_", "x", "e", src);
    src << "    x = torch.cat([x, e], -1)\n";
  }
  EmitMlp(m, model->actor, "", "x", "x", src);
  src << "    return x\n";
  m.define(src.str());
  m.eval();
  return m;
}

std::vector<double> ActionStd(const ActorCritic& model) {
  const torch::Tensor s = model->Std().detach().to(torch::kFloat64).contiguous();
  return std::vector<double>(s.data_ptr<double>(), s.data_ptr<double>() + s.numel());
}

PolicySpec ExportedPolicySpec(const Task& task, const std::string& group, int iteration,
                              const std::vector<double>& action_std, const std::string& config_toml,
                              const std::string& module_checksum) {
  const RobotConfig& rc = task.robot().config();
  PolicySpec s;
  static_cast<TaskPolicyFields&>(s) = task.PolicyFields(group);  // what the action means, how to feed it
  s.task = task.name();
  s.robot = rc.name;
  s.iteration = iteration;
  s.joint_names = rc.joint_names;
  s.default_pose = rc.default_pose;
  s.action_scale = rc.action_scale;
  s.kp = rc.kp;
  s.kd = rc.kd;
  s.torque_limit = rc.torque_limit;
  s.action_std = action_std;
  s.control_period_s = rc.control_dt();
  s.physics_timestep_s = rc.timestep;
  s.observation_group = group;
  s.quaternion_convention = "wxyz";
  s.config_toml = config_toml;
  s.module_checksum = module_checksum;
  return s;
}

int Export(const ExportOptions& o) {
  LoadedPolicy p = LoadRunPolicy(o.run_dir, o.checkpoint);
  const std::string group = o.group.empty() ? p.setup.train.run.actor_group : o.group;
  if (group != p.setup.train.run.actor_group)
    throw Error("export --group " + group + ": this run's actor reads the '" + p.setup.train.run.actor_group +
                "' group (a teacher run exports 'teacher', a distilled student 'student')");
  // A snapshot exports beside itself (snapshots/iteration_N_policy.pt), never over the run's policy.pt.
  const std::string out = !o.out.empty()         ? o.out
                          : o.checkpoint.empty() ? o.run_dir + "/policy.pt"
                                                 : fs::path(o.checkpoint).replace_extension("").string() + "_policy.pt";
  torch::jit::Module m = BuildPolicyModule(p.model);
  std::ostringstream module_bytes;
  m.save(module_bytes);
  const std::string bytes = module_bytes.str();
  WriteTextAtomically(out, bytes);
  const std::string json_path = fs::path(out).replace_extension(".json").string();
  WriteTextAtomically(json_path, PolicyJson(ExportedPolicySpec(*p.task, group, p.iteration, ActionStd(p.model),
                                                           p.setup.config.Dump(),
                                                           ChecksumHex(bytes.data(), bytes.size()))));
  std::printf("exported %s (iteration %d, group %s, %ld inputs -> %d actions) and %s\n", out.c_str(), p.iteration,
              group.c_str(), static_cast<long>(p.task->spec().obs_groups[p.task->spec().GroupIndex(group)].dim),
              p.task->spec().action_dim, json_path.c_str());
  return 0;
}

}  // namespace mimicpool
