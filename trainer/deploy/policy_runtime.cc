#include "trainer/deploy/policy_runtime.h"

#include <ATen/Parallel.h>
#include <torch/script.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/threads.h"
#include "envs/mujoco/quat.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

// The terms a deployment can feed (the student's; envs/tasks/tracking/observations.cc defines them).
enum class Term { kNextReference, kAngVel, kRollPitch, kGravity, kJointPos, kJointVel, kLastAction, kHistory };

bool TermOf(const std::string& name, Term* t) {
  static const std::pair<const char*, Term> kTerms[] = {
      {"next_reference", Term::kNextReference}, {"base_ang_vel", Term::kAngVel},
      {"base_roll_pitch", Term::kRollPitch},    {"projected_gravity", Term::kGravity},
      {"joint_pos", Term::kJointPos},           {"joint_vel", Term::kJointVel},
      {"last_action", Term::kLastAction},       {"proprio_history", Term::kHistory}};
  for (const auto& [n, term] : kTerms)
    if (name == n) {
      *t = term;
      return true;
    }
  return false;
}

bool IsProprio(Term t) { return t != Term::kNextReference && t != Term::kHistory; }

void CheckFinite(const std::vector<double>& v, size_t size, const char* what) {
  if (v.size() != size)
    throw Error(std::string(what) + ": " + std::to_string(v.size()) + " values, the policy expects " +
                std::to_string(size));
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) throw Error(std::string(what) + "[" + std::to_string(i) + "] is not finite");
}

}  // namespace

struct PolicyRuntime::Module {
  torch::jit::Module module;
};

PolicyRuntime::~PolicyRuntime() = default;

std::unique_ptr<PolicyRuntime> PolicyRuntime::Load(const std::string& policy_pt, int threads) {
  std::unique_ptr<PolicyRuntime> r(new PolicyRuntime());
  if (!fs::is_regular_file(policy_pt)) throw Error(policy_pt + ": no exported policy here (mimicpool export RUN_DIR)");
  const std::string json_path = fs::path(policy_pt).replace_extension(".json").string();
  if (!fs::exists(json_path)) throw Error(json_path + ": the JSON written beside an exported policy is missing");
  r->spec_ = ReadPolicySpec(json_path);
  const PolicySpec& s = r->spec_;
  // One reference frame per step feeds the observation and the action base alike.
  if (s.action_lead_s != 0) {
    std::ostringstream lead;  // shortest form: 0.04, not std::to_string's 0.040000
    lead << s.action_lead_s;
    throw Error(json_path + ": action_lead_s is " + lead.str() +
                " s: the runtime adds the action to the fed frame itself and cannot lead it; deploy a policy "
                "trained with task.action_lead_s = 0");
  }
  const std::string bytes = ReadText(policy_pt);
  if (!s.module_checksum.empty() && ChecksumHex(bytes.data(), bytes.size()) != s.module_checksum)
    throw Error(policy_pt + ": damaged, or not the module " + json_path + " describes (its checksum differs)");
  // The layout: every term known, the proprioception terms contiguous, the history a whole number of them.
  int history_size = 0;
  for (const PolicyObsTerm& t : s.obs_terms) {
    Term term;
    if (!TermOf(t.name, &term))
      throw Error(json_path + ": observation term '" + t.name + "' of group '" + s.observation_group +
                  "' is not one a deployment can feed (privileged simulator state or another task's); deploy a "
                  "student (mimicpool distill), whose group is 'student'");
    if (IsProprio(term)) {
      if (r->proprio_offset_ < 0) r->proprio_offset_ = t.offset;
      if (t.offset != r->proprio_offset_ + r->proprio_dim_)
        throw Error(json_path + ": proprioception term '" + t.name + "' is not contiguous with the ones before it");
      r->proprio_dim_ += t.size;
    }
    if (term == Term::kHistory) {
      r->history_offset_ = t.offset;
      history_size = t.size;
    }
  }
  if (history_size > 0 && (r->proprio_dim_ == 0 || history_size % r->proprio_dim_ != 0))
    throw Error(json_path + ": proprio_history has " + std::to_string(history_size) +
                " floats, not a whole number of proprioception frames of " + std::to_string(r->proprio_dim_));
  const int nj = r->num_joints();
  r->history_.assign(history_size, 0.f);
  r->obs_.assign(s.obs_dim, 0.f);
  r->action_.assign(nj, 0.0);
  r->targets_ = s.default_pose;
  r->fixed_.assign(nj, 0);
  for (const std::string& name : s.fixed_joints)
    r->fixed_[std::find(s.joint_names.begin(), s.joint_names.end(), name) - s.joint_names.begin()] = 1;
  // A control step is one small forward pass: more threads only wait on each other, and OpenBLAS's spinning
  // workers starve the loop when other processes hold the cores (17 ms per step instead of 0.15 beside a training
  // run, docs/benchmarks.md): LibTorch and OpenBLAS get `threads` (1 by default) whatever -j says.
  at::set_num_threads(std::max(1, threads));
  SetBlasThreads(std::max(1, threads));
  r->module_ = std::make_unique<Module>();
  try {
    std::istringstream in(bytes);
    r->module_->module = torch::jit::load(in);
    r->module_->module.eval();
    torch::NoGradGuard ng;
    const torch::Tensor probe = r->module_->module.forward({torch::zeros({1, s.obs_dim})}).toTensor();
    if (probe.dim() != 2 || probe.size(1) != nj)
      throw Error(policy_pt + ": the module gives " + std::to_string(probe.size(-1)) + " actions, " + json_path +
                  " names " + std::to_string(nj) + " joints");
  } catch (const c10::Error& e) {
    throw Error(policy_pt + ": cannot run as a policy of " + std::to_string(s.obs_dim) + " inputs (" +
                std::string(e.what_without_backtrace()).substr(0, 200) + ")");
  }
  return r;
}

void PolicyRuntime::Reset() {
  std::fill(action_.begin(), action_.end(), 0.0);
  targets_ = spec_.default_pose;
  fill_history_ = true;
}

void PolicyRuntime::WriteObservation(const Proprioception& p, const ReferenceFrame& ref) {
  const int nj = num_joints();
  double quat[4] = {p.root_quat[0], p.root_quat[1], p.root_quat[2], p.root_quat[3]};
  quat::Normalize(quat);
  double rpy[3];
  quat::ToRollPitchYaw(quat, rpy);
  for (const PolicyObsTerm& t : spec_.obs_terms) {
    Term term = Term::kHistory;
    TermOf(t.name, &term);
    if (term == Term::kHistory) {
      if (fill_history_)  // every slot holds the episode's first frame, as in training
        for (size_t i = 0; i < history_.size(); ++i) history_[i] = obs_[proprio_offset_ + i % proprio_dim_];
      for (int i = 0; i < t.size; ++i) obs_[t.offset + i] = static_cast<float>(history_[i] * t.scale);
      continue;
    }
    scratch_.assign(t.size, 0.0);
    ObsOut out{scratch_.data(), t.size};
    switch (term) {
      case Term::kNextReference:
        PutReferenceFrame(ref, rpy[2], spec_.yaw_rate_frame == "root", out);
        break;
      case Term::kAngVel:
        for (double v : p.ang_vel_b) out.Put(v);
        break;
      case Term::kRollPitch:
        out.Put(rpy[0]);
        out.Put(rpy[1]);
        break;
      case Term::kGravity: {
        double g[3];
        quat::ProjectedGravity(quat, g);
        for (double v : g) out.Put(v);
        break;
      }
      case Term::kJointPos:
        for (int j = 0; j < nj; ++j) out.Put(p.q[j] - spec_.default_pose[j]);
        break;
      case Term::kJointVel:
        for (double v : p.qd) out.Put(v);
        break;
      case Term::kLastAction:
        for (double v : action_) out.Put(v);
        break;
      case Term::kHistory:
        break;
    }
    if (out.count != t.size)
      throw Error("observation term '" + t.name + "': the input gives " + std::to_string(out.count) +
                  " values, policy.json says " + std::to_string(t.size));
    for (int i = 0; i < t.size; ++i) obs_[t.offset + i] = static_cast<float>(scratch_[i] * t.scale);
  }
  fill_history_ = false;
}

const std::vector<double>& PolicyRuntime::Act(const Proprioception& p, const ReferenceFrame& ref) {
  const size_t nj = num_joints();
  CheckFinite(p.q, nj, "proprioception q");
  CheckFinite(p.qd, nj, "proprioception qd");
  CheckFinite(ref.q, nj, "reference q");
  for (double v : {p.root_quat[0], p.root_quat[1], p.root_quat[2], p.root_quat[3], p.ang_vel_b[0], p.ang_vel_b[1],
                   p.ang_vel_b[2], ref.root_height, ref.rpy[0], ref.rpy[1], ref.rpy[2], ref.lin_vel_b[0],
                   ref.lin_vel_b[1], ref.lin_vel_b[2], ref.yaw_rate_b, ref.yaw_rate_w})
    if (!std::isfinite(v)) throw Error("proprioception or reference root value is not finite");
  WriteObservation(p, ref);
  torch::NoGradGuard ng;
  const torch::Tensor in = torch::from_blob(obs_.data(), {1, spec_.obs_dim});
  const torch::Tensor a = module_->module.forward({in}).toTensor().contiguous();
  const float* av = a.data_ptr<float>();
  const double clip = spec_.action_clip > 0 ? spec_.action_clip : HUGE_VAL;
  const bool residual = spec_.action_base == "reference";
  for (size_t j = 0; j < nj; ++j) {
    const double v = std::isfinite(av[j]) && !fixed_[j] ? std::clamp(static_cast<double>(av[j]), -clip, clip) : 0.0;
    action_[j] = v;
    targets_[j] = (residual && !fixed_[j] ? ref.q[j] : spec_.default_pose[j]) + spec_.action_scale * v;
  }
  // The frame just fed joins the history for the next step (oldest first).
  if (!history_.empty()) {
    std::copy(history_.begin() + proprio_dim_, history_.end(), history_.begin());
    std::copy(obs_.begin() + proprio_offset_, obs_.begin() + proprio_offset_ + proprio_dim_,
              history_.end() - proprio_dim_);
  }
  return targets_;
}

}  // namespace mimicpool
