#include "trainer/cli/motion_cli.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <set>

#include "envs/common/error.h"
#include "envs/common/progress.h"
#include "envs/common/random.h"
#include "envs/robot/robot.h"
#include "motion_data/amo/double_support_bench.h"
#include "motion_data/clean_report.h"
#include "motion_data/g1_csv.h"
#include "motion_data/motion_check.h"
#include "motion_data/motion_concat.h"
#include "motion_data/motion_dataset.h"
#include "motion_data/motion_library.h"
#include "motion_data/motion_synth.h"
#include "trainer/cli/retarget_cli.h"
#include "trainer/cli/robot_cli.h"

namespace mimicpool {
namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// ---- import ----
struct ImportArgs {
  RobotOptions robot;
  std::string format = "g1csv";
  double fps = 0;
  std::vector<std::string> inputs;
  std::string out;
  SplitRule split;
};

int RunImport(const ImportArgs& a) {
  if (a.format == "gmr-pkl" || a.format == "mjlab-npz")
    throw Error("--format " + a.format + ": GMR's pickles and mjlab's npz files are read by /usr/bin/python3 " +
                "scripts/import_motion.py --format " + a.format + " IN... --out D.h5 (numpy's formats)");
  if (a.format != "g1csv")
    throw Error("--format: expected g1csv (or gmr-pkl / mjlab-npz through scripts/import_motion.py), got '" + a.format +
                "'");
  if (!(a.fps > 0)) throw Error("--fps: the frame rate of the CSV files is required (e.g. --fps 30)");
  auto robot = a.robot.Load();
  const std::vector<std::string> files = ExpandInputs(a.inputs, ".csv");
  const std::vector<std::string> splits = AssignSplits(a.split, files);
  MotionDataset ds;
  ds.robot = robot->config().name;
  ds.joint_names = robot->config().joint_names;
  std::set<std::string> names;
  Progress progress("import", static_cast<int64_t>(files.size()), "files");
  int64_t frames = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    MotionClip clip = ReadG1Csv(files[i], a.fps, robot->num_joints());
    clip.split = splits[i];
    // Unique names: the file stem, with a counter where two folders hold the same stem.
    std::string name = clip.name;
    for (int k = 2; names.count(name); ++k) name = clip.name + "_" + std::to_string(k);
    clip.name = name;
    names.insert(name);
    frames += clip.num_frames();
    ds.clips.push_back(std::move(clip));
    progress.Update(static_cast<int64_t>(i + 1));
  }
  progress.Finish();
  WriteDataset(a.out, ds);
  std::printf("wrote %s: %zu clips, %lld frames\n", a.out.c_str(), ds.clips.size(), static_cast<long long>(frames));
  return 0;
}

// ---- info ----
int RunInfo(const std::string& path) {
  const MotionDataset ds = ReadDataset(path);
  std::map<std::string, std::pair<int, double>> splits, tags, labels;
  long frames = 0;
  double seconds = 0;
  std::printf("%s: robot %s, %zu joints, format version %d\n\n", path.c_str(), ds.robot.c_str(), ds.joint_names.size(),
              ds.format_version);
  std::printf("%-32s %7s %6s %8s %7s %-6s %s\n", "clip", "frames", "fps", "seconds", "weight", "split", "tags");
  for (const MotionClip& c : ds.clips) {
    std::string t;
    for (const auto& tag : c.tags) t += (t.empty() ? "" : ",") + tag;
    std::printf("%-32s %7d %6.1f %8.2f %7.2f %-6s %s\n", c.name.c_str(), c.num_frames(), c.fps, c.duration(), c.weight,
                c.split.c_str(), t.c_str());
    frames += c.num_frames();
    seconds += c.duration();
    splits[c.split].first++;
    splits[c.split].second += c.duration();
    for (const auto& tag : c.tags) {
      tags[tag].first++;
      tags[tag].second += c.duration();
    }
    if (!c.label.empty()) {
      labels[c.label].first++;
      labels[c.label].second += c.duration();
    }
  }
  std::printf("\ntotal: %zu clips, %ld frames, %.1f s (%.2f h)\n", ds.clips.size(), frames, seconds, seconds / 3600);
  auto print = [](const char* what, const std::map<std::string, std::pair<int, double>>& m) {
    if (m.empty()) return;
    std::printf("%s:", what);
    for (const auto& [k, v] : m) std::printf("  %s %d clips %.1f s", k.c_str(), v.first, v.second);
    std::printf("\n");
  };
  print("splits", splits);
  print("labels", labels);
  print("tags", tags);
  return 0;
}

// ---- check ----
int RunCheck(const RobotOptions& r, const std::string& path) {
  auto robot = r.Load();
  const MotionDataset ds = ReadDataset(path);
  CheckDatasetRobot(ds, robot->config().name, robot->config().joint_names, path);
  const DatasetCheck check = CheckDataset(*robot, ds);
  PrintCheckReport(check, stdout);
  if (check.broken > 0) {
    std::fprintf(stderr, "mimicpool motion check: %d of %zu clips in %s are broken\n", check.broken, check.clips.size(),
                 path.c_str());
    return 1;
  }
  return 0;
}

// ---- synth ----
struct SynthArgs {
  RobotOptions robot;
  std::string out;
  SynthOptions options;
  bool no_infeasible = false;
};

int RunSynth(SynthArgs a) {
  auto robot = a.robot.Load();
  a.options.infeasible = !a.no_infeasible;
  const auto t0 = std::chrono::steady_clock::now();
  const MotionDataset ds = SynthesizeDataset(*robot, a.options);
  WriteDataset(a.out, ds);
  double seconds = 0;
  int test = 0, infeasible = 0;
  for (const auto& c : ds.clips) {
    seconds += c.duration();
    test += c.split == "test";
    infeasible += c.label == kLabelInfeasible;
  }
  std::printf("wrote %s: %zu clips (%d held out as test, %d labelled infeasible), %.1f s of motion, in %.1f s\n",
              a.out.c_str(), ds.clips.size(), test, infeasible, seconds, Seconds(t0));
  return 0;
}

// ---- bench motion ----
struct BenchArgs {
  RobotOptions robot;
  std::string dataset;
  int envs = 1024;
  int rounds = 200;
  int repeat = 1;  // the dataset's clips this many times over: a large library from a small file
};

int RunBench(const BenchArgs& a) {
  auto robot = a.robot.Load();
  if (a.repeat < 1) throw Error("bench motion --repeat: expected >= 1");
  MotionDataset ds = ReadDataset(a.dataset);
  const size_t distinct = ds.clips.size();
  for (int r = 1; r < a.repeat; ++r)
    for (size_t c = 0; c < distinct; ++c) {
      ds.clips.push_back(ds.clips[c]);
      ds.clips.back().name += "_copy" + std::to_string(r);
    }
  long raw_frames = 0;
  for (const auto& c : ds.clips) raw_frames += c.num_frames();
  auto t0 = std::chrono::steady_clock::now();
  MotionLibraryOptions options;
  options.kinematics.velocity_smoothing = 3;  // the tracking task's (configs/tasks/tracking_g1.toml)
  MotionLibrary lib(robot, {ds}, options, {a.dataset});
  const double derive_s = Seconds(t0);
  std::printf("motion bench on %s (%d clips, %ld source frames, %d frames at %.0f Hz), one thread\n\n",
              a.dataset.c_str(), lib.num_clips(), raw_frames, lib.total_frames(), lib.fps());
  std::printf("| what | rate |\n|---|---|\n");
  std::printf("| load + resample + derive (FK, velocities) | %.0f source frames/s (%.0f derived frames/s) |\n",
              raw_frames / derive_s, lib.total_frames() / derive_s);
  std::mt19937_64 rng(1);
  std::vector<int> clips(a.envs);
  std::vector<double> times(a.envs);
  for (int i = 0; i < a.envs; ++i) {
    clips[i] = lib.SampleClip(rng);
    times[i] = Uniform01(rng) * lib.duration(clips[i]);
  }
  std::vector<MotionFrame> frames(a.envs, lib.MakeFrame());
  for (unsigned fields : {static_cast<unsigned>(kAllFields), static_cast<unsigned>(kRoot | kJoints | kPoints)}) {
    t0 = std::chrono::steady_clock::now();
    for (int r = 0; r < a.rounds; ++r) {
      for (int i = 0; i < a.envs; ++i) times[i] = std::fmod(times[i] + 0.02, lib.duration(clips[i]) + 1e-9);
      lib.QueryBatch(clips.data(), times.data(), a.envs, frames.data(), fields);
    }
    const double s = Seconds(t0);
    std::printf("| batched reference query, %d envs at random times, %s | %.0f queries/s (%.2f us each) |\n", a.envs,
                fields == kAllFields ? "all fields" : "root+joints+key points", a.envs * a.rounds / s,
                1e6 * s / (a.envs * a.rounds));
  }
  // What one step of a tracking env asks (envs/tasks/tracking): the current frame in full, the teacher's six
  // future frames (root, joints, key points), the root at the step's end and the joints of the residual base.
  const double dt = 1 / lib.fps();
  t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < a.rounds; ++r) {
    for (int i = 0; i < a.envs; ++i) {
      const double t = times[i] = std::fmod(times[i] + dt, lib.duration(clips[i]) + 1e-9);
      lib.Query(clips[i], t, &frames[i], kAllFields);
      for (int k : {1, 2, 5, 10, 20, 40}) lib.Query(clips[i], t + k * dt, &frames[i], kRoot | kJoints | kPoints);
      lib.Query(clips[i], t + dt, &frames[i], kRoot);
      lib.Query(clips[i], t + dt, &frames[i], kJoints);
    }
  }
  const double step_s = Seconds(t0);
  std::printf("| the queries of one tracking env step (current frame, 6 future frames, 2 more), %d envs | %.2f us "
              "per env step |\n",
              a.envs, 1e6 * step_s / (a.envs * a.rounds));
  std::printf("\nlibrary memory: %.1f MB for %d frames (%.0f bytes per frame; %.2f GB for 40 hours at %.0f Hz)\n",
              lib.bytes() / 1e6, lib.total_frames(), static_cast<double>(lib.bytes()) / lib.total_frames(),
              static_cast<double>(lib.bytes()) / lib.total_frames() * 40 * 3600 * lib.fps() / 1e9, lib.fps());
  return 0;
}

// ---- merge ----
struct MergeArgs {
  std::vector<std::string> inputs, reports;
  std::string out, report_out;
};

// Joins datasets (for example the outputs of `mimicpool clean --shard i/n`). With the shards' reports the
// clips keep the order of the dataset they were cleaned from, and the reports are joined too: the result
// equals one unsharded run.
int RunMerge(const MergeArgs& a) {
  if (a.inputs.empty()) throw Error("motion merge: give the datasets to join");
  if (a.reports.empty() != a.report_out.empty())
    throw Error(
        "motion merge: --reports and --report-out go together (the shards' report folders and where the joined "
        "report goes)");
  MotionDataset out;
  std::map<std::string, std::string> owner;  // clip -> dataset it came from
  for (const std::string& path : a.inputs) {
    MotionDataset ds = ReadDataset(path);
    if (out.joint_names.empty()) {
      out.robot = ds.robot;
      out.joint_names = ds.joint_names;
    }
    CheckDatasetRobot(ds, out.robot, out.joint_names, path);
    for (MotionClip& c : ds.clips) {
      if (owner.count(c.name)) throw Error(path + ": clip '" + c.name + "' is also in " + owner[c.name]);
      owner[c.name] = path;
      out.clips.push_back(std::move(c));
    }
  }
  if (!a.reports.empty()) {
    std::vector<CleanRow> rows;
    std::map<int, std::string> index_owner;
    std::map<std::string, int> index_of;
    CleanMeta meta;
    for (size_t k = 0; k < a.reports.size(); ++k) {
      const std::string& dir = a.reports[k];
      const CleanMeta m = ReadCleanMeta(dir + "/summary.json");
      if (k == 0) {
        meta = m;
      } else if (m.input != meta.input || m.policy != meta.policy || m.threshold_m != meta.threshold_m) {
        throw Error(dir + ": cleaned " + m.input + " with " + m.policy + " at " + std::to_string(m.threshold_m) +
                    " m, but " + a.reports[0] + " cleaned " + meta.input + " with " + meta.policy + " at " +
                    std::to_string(meta.threshold_m) + " m; only shards of one job can be merged");
      }
      for (const CleanRow& r : ReadCleanRows(dir + "/report.csv")) {
        if (index_owner.count(r.index))
          throw Error(dir + "/report.csv: clip " + std::to_string(r.index) + " ('" + r.clip + "') is also in " +
                      index_owner[r.index]);
        index_owner[r.index] = dir;
        index_of[r.clip] = r.index;
        rows.push_back(r);
      }
    }
    for (const MotionClip& c : out.clips)
      if (!index_of.count(c.name)) throw Error(owner[c.name] + ": clip '" + c.name + "' is in none of the reports");
    std::stable_sort(out.clips.begin(), out.clips.end(),
                     [&](const MotionClip& x, const MotionClip& y) { return index_of[x.name] < index_of[y.name]; });
    meta.output = a.out;
    meta.shard = "merged from " + std::to_string(a.reports.size()) + " reports";
    WriteCleanReport(a.report_out, rows, meta);
    std::printf("%s\n", CleanSummaryText(rows).c_str());
  }
  WriteDataset(a.out, out);
  std::printf("merged %zu datasets: %zu clips -> %s%s\n", a.inputs.size(), out.clips.size(), a.out.c_str(),
              a.report_out.empty() ? "" : (" (report in " + a.report_out + ")").c_str());
  return 0;
}

}  // namespace

// ---- concat ----
struct ConcatArgs {
  std::string input, out, split, name = "session";
  double blend_s = 0.3;
};

// One clip of a dataset's clips (of a split) back to back: a teleoperation session (motion_data/motion_concat.h).
int RunConcat(const ConcatArgs& a) {
  const MotionDataset in = ReadDataset(a.input);
  std::vector<MotionClip> clips;
  for (const MotionClip& c : in.clips)
    if (a.split.empty() || c.split == a.split) clips.push_back(c);
  if (clips.empty()) throw Error(a.input + ": no clip" + (a.split.empty() ? "" : " of split '" + a.split + "'"));
  MotionDataset out;
  out.robot = in.robot;
  out.joint_names = in.joint_names;
  out.clips = {ConcatenateClips(clips, a.blend_s, a.name)};
  WriteDataset(a.out, out);
  std::printf("joined %zu clips (%.1f s, with %.2f s blends) into clip '%s' of %s\n", clips.size(),
              out.clips[0].duration(), a.blend_s, a.name.c_str(), a.out.c_str());
  return 0;
}

void AddSplitOptions(CLI::App* cmd, SplitRule* rule) {
  cmd->add_option("--split", rule->default_split, "split given to the clips that are not test takes")
      ->capture_default_str();
  cmd->add_option("--test", rule->test_patterns,
                  "files whose name (no folder or extension) matches this shell pattern go to the test split "
                  "(repeatable)");
  cmd->add_option("--test-list", rule->test_list,
                  "a file naming the test takes, one file name per line ('#' comments); each must name an input");
}

namespace {

void AddImportCommand(CLI::App& motion, Commands& commands) {
  auto imp = std::make_shared<ImportArgs>();
  CLI::App* c = motion.add_subcommand("import", "import motion files into an HDF5 dataset");
  imp->robot.Add(c);
  c->add_option("--format", imp->format, "input format: g1csv (36 columns, quaternion x y z w)")->capture_default_str();
  c->add_option("--fps", imp->fps, "frame rate of the input files")->required();
  AddSplitOptions(c, &imp->split);
  c->add_option("--out", imp->out, "output dataset (.h5)")->required();
  c->add_option("inputs", imp->inputs, "files or folders")->required();
  commands.push_back({c, [imp] { return RunImport(*imp); }});
}

void AddInfoCommand(CLI::App& motion, Commands& commands) {
  auto info_path = std::make_shared<std::string>();
  CLI::App* c = motion.add_subcommand("info", "clips, frames, duration, fps, splits and tags of a dataset");
  c->add_option("dataset", *info_path, "dataset (.h5)")->required();
  commands.push_back({c, [info_path] { return RunInfo(*info_path); }});
}

void AddRestampCommand(CLI::App& motion, Commands& commands) {
  auto restamp = std::make_shared<std::vector<std::string>>();
  CLI::App* c = motion.add_subcommand(
      "restamp", "accept edits another HDF5 program made to datasets (rewrites their checksum)");
  c->add_option("datasets", *restamp, "datasets (.h5)")->required();
  commands.push_back({c, [restamp] {
                        for (const std::string& path : *restamp) {
                          const bool stamped = RestampDataset(path);
                          const MotionDataset d = ReadDataset(path);
                          std::printf("%s: %s; it reads: %zu clips\n", path.c_str(),
                                      stamped ? "checksum rewritten" : "no mimicpool checksum block (left as it is)",
                                      d.clips.size());
                        }
                        return 0;
                      }});
}

void AddCheckCommand(CLI::App& motion, Commands& commands) {
  auto check_robot = std::make_shared<RobotOptions>();
  auto check_path = std::make_shared<std::string>();
  CLI::App* c = motion.add_subcommand("check", "validate every clip against the robot (exit 1 if a clip is broken)");
  check_robot->Add(c);
  c->add_option("dataset", *check_path, "dataset (.h5)")->required();
  commands.push_back({c, [check_robot, check_path] { return RunCheck(*check_robot, *check_path); }});
}

void AddSynthCommand(CLI::App& motion, Commands& commands) {
  auto synth = std::make_shared<SynthArgs>();
  CLI::App* c = motion.add_subcommand("synth", "generate the default dataset (deterministic for a seed)");
  synth->robot.Add(c);
  c->add_option("--out", synth->out, "output dataset (.h5)")->required();
  c->add_option("--seed", synth->options.seed, "random seed")->capture_default_str();
  c->add_option("--clips-per-kind", synth->options.clips_per_kind, "feasible clips per kind")->capture_default_str();
  c->add_option("--infeasible-per-kind", synth->options.infeasible_per_kind, "infeasible clips per defect")
      ->capture_default_str();
  c->add_flag("--no-infeasible", synth->no_infeasible, "leave out the labelled infeasible clips");
  std::string kinds_help = "only these feasible kinds:";
  for (const auto& k : SynthKinds()) kinds_help += " " + k;
  c->add_option("--kinds", synth->options.kinds, kinds_help);
  commands.push_back({c, [synth] { return RunSynth(*synth); }});
}

void AddConcatCommand(CLI::App& motion, Commands& commands) {
  auto concat = std::make_shared<ConcatArgs>();
  CLI::App* c = motion.add_subcommand(
      "concat", "play a dataset's clips back to back as one clip (a teleoperation session)");
  c->add_option("input", concat->input, "dataset (.h5)")->required();
  c->add_option("--out", concat->out, "output dataset (.h5) with the one clip")->required();
  c->add_option("--split", concat->split, "only the clips of this split (default: all)");
  c->add_option("--name", concat->name, "the clip's name")->capture_default_str();
  c->add_option("--blend", concat->blend_s, "s of blend from one clip's last pose to the next one's first")
      ->capture_default_str();
  commands.push_back({c, [concat] { return RunConcat(*concat); }});
}

void AddMergeCommand(CLI::App& motion, Commands& commands) {
  auto merge = std::make_shared<MergeArgs>();
  CLI::App* c = motion.add_subcommand(
      "merge", "join datasets, e.g. the outputs of clean --shard i/n (with their reports)");
  c->add_option("inputs", merge->inputs, "datasets (.h5)")->required();
  c->add_option("--out", merge->out, "output dataset (.h5)")->required();
  c->add_option("--reports", merge->reports, "the shards' report folders (clean --report), to join them too");
  c->add_option("--report-out", merge->report_out, "where the joined report goes");
  commands.push_back({c, [merge] { return RunMerge(*merge); }});
}

void AddBenchMotionCommand(CLI::App& bench, Commands& commands) {
  auto b = std::make_shared<BenchArgs>();
  CLI::App* c = bench.add_subcommand("motion", "import/derivation rate and batched reference-query rate");
  b->robot.Add(c);
  c->add_option("dataset", b->dataset, "dataset (.h5)")->required();
  c->add_option("--envs", b->envs, "batch size of the queries")->capture_default_str();
  c->add_option("--rounds", b->rounds, "query rounds")->capture_default_str();
  c->add_option("--repeat", b->repeat, "hold the dataset's clips this many times over (a large library)")
      ->capture_default_str();
  commands.push_back({c, [b] { return RunBench(*b); }});
}

void AddBenchAmoCommand(CLI::App& bench, Commands& commands) {
  auto amo_motions = std::make_shared<std::string>("runs/data/g1_default.h5");
  auto amo_samples = std::make_shared<int>(200);
  auto amo_seed = std::make_shared<unsigned long>(1);
  CLI::App* c = bench.add_subcommand(
      "amo", "AMO's double-support solve: time per sample, share solved and held, reach");
  c->add_option("--arm-motions", *amo_motions, "dataset whose frames give the arm poses")->capture_default_str();
  c->add_option("--samples", *amo_samples, "commands drawn from AMO's ranges")->capture_default_str();
  c->add_option("--seed", *amo_seed, "random seed")->capture_default_str();
  commands.push_back(
      {c, [amo_motions, amo_samples, amo_seed] { return BenchDoubleSupport(*amo_motions, *amo_samples, *amo_seed); }});
}

}  // namespace

void AddMotionCommands(CLI::App& app, CLI::App& bench, Commands& commands) {
  CLI::App* motion = app.add_subcommand("motion", "motion datasets: import, retarget, inspect, check, generate, merge, concat");
  motion->require_subcommand(1);

  AddImportCommand(*motion, commands);
  AddInfoCommand(*motion, commands);
  AddRestampCommand(*motion, commands);
  AddCheckCommand(*motion, commands);
  AddSynthCommand(*motion, commands);
  AddConcatCommand(*motion, commands);
  AddMergeCommand(*motion, commands);
  AddRetargetCommands(*motion, bench, commands);
  AddBenchMotionCommand(bench, commands);
  AddBenchAmoCommand(bench, commands);
}

}  // namespace mimicpool
