// Distillation (TWIST's student): the frozen teacher, its labels of every rollout state, and the loss that
// pulls the student towards it (RL + KL, or DAgger's regression).
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "envs/common/error.h"
#include "envs/tasks/policy_fields.h"
#include "trainer/torch/clip_player.h"
#include "trainer/torch/runner.h"

namespace mimicpool {
namespace {

std::string IntList(const std::vector<int>& v) {  // as JSON writes it: [1,5,20]
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + std::to_string(v[i]);
  return s + "]";
}

// Equal sizes are not enough: the settings that change what a value means (the reference yaw rate's frame,
// which future frames are fed, the layout) must be the teacher's too.
void CheckSameObservations(const std::string& teacher, const std::string& group, const TaskPolicyFields& t,
                           const TaskPolicyFields& s) {
  const auto differ = [&](const std::string& what, const std::string& student_gives) {
    throw Error("distill: the teacher in " + teacher + " reads its '" + group + "' observations with " + what +
                ", the student's config gives " + student_gives +
                " (use the teacher's [observations] settings in the student config)");
  };
  if (t.yaw_rate_frame != s.yaw_rate_frame)
    differ("yaw_rate_frame = \"" + t.yaw_rate_frame + "\"", "\"" + s.yaw_rate_frame + "\"");
  if (t.future_steps != s.future_steps) differ("future_steps = " + IntList(t.future_steps), IntList(s.future_steps));
  if (t.obs_dim != s.obs_dim || t.obs_noisy != s.obs_noisy || t.obs_terms != s.obs_terms ||
      t.obs_history != s.obs_history)
    differ("observation terms of another layout", "its own");
}

}  // namespace

double KlLambda(const DistillConfig& d, int iteration) {
  if (d.method == DistillMethod::kRl) return 0.0;
  const double s = std::clamp(static_cast<double>(iteration) / std::max(1, d.lambda_iterations), 0.0, 1.0);
  const double w = d.lambda_schedule == LambdaSchedule::kLinear ? 1.0 - s : 0.5 * (1.0 + std::cos(M_PI * s));
  return d.lambda_end + (d.lambda_start - d.lambda_end) * w;
}

std::unique_ptr<Distillation> LoadDistillation(const DistillConfig& dc, const Task& student) {
  auto d = std::make_unique<Distillation>();
  d->config = dc;
  PlayablePolicy loaded = LoadPlayablePolicy(dc.teacher);
  d->teacher = loaded.module;
  d->teacher.eval();
  if (loaded.action_std.empty() && dc.teacher_std <= 0)
    throw Error("distill: the exported teacher " + dc.teacher +
                " does not record its action std (exported before policy.json carried action_std); the KL term "
                "needs it: export the teacher's run again, or set distill.teacher_std");
  const int actions = student.spec().action_dim;
  d->teacher_std = dc.teacher_std > 0
                       ? torch::full({actions}, dc.teacher_std, torch::kFloat32)
                       : torch::tensor(std::vector<float>(loaded.action_std.begin(), loaded.action_std.end()));
  TaskOptions no_data;
  no_data.load_motions = false;
  const std::shared_ptr<Task> teacher_task =
      MakeTask(RunSetupFromText(loaded.config_text, dc.teacher + " (the teacher's training config)").config, no_data);
  const std::string& group = loaded.group;
  d->teacher_group = teacher_task->spec().GroupIndex(group);
  if (d->teacher_group < 0)
    throw Error("distill: the teacher " + dc.teacher + " reads a '" + group + "' observation group its task lacks");
  // The teacher reads its group from the student's envs: the two task configs must agree on it.
  const int student_group = student.spec().GroupIndex(group);
  if (teacher_task->name() != student.name())
    throw Error("distill: the teacher in " + dc.teacher + " was trained on the " + teacher_task->name() +
                " task, the student's config is for " + student.name());
  const int student_dim = student_group >= 0 ? student.spec().obs_groups[student_group].dim : 0;
  const int teacher_dim = teacher_task->spec().obs_groups[d->teacher_group].dim;
  if (student_dim != teacher_dim)
    throw Error("distill: the teacher in " + dc.teacher + " reads " + std::to_string(teacher_dim) + " '" + group +
                "' observations, the student's task gives " + std::to_string(student_dim) +
                " (use the teacher's [observations] settings in the student config)");
  CheckSameObservations(dc.teacher, group, teacher_task->PolicyFields(group), student.PolicyFields(group));
  if (teacher_task->spec().action_dim != actions)
    throw Error("distill: the teacher in " + dc.teacher + " acts on " +
                std::to_string(teacher_task->spec().action_dim) + " joints, the student's robot has " +
                std::to_string(student.spec().action_dim));
  if (d->teacher_std.numel() != actions)
    throw Error("distill: the teacher " + dc.teacher + " records " + std::to_string(d->teacher_std.numel()) +
                " action_std values for its " + std::to_string(actions) + " actions");
  // The student learns the teacher's actions: both must mean the same joint targets (scale, action base).
  if (teacher_task->ActionText() != student.ActionText())
    throw Error("distill: the teacher in " + dc.teacher + " has " + teacher_task->ActionText() +
                "; the student's config gives " + student.ActionText() +
                " (use the teacher's robot.action_scale and task.action_base)");
  d->teacher_group = student_group;
  return d;
}

void Runner::LabelWithTeacher(int t, const BatchView& v) {
  const int g = distill_->teacher_group, n = v.num_envs;
  const torch::Tensor t_obs = torch::from_blob(const_cast<float*>(v.obs[g]), {n, v.obs_dim[g]});
  teacher_mu_[t].copy_(distill_->teacher.forward({t_obs}).toTensor());
  teacher_sigma_[t].copy_(distill_->teacher_std.expand({n, task_->spec().action_dim}));
}

ExtraLoss Runner::DistillationLoss(int iteration, double* lambda, double* rl_scale) const {
  const DistillConfig& dc = distill_->config;
  if (dc.method != DistillMethod::kDagger) *lambda = KlLambda(dc, iteration);
  const int64_t local = static_cast<int64_t>(ppo_->storage().steps) * ppo_->storage().envs;  // this rank's samples
  const torch::Tensor tmu = teacher_mu_.reshape({local, -1}), tsig = teacher_sigma_.reshape({local, -1});
  const bool dagger = dc.method == DistillMethod::kDagger;
  if (dagger) *rl_scale = 0.0;
  const double l = *lambda;
  // Both measures are logged for every method; the loss is the method's.
  return [tmu, tsig, l, dagger](const torch::Tensor& idx, const torch::Tensor& mean, const torch::Tensor& std) {
    const torch::Tensor t_mu = tmu.index_select(0, idx), t_sig = tsig.index_select(0, idx);
    const torch::Tensor kl = GaussianKl(mean, std, t_mu, t_sig).mean();
    const torch::Tensor mse = (mean - t_mu).pow(2).mean();
    ExtraTerms e;
    e.teacher_kl = kl.item<double>();
    e.imitation_mse = mse.item<double>();
    // DAgger regresses the teacher's mean action; the std follows the teacher's too (nothing else would
    // move it without the PPO loss, and the student collects with it).
    e.loss = dagger ? mse + (std.log() - t_sig.log()).pow(2).mean() : l * kl;
    return e;
  };
}

}  // namespace mimicpool
