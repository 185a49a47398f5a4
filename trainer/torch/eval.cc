// `mimicpool eval`: play every clip from its first frame to its last with deterministic actions and
// report H2O's metrics (success, E_g-mpjpe, E_mpjpe, E_vel, E_acc) per clip and over the set.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/threads.h"
#include "trainer/torch/export.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

struct ClipResult {
  int clip = 0;
  EvalSums sums;
  std::vector<double> body;  // per-body error sums (m x frames)
};

struct Totals {
  int clips = 0, successes = 0;
  double frames = 0, global = 0, local = 0, vel_frames = 0, vel = 0, acc_frames = 0, acc = 0;
  void Add(const EvalSums& s) {
    ++clips;
    successes += s.failed == 0;
    frames += s.frames;
    global += s.global;
    local += s.local;
    vel_frames += s.vel_frames;
    vel += s.vel;
    acc_frames += s.acc_frames;
    acc += s.acc;
  }
  // Frame-weighted means over all frames of the clips (mm, mm/frame, mm/frame^2).
  nlohmann::json Json() const {
    auto mean = [](double sum, double n) { return n > 0 ? 1000.0 * sum / n : 0.0; };
    return {{"clips", clips}, {"success_rate", clips ? static_cast<double>(successes) / clips : 0.0},
            {"frames", frames}, {"e_g_mpjpe_mm", mean(global, frames)}, {"e_mpjpe_mm", mean(local, frames)},
            {"e_vel_mm_per_frame", mean(vel, vel_frames)}, {"e_acc_mm_per_frame2", mean(acc, acc_frames)}};
  }
};

void DisableDr(Config& c) {
  for (const char* t : {"friction", "base_mass", "link_mass", "base_com", "kp", "kd", "motor_strength", "gravity",
                        "torque_noise", "control_delay", "push_interval", "hand_push_interval"})
    c.ApplyOverride(std::string("domain_randomization.") + t + ".enabled=false");
}

}  // namespace

int Evaluate(const EvalOptions& o) {
  torch::NoGradGuard ng;
  torch::set_num_threads(ConfiguredThreads());
  // The policy and the config it was trained with.
  torch::jit::Module module;
  std::string config_text, group, out_dir = o.out_dir;
  if (fs::is_directory(o.policy)) {
    LoadedPolicy p = LoadRunPolicy(o.policy);
    module = BuildPolicyModule(p.model);
    config_text = p.setup.config.Dump();
    group = p.setup.train.run.actor_group;
    if (out_dir.empty()) out_dir = o.policy;
  } else {
    if (!fs::exists(o.policy)) throw Error(o.policy + ": policy not found (a run directory or an exported policy.pt)");
    const std::string json_path = fs::path(o.policy).replace_extension(".json").string();
    if (!fs::exists(json_path)) throw Error(json_path + ": the JSON written beside an exported policy is missing");
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(ReadText(json_path));
      config_text = j.at("config_toml").get<std::string>();
      group = j.at("observation_group").get<std::string>();
    } catch (const nlohmann::json::exception& e) {
      throw Error(json_path + ": not a mimicpool policy description (" + e.what() + ")");
    }
    try {
      module = torch::jit::load(o.policy);
    } catch (const c10::Error& e) {
      throw Error(o.policy + ": cannot load TorchScript (" + std::string(e.what_without_backtrace()).substr(0, 200) + ")");
    }
    if (out_dir.empty()) out_dir = fs::path(o.policy).parent_path().string();
  }
  if (out_dir.empty()) out_dir = ".";
  if (o.motions.empty()) throw Error("eval: --motions is required");
  Config cfg = Config::FromString(config_text, o.policy + " (training config)");
  cfg.ApplyOverride("task.mode=\"eval\"");
  if (!o.dr) {
    DisableDr(cfg);
    cfg.ApplyOverride("observations.noise=false");
  }
  TrackingConfig task = ParseTrackingConfig(cfg);
  task.datasets = o.motions;
  task.splits = o.split.empty() ? std::vector<std::string>{} : std::vector<std::string>{o.split};
  auto shared = MakeTrackingShared(task);
  const MotionLibrary& lib = *shared->motions;
  const int clips = lib.num_clips();
  const int n = std::min(clips, o.num_envs > 0 ? o.num_envs : 64);
  auto pool = MakeTrackingPool(shared, n, ConfiguredThreads(), 12345);
  const int g = shared->spec.GroupIndex(group);
  if (g < 0) throw Error(o.policy + ": the policy reads observation group '" + group + "', which the task does not have");
  {
    const torch::Tensor probe = module.forward({torch::zeros({1, shared->spec.obs_groups[g].dim})}).toTensor();
    if (probe.dim() != 2 || probe.size(1) != shared->spec.action_dim)
      throw Error(o.policy + ": the policy gives " + std::to_string(probe.size(-1)) + " actions, the task expects " +
                  std::to_string(shared->spec.action_dim));
  }
  const BatchView v = pool->view();
  // Env i plays clips i, i + n, i + 2n, ...
  std::vector<int> next(n);
  std::vector<bool> active(n, true);
  for (int i = 0; i < n; ++i) {
    static_cast<TrackingEnv&>(pool->env(i)).QueueClip(i, 0.0);
    next[i] = i + n;
  }
  pool->Reset();
  for (int i = 0; i < n; ++i)
    if (next[i] < clips) static_cast<TrackingEnv&>(pool->env(i)).QueueClip(next[i], 0.0);
  std::vector<ClipResult> results;
  const int nb = shared->robot->model()->nbody - 1;
  Progress progress("eval", clips, "clips");
  long frames = 0;
  while (std::any_of(active.begin(), active.end(), [](bool a) { return a; })) {
    const torch::Tensor obs = torch::from_blob(const_cast<float*>(v.obs[g]), {n, v.obs_dim[g]});
    const torch::Tensor actions = module.forward({obs}).toTensor().contiguous();
    pool->Step(actions.data_ptr<float>());
    frames += std::count(active.begin(), active.end(), true);
    for (int i = 0; i < n; ++i) {
      const float* info = v.info + static_cast<size_t>(i) * v.info_dim;
      if (!active[i] || info[shared->info_done] == 0) continue;
      ClipResult r;
      r.clip = static_cast<int>(info[shared->info_clip]);
      const float* e = info + shared->info_eval0;
      r.sums = EvalSums{e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8], e[9]};
      r.body.assign(info + shared->info_eval_body0, info + shared->info_eval_body0 + nb);
      results.push_back(r);
      progress.Update(static_cast<int64_t>(results.size()));
      // The finished env has started its queued clip (if any); queue the one after.
      if (next[i] >= clips) {
        active[i] = false;
      } else {
        next[i] += n;
        if (next[i] < clips) static_cast<TrackingEnv&>(pool->env(i)).QueueClip(next[i], 0.0);
      }
    }
  }
  progress.Finish();
  std::sort(results.begin(), results.end(), [](const ClipResult& a, const ClipResult& b) { return a.clip < b.clip; });

  // Per clip, then the set (all clips, successful clips), then per body.
  Totals all, ok;
  std::vector<double> body(nb, 0.0);
  std::string csv = "clip,split,label,frames,success,fail_frame,fail_time_s,fail_error_m,e_g_mpjpe_mm,e_mpjpe_mm,"
                    "e_vel_mm_per_frame,e_acc_mm_per_frame2\n";
  const double dt = task.robot.control_dt();
  for (const auto& r : results) {
    const ClipInfo& ci = lib.info(r.clip);
    const EvalSums& s = r.sums;
    all.Add(s);
    if (s.failed == 0) ok.Add(s);
    for (int b = 0; b < nb; ++b) body[b] += r.body[b];
    auto mm = [](double sum, double k) { return k > 0 ? 1000 * sum / k : 0.0; };
    char line[512];
    std::snprintf(line, sizeof line, "%s,%s,%s,%.0f,%d,%.0f,%.3f,%.4f,%.2f,%.2f,%.3f,%.3f\n", ci.name.c_str(), ci.split.c_str(),
                  ci.label.c_str(), s.frames + 1, s.failed == 0, s.fail_frame, s.fail_frame >= 0 ? s.fail_frame * dt : -1.0,
                  s.fail_error, mm(s.global, s.frames), mm(s.local, s.frames), mm(s.vel, s.vel_frames), mm(s.acc, s.acc_frames));
    csv += line;
  }
  fs::create_directories(out_dir);
  WriteTextAtomically(out_dir + "/eval.csv", csv);
  nlohmann::json summary;
  summary["policy"] = o.policy;
  summary["motions"] = o.motions;
  summary["split"] = o.split.empty() ? "all" : o.split;
  summary["domain_randomization"] = o.dr;
  summary["all"] = all.Json();
  summary["successful"] = ok.Json();
  const mjModel* m = shared->robot->model();
  for (int b = 0; b < nb; ++b)
    summary["per_body_e_g_mpjpe_mm"][mj_id2name(m, mjOBJ_BODY, b + 1)] = all.frames > 0 ? 1000 * body[b] / all.frames : 0.0;
  WriteTextAtomically(out_dir + "/eval.json", summary.dump(2));

  const nlohmann::json a = all.Json(), s = ok.Json();
  const std::string label = o.label.empty() ? fs::path(o.policy).filename().string() : o.label;
  std::printf("\n%d clips (%s), %ld frames, DR %s; results in %s/eval.csv and eval.json\n\n", clips,
              o.split.empty() ? "all splits" : ("split " + o.split).c_str(), frames, o.dr ? "on" : "off", out_dir.c_str());
  std::printf("| | All sequences | | | | | Successful sequences | | | |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  std::printf("| Method | Succ ↑ | E_g-mpjpe ↓ | E_mpjpe ↓ | E_acc ↓ | E_vel ↓ | E_g-mpjpe ↓ | E_mpjpe ↓ | E_acc ↓ | E_vel ↓ |\n");
  char ok_cols[128] = " - | - | - | - ";  // no successful clip: nothing to average
  if (ok.clips > 0)
    std::snprintf(ok_cols, sizeof ok_cols, " %.1f | %.1f | %.2f | %.2f ", s["e_g_mpjpe_mm"].get<double>(),
                  s["e_mpjpe_mm"].get<double>(), s["e_acc_mm_per_frame2"].get<double>(), s["e_vel_mm_per_frame"].get<double>());
  std::printf("| %s | %.1f%% | %.1f | %.1f | %.2f | %.2f |%s|\n", label.c_str(), 100 * a["success_rate"].get<double>(),
              a["e_g_mpjpe_mm"].get<double>(), a["e_mpjpe_mm"].get<double>(), a["e_acc_mm_per_frame2"].get<double>(),
              a["e_vel_mm_per_frame"].get<double>(), ok_cols);
  std::printf("\n(E_g-mpjpe, E_mpjpe in mm; E_acc in mm/frame^2; E_vel in mm/frame; frames at %.0f Hz)\n", 1.0 / dt);
  return 0;
}

}  // namespace mimicpool
