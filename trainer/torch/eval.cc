// `mimicpool eval`: play every clip from its first frame to its last with deterministic actions and
// report H2O's metrics (success, E_g-mpjpe, E_mpjpe, E_vel, E_acc) per clip and over the set.
#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/threads.h"
#include "motion_data/motion_library.h"
#include "trainer/torch/clip_player.h"
#include "trainer/torch/eval_commands.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

// The set's figures as eval.json holds them.
nlohmann::json SetJson(const SetMetrics& m) {
  return {{"clips", m.clips},
          {"success_rate", m.success_rate},
          {"frames", m.frames},
          {"e_g_mpjpe_mm", m.e_g_mpjpe_mm},
          {"e_mpjpe_mm", m.e_mpjpe_mm},
          {"e_vel_mm_per_frame", m.e_vel_mm_per_frame},
          {"e_acc_mm_per_frame2", m.e_acc_mm_per_frame2},
          {"action_rate_rad_per_step", m.action_rate_rad_per_step}};
}

// --out, else the policy's run directory, else the folder of the policy file, else ".".
std::string EvalOutDir(const EvalOptions& o, const PlayablePolicy& policy) {
  std::string out_dir = o.out_dir;
  if (out_dir.empty()) out_dir = policy.run_dir.empty() ? fs::path(o.policy).parent_path().string() : policy.run_dir;
  if (out_dir.empty()) out_dir = ".";
  return out_dir;
}

// Plays clips 0 .. clips-1 with a progress line; `frames` gets the frames played (the reset frame included).
std::vector<ClipResult> PlayEveryClip(const EvalOptions& o, PlayablePolicy& policy, const std::shared_ptr<Task>& task,
                                      int clips, long* frames) {
  std::vector<int> all_clips(clips);
  for (int c = 0; c < clips; ++c) all_clips[c] = c;
  Progress progress("eval", clips, "clips");
  int done = 0;
  std::vector<ClipResult> results;
  try {
    results = PlayClips(policy.module, policy.group, task, all_clips, o.num_envs > 0 ? o.num_envs : 64,
                        ConfiguredThreads(), [&](const ClipResult& r) {
                          *frames += static_cast<long>(r.sums.frames) + 1;
                          progress.Update(++done);
                        });
  } catch (const Error& e) {
    throw Error(o.policy + ": " + e.what());
  }
  progress.Finish();
  return results;
}

// One clip's row of eval.csv.
std::string ClipCsvLine(const ClipInfo& ci, const ClipMetrics& c) {
  char line[512];
  std::snprintf(line, sizeof line, "%s,%s,%s,%.0f,%d,%.0f,%.3f,%.4f,%.2f,%.2f,%.3f,%.3f,%.4f\n", ci.name.c_str(),
                ci.split.c_str(), ci.label.c_str(), c.frames, c.success, c.fail_frame, c.fail_time_s, c.fail_error_m,
                c.e_g_mpjpe_mm, c.e_mpjpe_mm, c.e_vel_mm_per_frame, c.e_acc_mm_per_frame2,
                c.action_rate_rad_per_step);
  return line;
}

// eval.csv (a row per clip); adds each clip to `all`, to `ok` when it succeeded, and its per-body sums to
// `body` (nb bodies).
std::string TallyClips(const std::vector<ClipResult>& results, const MotionLibrary& lib, double dt, int nb,
                       MetricTotals* all, MetricTotals* ok, std::vector<double>* body) {
  std::string csv =
      "clip,split,label,frames,success,fail_frame,fail_time_s,fail_error_m,e_g_mpjpe_mm,e_mpjpe_mm,"
      "e_vel_mm_per_frame,e_acc_mm_per_frame2,action_rate_rad_per_step\n";
  for (const auto& r : results) {
    const ClipInfo& ci = lib.info(r.clip);
    all->Add(r.sums);
    if (r.sums.failed == 0) ok->Add(r.sums);
    for (int b = 0; b < nb; ++b) (*body)[b] += r.body[b];
    const ClipMetrics c = SummarizeClip(r.sums, dt);
    csv += ClipCsvLine(ci, c);
  }
  return csv;
}

// What eval.json says about the run before its figures.
nlohmann::json RunJson(const EvalOptions& o) {
  nlohmann::json summary;
  summary["policy"] = o.policy;
  summary["motions"] = o.motions;
  summary["split"] = o.split.empty() ? "all" : o.split;
  summary["domain_randomization"] = o.dr;
  summary["robot"] = o.robot_config.empty() ? "as trained" : o.robot_config;
  if (!o.overrides.empty()) summary["overrides"] = o.overrides;
  return summary;
}

// The console summary: H2O's table row for all and for the successful clips, then smoothness.
void PrintEvalTable(const EvalOptions& o, const std::string& out_dir, int clips, long frames, double dt,
                    const SetMetrics& a, const SetMetrics& s) {
  const std::string label = o.label.empty() ? fs::path(o.policy).filename().string() : o.label;
  std::printf("\n%d clips (%s), %ld frames, DR %s; results in %s/eval.csv and eval.json\n\n", clips,
              o.split.empty() ? "all splits" : ("split " + o.split).c_str(), frames, o.dr ? "on" : "off",
              out_dir.c_str());
  std::printf("| | All sequences | | | | | Successful sequences | | | |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
  std::printf(
      "| Method | Succ ↑ | E_g-mpjpe ↓ | E_mpjpe ↓ | E_acc ↓ | E_vel ↓ | E_g-mpjpe ↓ | E_mpjpe ↓ | E_acc ↓ | E_vel ↓ "
      "|\n");
  char ok_cols[128] = " - | - | - | - ";  // no successful clip: nothing to average
  if (s.clips > 0)
    std::snprintf(ok_cols, sizeof ok_cols, " %.1f | %.1f | %.2f | %.2f ", s.e_g_mpjpe_mm, s.e_mpjpe_mm,
                  s.e_acc_mm_per_frame2, s.e_vel_mm_per_frame);
  std::printf("| %s | %.1f%% | %.1f | %.1f | %.2f | %.2f |%s|\n", label.c_str(), 100 * a.success_rate, a.e_g_mpjpe_mm,
              a.e_mpjpe_mm, a.e_acc_mm_per_frame2, a.e_vel_mm_per_frame, ok_cols);
  std::printf("\n(E_g-mpjpe, E_mpjpe in mm; E_acc in mm/frame^2; E_vel in mm/frame; frames at %.0f Hz)\n", 1.0 / dt);
  std::printf("smoothness (all sequences): mean |change of joint target| %.4f rad per step\n",
              a.action_rate_rad_per_step);
}

}  // namespace

int Evaluate(const EvalOptions& o) {
  torch::NoGradGuard ng;
  torch::set_num_threads(ConfiguredThreads());
  PlayablePolicy policy = LoadPlayablePolicy(o.policy);
  const std::string out_dir = EvalOutDir(o, policy);
  if (!TaskPlaysClips(Config::FromString(policy.config_text, policy.source))) {
    if (!o.overrides.empty()) throw Error("eval --set: only for tasks that play reference clips");
    return EvaluateCommandTask(o, policy, out_dir);
  }
  if (o.motions.empty()) throw Error("eval: --motions is required (the policy's task plays reference clips)");
  const std::shared_ptr<Task> task = EvalTask(
      policy.config_text, policy.source, o.motions,
      o.split.empty() ? std::vector<std::string>{} : std::vector<std::string>{o.split}, o.dr, o.overrides, o.robot_config);
  const MotionLibrary& lib = *task->motions();
  const int clips = lib.num_clips();
  long frames = 0;
  const std::vector<ClipResult> results = PlayEveryClip(o, policy, task, clips, &frames);
  const mjModel* m = task->robot().model();
  const int nb = m->nbody - 1;

  // Per clip, then the set (all clips, successful clips), then per body.
  MetricTotals all, ok;
  std::vector<double> body(nb, 0.0);
  const double dt = task->robot().config().control_dt();
  const std::string csv = TallyClips(results, lib, dt, nb, &all, &ok, &body);
  fs::create_directories(out_dir);
  WriteTextAtomically(out_dir + "/eval.csv", csv);
  nlohmann::json summary = RunJson(o);
  const SetMetrics a = all.Summary(), s = ok.Summary();
  summary["all"] = SetJson(a);
  summary["successful"] = SetJson(s);
  for (int b = 0; b < nb; ++b)
    summary["per_body_e_g_mpjpe_mm"][mj_id2name(m, mjOBJ_BODY, b + 1)] = a.frames > 0 ? 1000 * body[b] / a.frames : 0.0;
  WriteTextAtomically(out_dir + "/eval.json", summary.dump(2));
  PrintEvalTable(o, out_dir, clips, frames, dt, a, s);
  return 0;
}

}  // namespace mimicpool
