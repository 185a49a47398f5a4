#include "trainer/cli/retarget_cli.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>

#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/threads.h"
#include "motion_data/g1_csv.h"
#include "motion_data/motion_check.h"
#include "motion_data/motion_dataset.h"
#include "motion_data/retarget/retargeter.h"
#include "trainer/cli/motion_cli.h"
#include "trainer/cli/robot_cli.h"

namespace mimicpool {
namespace {

struct RetargetArgs {
  RobotOptions robot;
  std::string format = "bvh";
  std::string skeleton;
  std::vector<std::string> skeleton_overrides;
  std::vector<std::string> inputs;
  std::string out;
  SplitRule split;
  RetargetOptions options;
  bool no_contacts = false;
  std::string trace_dir;
};

// One CSV per clip: the per-frame trace (feet, human and robot key points), for plots.
void WriteTrace(const std::string& dir, const std::string& clip, const RetargetReport& r) {
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/" + clip + ".csv";
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp);
    if (!out) throw Error(tmp + ": cannot write");
    for (size_t c = 0; c < r.trace_columns.size(); ++c) out << (c ? "," : "") << r.trace_columns[c];
    out << "\n";
    const size_t w = r.trace_columns.size();
    char buf[32];
    for (size_t i = 0; i < r.trace.size(); ++i) {
      std::snprintf(buf, sizeof buf, "%.5f", r.trace[i]);
      out << buf << ((i + 1) % w ? "," : "\n");
    }
    out.close();
    if (!out) throw Error(path + ": write failed (disk full?)");
  });
}

struct ClipResult {
  std::string file;
  std::optional<MotionClip> clip;
  RetargetReport report;
  ClipCheck check;
  std::string error;
};

// Retargets every file in parallel (one clip per task); failures are kept per clip.
std::vector<ClipResult> RetargetFiles(const Retargeter& retargeter, const std::vector<std::string>& files,
                                      const RetargetOptions& options, bool check, Progress* progress) {
  std::vector<ClipResult> results(files.size());
  std::mutex mutex;
  int64_t done = 0;
  tbb::parallel_for(
      size_t{0}, files.size(),
      [&](size_t i) {
        ClipResult& r = results[i];
        r.file = files[i];
        try {
          const BvhClip bvh = ReadBvh(files[i]);
          r.clip = retargeter.Retarget(bvh, options, &r.report);
          if (check) r.check = CheckClip(retargeter.robot(), *r.clip);
        } catch (const Error& e) {
          r.clip.reset();
          r.error = e.what();
        }
        if (progress) {
          std::lock_guard<std::mutex> lock(mutex);
          progress->Update(++done);
        }
      },
      tbb::simple_partitioner());
  return results;
}

// What the summary of a retarget run counts.
struct RetargetTally {
  int failed = 0, warned = 0;
  std::map<std::string, int> split_clips;
  long frames = 0, source_frames = 0;
};

// Prints the table of the retargeted clips (a row each, with its notes and check warnings) and moves each
// clip into `ds` with its split and a name unique in it, writing its trace when `options.trace`.
RetargetTally AddRetargetedClips(const std::vector<std::string>& splits, const RetargetOptions& options,
                                 const std::string& trace_dir, std::vector<ClipResult>* results, MotionDataset* ds) {
  RetargetTally tally;
  std::set<std::string> names;
  std::printf("%-40s %7s %7s %6s %6s %8s %8s %7s %7s %s\n", "clip", "source", "frames", "scale", "height", "err_mean",
              "err_max", "stance", "h_fixes", "check");
  for (size_t i = 0; i < results->size(); ++i) {
    ClipResult& r = (*results)[i];
    if (!r.clip) {
      ++tally.failed;
      continue;
    }
    MotionClip& c = *r.clip;
    c.split = splits[i];
    ++tally.split_clips[c.split];
    std::string name = c.name;
    for (int k = 2; names.count(name); ++k) name = c.name + "_" + std::to_string(k);
    c.name = name;
    names.insert(name);
    tally.frames += r.report.frames;
    tally.source_frames += r.report.source_frames;
    tally.warned += !r.check.warnings.empty();
    std::printf("%-40s %7d %7d %6.3f %5.2fm %6.1fmm %6.1fmm %7d %7d %s (%s)\n", c.name.c_str(), r.report.source_frames,
                r.report.frames, r.report.scale, r.report.height_m, 1e3 * r.report.mean_error_m,
                1e3 * r.report.max_error_m, r.report.stance_frames, r.report.height_fixes,
                r.check.broken             ? "BROKEN"
                : r.check.warnings.empty() ? "OK"
                                           : "WARN",
                r.report.worst_point.c_str());
    if (r.report.dropped_first_frame)
      std::printf("    note: frame 0 is a calibration pose (it jumps to frame 1); dropped\n");
    for (const std::string& w : r.check.warnings) std::printf("    warning: %s\n", w.c_str());
    if (options.trace) WriteTrace(trace_dir, c.name, r.report);
    ds->clips.push_back(std::move(c));
  }
  return tally;
}

int RunRetarget(const RetargetArgs& a) {
  if (a.format != "bvh") throw Error("--format: only 'bvh' is supported, got '" + a.format + "'");
  if (!(a.options.fps > 0)) throw Error("--fps: expected a frame rate > 0");
  if (a.options.height_m < 0) throw Error("--height: expected the performer's height in metres (> 0)");
  auto robot = a.robot.Load();
  Retargeter retargeter(robot, LoadSkeletonMap(a.skeleton, a.skeleton_overrides));
  const std::vector<std::string> files = ExpandInputs(a.inputs, ".bvh");
  const std::vector<std::string> splits = AssignSplits(a.split, files);
  RetargetOptions options = a.options;
  options.contacts = !a.no_contacts;
  options.trace = !a.trace_dir.empty();
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress("retarget", static_cast<int64_t>(files.size()), "clips");
  std::vector<ClipResult> results = RetargetFiles(retargeter, files, options, true, &progress);
  progress.Finish();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  MotionDataset ds;
  ds.robot = robot->config().name;
  ds.joint_names = robot->config().joint_names;
  const RetargetTally tally = AddRetargetedClips(splits, options, a.trace_dir, &results, &ds);
  std::printf(
      "\n%zu of %zu clips retargeted (%d with check warnings), %ld source frames -> %ld frames at %.0f fps, "
      "in %.1f s (%.0f frames/s on %d threads)\n",
      ds.clips.size(), results.size(), tally.warned, tally.source_frames, tally.frames, options.fps, seconds,
      tally.frames / seconds, ConfiguredThreads());
  std::string by_split;
  for (const auto& [name, count] : tally.split_clips)
    by_split += (by_split.empty() ? "" : ", ") + std::to_string(count) + " " + name;
  if (!by_split.empty()) std::printf("splits: %s\n", by_split.c_str());
  std::vector<ClipCheck> checks;
  for (const ClipResult& r : results)
    if (r.clip) checks.push_back(r.check);
  const std::string shares = WarningShares(checks);
  if (!shares.empty()) std::printf("clips with each check warning:\n%s", shares.c_str());
  for (const ClipResult& r : results)
    if (!r.clip) std::fprintf(stderr, "mimicpool motion retarget: failed: %s\n", r.error.c_str());
  if (!ds.clips.empty()) {
    WriteDataset(a.out, ds);
    std::printf("wrote %s\n", a.out.c_str());
  } else {
    std::fprintf(stderr, "mimicpool motion retarget: no clip converted; %s not written\n", a.out.c_str());
  }
  if (tally.failed > 0) {
    std::fprintf(stderr, "mimicpool motion retarget: %d of %zu files failed\n", tally.failed, results.size());
    return 1;
  }
  return 0;
}

struct BenchArgs {
  RobotOptions robot;
  std::string skeleton;
  std::vector<std::string> inputs;
  double fps = 50;
  int repeat = 3;
};

// Retargeted frames per second on 1 thread and on every configured thread, in one run.
int RunBench(const BenchArgs& a) {
  auto robot = a.robot.Load();
  Retargeter retargeter(robot, LoadSkeletonMap(a.skeleton));
  const std::vector<std::string> files = ExpandInputs(a.inputs, ".bvh");
  RetargetOptions options;
  options.fps = a.fps;
  std::vector<int> thread_counts = {1};
  if (ConfiguredThreads() > 1) thread_counts.push_back(ConfiguredThreads());
  std::printf("retarget bench: %zu files, %s, output %.0f fps, best of %d\n\n", files.size(), a.skeleton.c_str(), a.fps,
              a.repeat);
  std::printf("| threads | output frames/s | per thread | source frames/s | speed-up |\n|---|---|---|---|---|\n");
  double base = 0;
  for (int threads : thread_counts) {
    tbb::task_arena arena(threads);
    double best = 1e30;
    long frames = 0, source = 0;
    for (int rep = 0; rep < a.repeat; ++rep) {
      const auto t0 = std::chrono::steady_clock::now();
      std::vector<ClipResult> results;
      arena.execute([&] { results = RetargetFiles(retargeter, files, options, false, nullptr); });
      best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      frames = source = 0;
      for (const ClipResult& r : results) {
        if (!r.clip) throw Error(r.error);
        frames += r.report.frames;
        source += r.report.source_frames;
      }
    }
    const double rate = frames / best;
    if (threads == 1) base = rate;
    std::printf("| %d | %.0f | %.0f | %.0f | %.2fx |\n", threads, rate, rate / threads, source / best, rate / base);
  }
  std::printf("\n(BVH reading, forward kinematics, IK and contact cleanup included; `motion check` excluded)\n");
  return 0;
}

}  // namespace

void AddRetargetCommands(CLI::App& motion, CLI::App& bench, Commands& commands) {
  auto r = std::make_shared<RetargetArgs>();
  CLI::App* c = motion.add_subcommand("retarget", "retarget motion capture (BVH) to the robot: a dataset (.h5)");
  r->robot.Add(c);
  c->add_option("--format", r->format, "input format: bvh")->capture_default_str();
  c->add_option("--skeleton", r->skeleton, "skeleton map (configs/retarget/<skeleton>.toml)")->required();
  c->add_option("--skeleton-set", r->skeleton_overrides, "override a skeleton map value, e.g. skeleton.unit_m=0.01");
  c->add_option("--out", r->out, "output dataset (.h5)")->required();
  c->add_option("--fps", r->options.fps, "output frame rate")->capture_default_str();
  c->add_option("--height", r->options.height_m,
                "the performer's height in m: scale by robot height / this instead of the skeleton map's rule");
  AddSplitOptions(c, &r->split);
  c->add_flag("--no-contacts", r->no_contacts, "plain IK: no stance pinning or root height fix (for comparisons)");
  c->add_option("--trace", r->trace_dir, "write <clip>.csv per clip here: feet and key points per frame, for plots");
  c->add_option("inputs", r->inputs, "BVH files or folders")->required();
  commands.push_back({c, [r] { return RunRetarget(*r); }});

  auto b = std::make_shared<BenchArgs>();
  c = bench.add_subcommand("retarget", "retargeted frames/s on 1 thread and on -j threads");
  b->robot.Add(c);
  c->add_option("--skeleton", b->skeleton, "skeleton map")->required();
  c->add_option("--fps", b->fps, "output frame rate")->capture_default_str();
  c->add_option("--repeat", b->repeat, "timed repetitions (best is reported)")->capture_default_str();
  c->add_option("inputs", b->inputs, "BVH files or folders")->required();
  commands.push_back({c, [b] { return RunBench(*b); }});
}

}  // namespace mimicpool
