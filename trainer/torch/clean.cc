// `mimicpool clean`: H2O's sim-to-data filter. Trains (or takes) a privileged imitator, plays every clip of
// the input from its first frame in evaluation mode, and keeps the clips it tracks. Verdicts go to a journal
// as they come, so an interrupted job restarts where it stopped; --shard i/n splits the clips between jobs.
#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/threads.h"
#include "motion_data/clean_report.h"
#include "motion_data/motion_dataset.h"
#include "motion_data/motion_library.h"
#include "trainer/torch/clip_player.h"
#include "trainer/torch/distributed.h"
#include "trainer/torch/runner.h"
#include "trainer/trainer.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

// "i/n" with 1 <= i <= n.
std::pair<int, int> ParseShard(const std::string& s) {
  const size_t slash = s.find('/');
  int i = 0, n = 0;
  try {
    size_t a = 0, b = 0;
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    i = std::stoi(s.substr(0, slash), &a);
    n = std::stoi(s.substr(slash + 1), &b);
    if (a != slash || b != s.size() - slash - 1) throw std::invalid_argument("trailing text");
  } catch (const std::exception&) {
    throw Error("clean --shard '" + s +
                "': expected i/n, e.g. 2/8 (this job takes every n-th clip, starting at the i-th)");
  }
  if (n < 1 || i < 1 || i > n)
    throw Error("clean --shard '" + s + "': expected 1 <= i <= n, got i = " + std::to_string(i) +
                ", n = " + std::to_string(n));
  return {i, n};
}

std::string Quoted(const std::string& s) { return "\"" + s + "\""; }

// This process's part of the input: clips i-1, i-1+n, i-1+2n, ...
struct Shard {
  int i = 1, n = 1;
  std::string text;  // "i/n", as the reports name it
};

// Ranks take their shard from the launcher, a single process from --shard.
Shard ResolveShard(const CleanOptions& o, const Distributed* dist) {
  if (dist && o.shard != "1/1")
    throw Error("clean --shard " + o.shard + ": this process is rank " + std::to_string(dist->rank()) + " of " +
                std::to_string(dist->world()) +
                " and takes its shard from the launcher; give --shard or launch ranks, not both");
  const auto [i, n] = dist ? std::pair<int, int>{dist->rank() + 1, dist->world()} : ParseShard(o.shard);
  return Shard{i, n, dist ? std::to_string(i) + "/" + std::to_string(n) : o.shard};
}

// Conflicting or missing options, found before anything is read.
void CheckOptions(const CleanOptions& o, int shard_n, const Distributed* dist) {
  if (!(o.threshold > 0))
    throw Error("clean --threshold: expected a positive distance in m, got " + std::to_string(o.threshold));
  if (o.motions.empty() || o.out.empty()) throw Error("clean: --motions IN.h5 and --out CLEAN.h5 are required");
  if (fs::absolute(o.motions).lexically_normal() == fs::absolute(o.out).lexically_normal())
    throw Error("clean --out " + o.out + ": is the input; the input is never modified, write elsewhere");
  if (!o.policy.empty() && o.train_iterations >= 0)
    throw Error("clean: give --policy (use that imitator) or --train-iterations (train one), not both");
  if (o.policy.empty() && shard_n > 1 && !dist)
    throw Error("clean --shard " + o.shard +
                ": shards must share one imitator; train it first (mimicpool train --config " + o.config +
                ") and pass it with --policy");
}

// The input's clips of --split (all without it).
MotionDataset ReadInput(const CleanOptions& o) {
  MotionDataset in = ReadDataset(o.motions);
  if (!o.split.empty()) {
    // The other splits (the held-out takes) are neither trained on, judged nor written.
    const size_t all = in.clips.size();
    in.clips.erase(std::remove_if(in.clips.begin(), in.clips.end(),
                                  [&](const MotionClip& c) { return c.split != o.split; }),
                   in.clips.end());
    if (in.clips.empty())
      throw Error(o.motions + ": no clip of split '" + o.split + "' (of " + std::to_string(all) +
                  " clips; motion info lists the splits)");
  }
  return in;
}

// Trains the imitator on every clip of the input in REPORT_DIR/imitator, or continues the one there. Returns 0
// with *policy_path set to that run, else the exit status to end with.
int TrainImitator(const CleanOptions& o, const MotionDataset& in, const std::string& report_dir,
                  const std::string& splits_toml, std::string* policy_path) {
  TrainOptions t;
  t.runs_root = report_dir;
  t.run_name = "imitator";
  const std::string run_dir = report_dir + "/imitator";
  t.overrides = {"motion.datasets=[" + Quoted(o.motions) + "]", "motion.splits=" + splits_toml};
  if (o.train_iterations >= 0) t.overrides.push_back("run.iterations=" + std::to_string(o.train_iterations));
  t.overrides.insert(t.overrides.end(), o.overrides.begin(), o.overrides.end());
  const bool resume = fs::exists(run_dir + "/checkpoint.pt");
  const RunSetup setup = resume ? LoadRunSetup(run_dir + "/config.toml", {}) : LoadRunSetup(o.config, t.overrides);
  const RobotConfig robot = ParseRobotConfig(setup.config);
  CheckDatasetRobot(in, robot.name, robot.joint_names, o.motions);
  if (resume) {
    t.resume_dir = run_dir;
    t.overrides.clear();
    if (o.train_iterations >= 0) t.overrides.push_back("run.iterations=" + std::to_string(o.train_iterations));
    std::fprintf(stderr, "clean: continuing the imitator in %s\n", run_dir.c_str());
  } else {
    t.config = o.config;
    std::fprintf(stderr, "clean: training the privileged imitator on the %zu clips%s of %s (%s)\n", in.clips.size(),
                 o.split.empty() ? "" : (" of split " + o.split).c_str(), o.motions.c_str(), o.config.c_str());
  }
  const int status = Train(t);
  if (status != 0) return status;
  if (Runner::StopRequested()) {
    std::fprintf(stderr,
                 "clean: interrupted while training the imitator (checkpoint saved); run the same command "
                 "again to continue\n");
    return 130;
  }
  *policy_path = run_dir;
  return 0;
}

// The policy's task in evaluation mode on the input, failing a clip at --threshold.
std::shared_ptr<Task> CleanTask(const CleanOptions& o, const PlayablePolicy& policy, const MotionDataset& in,
                                const std::vector<std::string>& splits) {
  char threshold[32];
  std::snprintf(threshold, sizeof threshold, "%.17g", o.threshold);
  const std::vector<std::string> eval_overrides = {std::string("termination.eval_body_error=") + threshold};
  {
    // The dataset's robot is checked before its clips are loaded for that robot.
    Config cfg = Config::FromString(policy.config_text, policy.source + " (training config)");
    cfg.ApplyOverrides(eval_overrides);
    const RobotConfig robot = ParseRobotConfig(cfg);
    CheckDatasetRobot(in, robot.name, robot.joint_names, o.motions);
  }
  return EvalTask(policy.config_text, policy.source, std::vector<std::string>{o.motions}, splits, /*dr=*/false,
                  eval_overrides);
}

// Verdicts index the library and the file alike, so both must hold the same clips in the same order.
void CheckLibraryMatches(const MotionLibrary& lib, const MotionDataset& in, const std::string& motions) {
  if (lib.num_clips() != static_cast<int>(in.clips.size()))
    throw Error(motions + ": the library holds " + std::to_string(lib.num_clips()) + " clips, the file " +
                std::to_string(in.clips.size()));
  for (int c = 0; c < lib.num_clips(); ++c)
    if (lib.info(c).name != in.clips[c].name)
      throw Error(motions + ": clip " + std::to_string(c) + " of the library is '" + lib.info(c).name +
                  "', of the file '" + in.clips[c].name + "'");
}

// The verdicts an interrupted run of this shard left in `journal`, checked to be of this job.
std::vector<CleanRow> ReadJournal(const std::string& journal, const std::string& shard_dir, const MotionLibrary& lib,
                                  const Shard& shard, const CleanMeta& meta) {
  if (!fs::exists(journal)) return {};
  std::vector<CleanRow> rows = ReadCleanRows(journal, /*journal=*/true);
  for (const CleanRow& r : rows)
    if (r.index < 0 || r.index >= lib.num_clips() || lib.info(r.index).name != r.clip ||
        (r.index % shard.n) != shard.i - 1)
      throw Error(journal + ": clip " + std::to_string(r.index) + " ('" + r.clip + "') is not clip " +
                  std::to_string(r.index) + " of shard " + shard.text + " of " + meta.input +
                  " (a report of another job? use another --report folder)");
  const std::string summary = shard_dir + "/summary.json";
  if (fs::exists(summary)) {
    const CleanMeta old = ReadCleanMeta(summary);
    if (old.policy != meta.policy || old.threshold_m != meta.threshold_m || old.input != meta.input)
      throw Error(shard_dir + ": holds the report of cleaning " + old.input + " with " + old.policy + " at " +
                  std::to_string(old.threshold_m) + " m; use another --report folder");
  }
  return rows;
}

// Writes the journal back with `rows` and claims the folder with a summary; returns the shard's clips that
// `rows` lacks.
std::vector<int> RestartJournal(const std::string& journal, const std::string& shard_dir,
                                const std::vector<CleanRow>& rows, const MotionLibrary& lib, const Shard& shard,
                                const CleanMeta& meta) {
  // Written back without a damaged last line, then appended to clip by clip.
  std::string kept_text = CleanCsvHeader() + "\n";
  std::map<int, bool> done;
  for (const CleanRow& r : rows) {
    kept_text += FormatCleanRow(r) + "\n";
    done[r.index] = true;
  }
  WriteTextAtomically(journal, kept_text);
  WriteTextAtomically(shard_dir + "/summary.json", CleanSummaryJson(rows, meta));  // who owns this folder
  std::vector<int> todo;
  int shard_clips = 0;
  for (int c = shard.i - 1; c < lib.num_clips(); c += shard.n) {
    ++shard_clips;
    if (!done.count(c)) todo.push_back(c);
  }
  if (!rows.empty())
    std::fprintf(stderr, "clean: %zu of %d clips of shard %s are in %s already; playing the other %zu\n", rows.size(),
                 shard_clips, shard.text.c_str(), journal.c_str(), todo.size());
  return todo;
}

// The verdict on one played clip.
CleanRow VerdictRow(const ClipResult& r, const MotionLibrary& lib, const MotionDataset& in, double dt) {
  const ClipMetrics c = SummarizeClip(r.sums, dt);
  const ClipInfo& ci = lib.info(r.clip);
  CleanRow row;
  row.index = r.clip;
  row.clip = ci.name;
  row.split = ci.split;
  row.label = ci.label;
  row.frames = static_cast<int>(c.frames);
  row.duration_s = in.clips[r.clip].duration();
  row.kept = c.success;
  row.fail_frame = static_cast<int>(c.fail_frame);
  row.fail_time_s = c.fail_time_s;
  row.fail_error_m = c.fail_error_m;
  row.e_g_mpjpe_mm = c.e_g_mpjpe_mm;
  row.e_mpjpe_mm = c.e_mpjpe_mm;
  row.e_vel_mm_per_frame = c.e_vel_mm_per_frame;
  row.e_acc_mm_per_frame2 = c.e_acc_mm_per_frame2;
  return row;
}

// Rank 0 receives every rank's verdicts into *rows (no shared file system needed); every rank gets the totals
// of *played and *frames. Returns whether this rank writes the joined output.
bool GatherVerdicts(Distributed& dist, const std::string& report_dir, const std::string& shard_dir,
                    const CleanMeta& meta, const MotionLibrary& lib, std::vector<CleanRow>* rows, int* played,
                    long* frames) {
  WriteCleanReport(shard_dir, *rows, meta);
  const std::vector<std::string> all = dist.GatherBytes(ReadText(shard_dir + "/report.csv"));
  const int my_played = *played;
  torch::Tensor counts = torch::tensor({static_cast<double>(*played), static_cast<double>(*frames)}, torch::kFloat64);
  dist.AllReduceSum(counts);
  *played = static_cast<int>(counts[0].item<double>());
  *frames = static_cast<long>(counts[1].item<double>());
  if (!dist.is_root()) {
    std::fprintf(stderr, "clean: rank %d played %d clips of shard %s; rank 0 writes %s\n", dist.rank(), my_played,
                 meta.shard.c_str(), meta.output.c_str());
    return false;
  }
  rows->clear();
  for (size_t r = 0; r < all.size(); ++r) {
    const std::string tmp = TempPathFor(report_dir + "/rank-" + std::to_string(r) + ".csv");
    WriteTextAtomically(tmp, all[r]);
    std::vector<CleanRow> part = ReadCleanRows(tmp);
    fs::remove(tmp);
    rows->insert(rows->end(), part.begin(), part.end());
  }
  if (static_cast<int>(rows->size()) != lib.num_clips())
    throw Error("clean: the ranks returned " + std::to_string(rows->size()) + " verdicts for " +
                std::to_string(lib.num_clips()) + " clips");
  return true;
}

}  // namespace

int Clean(const CleanOptions& o) {
  torch::set_num_threads(ConfiguredThreads());
  // Launched as ranks (torchrun, srun, by hand): rank r takes shard r+1 of WORLD_SIZE, and rank 0 joins the
  // verdicts of all ranks into one output, the same as an unsharded run.
  Distributed* dist = JoinWorld(o.dist_timeout_s);
  const Shard shard = ResolveShard(o, dist);
  CheckOptions(o, shard.n, dist);
  const MotionDataset in = ReadInput(o);
  const std::vector<std::string> splits = o.split.empty() ? std::vector<std::string>{} : std::vector<std::string>{o.split};
  const std::string splits_toml = o.split.empty() ? "[]" : "[" + Quoted(o.split) + "]";
  const std::string report_dir =
      o.report_dir.empty() ? (fs::path(o.out).parent_path() / (fs::path(o.out).stem().string() + "_report")).string()
                           : o.report_dir;
  fs::create_directories(report_dir);
  // Each rank keeps its own journal (restartable as a shard is); the joined report is rank 0's.
  const std::string shard_dir = dist ? report_dir + "/rank-" + std::to_string(dist->rank()) : report_dir;
  fs::create_directories(shard_dir);

  // The imitator: given, or trained here on every clip of the input (and resumed by a rerun).
  std::string policy_path = o.policy;
  if (policy_path.empty()) {
    const int status = TrainImitator(o, in, report_dir, splits_toml, &policy_path);
    if (status != 0) return status;
  }
  torch::NoGradGuard ng;
  PlayablePolicy policy = LoadPlayablePolicy(policy_path);
  const std::shared_ptr<Task> task = CleanTask(o, policy, in, splits);
  const MotionLibrary& lib = *task->motions();
  CheckLibraryMatches(lib, in, o.motions);

  // This shard's clips, less those the journal already holds.
  const CleanMeta meta{o.motions, o.out, policy_path, shard.text, o.threshold};
  const std::string journal = shard_dir + "/progress.csv";
  std::vector<CleanRow> rows = ReadJournal(journal, shard_dir, lib, shard, meta);
  const std::vector<int> todo = RestartJournal(journal, shard_dir, rows, lib, shard, meta);

  std::ofstream log(journal, std::ios::app);
  if (!log) throw Error(journal + ": cannot open for appending");
  const double dt = task->robot().config().control_dt();
  Progress progress(dist ? "clean (rank " + std::to_string(dist->rank()) + ")" : std::string("clean"),
                    static_cast<int64_t>(todo.size()), "clips");
  long frames = 0;
  int played = 0;
  PlayClips(policy.module, policy.group, task, todo, o.num_envs, ConfiguredThreads(), [&](const ClipResult& r) {
    const CleanRow row = VerdictRow(r, lib, in, dt);
    log << FormatCleanRow(row) << "\n";
    log.flush();
    if (!log) throw Error(journal + ": write failed (disk full?)");
    rows.push_back(row);
    frames += row.frames;
    progress.Update(++played);
  });
  progress.Finish();
  log.close();

  if (dist && !GatherVerdicts(*dist, report_dir, shard_dir, meta, lib, &rows, &played, &frames)) return 0;
  CleanMeta joined = meta;
  joined.shard = dist ? "1/1" : shard.text;
  WriteDataset(o.out, KeptClips(in, rows));
  WriteCleanReport(report_dir, rows, joined);
  const double seconds = progress.ElapsedSeconds();
  std::printf("%s\n", CleanSummaryText(rows).c_str());
  std::printf(
      "played %d clips, %ld frames in %.1f s (%.2f clips/s, %.0f frames/s, %d threads x %d process(es)); wrote %s and "
      "%s/report.csv\n",
      played, frames, seconds, seconds > 0 ? played / seconds : 0.0, seconds > 0 ? frames / seconds : 0.0,
      ConfiguredThreads(), dist ? dist->world() : 1, o.out.c_str(), report_dir.c_str());
  return 0;
}

}  // namespace mimicpool
