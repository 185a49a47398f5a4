#include "motion_data/amo/amo_dataset_build.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/files.h"
#include "envs/common/progress.h"
#include "envs/common/seed.h"
#include "envs/common/stop_signal.h"
#include "envs/common/threads.h"
#include "motion_data/amo/amo_dataset.h"
#include "motion_data/amo/amo_sampler.h"

namespace mimicpool {
namespace {

constexpr const char* kJournalMagic = "mimicpool-amo-journal 1";

// One finished sample as the journal stores it: its index, the row's values and a checksum, so that a
// record torn by a kill is recognised and dropped on resume.
struct Record {
  uint64_t index = 0;
  AmoSample sample;
};

size_t RecordBytes(int arms) { return 8 + 8 * (kAmoInputs + arms + kAmoOutputs + kAmoResiduals) + 2 + 8; }

std::vector<unsigned char> Encode(const Record& r, int arms) {
  std::vector<unsigned char> b(RecordBytes(arms));
  unsigned char* p = b.data();
  const auto put = [&](const void* v, size_t n) {
    std::memcpy(p, v, n);
    p += n;
  };
  put(&r.index, 8);
  put(r.sample.inputs.data(), 8 * kAmoInputs);
  put(r.sample.arm_q.data(), 8 * arms);
  put(r.sample.lower.data(), 8 * kAmoOutputs);
  put(r.sample.residuals.data(), 8 * kAmoResiduals);
  put(&r.sample.solved, 1);
  put(&r.sample.held, 1);
  const uint64_t sum = ChecksumBytes(b.data(), b.size() - 8);
  put(&sum, 8);
  return b;
}

bool Decode(const unsigned char* p, int arms, Record* r) {
  const size_t n = RecordBytes(arms);
  uint64_t sum = 0;
  std::memcpy(&sum, p + n - 8, 8);
  if (sum != ChecksumBytes(p, n - 8)) return false;
  const auto get = [&](void* v, size_t k) {
    std::memcpy(v, p, k);
    p += k;
  };
  get(&r->index, 8);
  r->sample.inputs.resize(kAmoInputs);
  r->sample.arm_q.resize(arms);
  r->sample.lower.resize(kAmoOutputs);
  r->sample.residuals.resize(kAmoResiduals);
  get(r->sample.inputs.data(), 8 * kAmoInputs);
  get(r->sample.arm_q.data(), 8 * arms);
  get(r->sample.lower.data(), 8 * kAmoOutputs);
  get(r->sample.residuals.data(), 8 * kAmoResiduals);
  get(&r->sample.solved, 1);
  get(&r->sample.held, 1);
  return true;
}

// Reads the journal's finished samples; a torn or damaged tail (a killed run) is cut off. Refuses a journal
// started with other options, since resuming it would mix two datasets.
std::vector<Record> ReadJournal(const std::string& path, const std::string& key, int arms) {
  std::ifstream in(path, std::ios::binary);
  std::string magic, stored_key;
  std::getline(in, magic);
  std::getline(in, stored_key);
  if (magic != kJournalMagic)
    throw Error(path + ": not an AMO dataset journal (expected \"" + kJournalMagic +
                "\" on line 1); remove it or pass --restart");
  if (stored_key != key)
    throw Error(path + ": the interrupted run had other options (" + stored_key + "; now " + key +
                "): run the same command to resume it, or pass --restart to start over");
  const std::streamoff header = in.tellg();
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t n = RecordBytes(arms);
  std::vector<Record> records;
  size_t good = 0;
  for (; good + n <= bytes.size(); good += n) {
    Record r;
    if (!Decode(bytes.data() + good, arms, &r)) break;
    records.push_back(std::move(r));
  }
  if (good != bytes.size()) {
    std::fprintf(stderr, "amo dataset: %s: dropping a damaged tail of %zu bytes (a killed run)\n", path.c_str(),
                 bytes.size() - good);
    std::filesystem::resize_file(path, header + static_cast<std::streamoff>(good));
  }
  return records;
}

struct Summary {
  size_t rows = 0, solved = 0, held = 0;
};

std::string Percent(size_t a, size_t b) {
  char t[32];
  std::snprintf(t, sizeof t, "%.1f%%", b ? 100.0 * a / b : 0.0);
  return t;
}

std::string Report(const AmoDataset& ds, const AmoSampler& sampler, const AmoDatasetOptions& o, double wall_s,
                   double solve_s, size_t solved_now) {
  std::ostringstream r;
  char line[256];
  size_t solved = 0, held = 0, checked = 0;
  for (size_t i = 0; i < ds.rows(); ++i) {
    solved += ds.solved[i];
    held += ds.held[i] == 1;
    checked += ds.held[i] != -1;
  }
  r << "AMO dataset " << o.out << ": " << ds.rows() << " samples, seed " << ds.seed << ", arms from " << ds.arm_sources
    << " (" << sampler.arm_frames() << " frames)\n";
  r << "commands: height " << o.ranges.height[0] << ".." << o.ranges.height[1] << " m, roll " << o.ranges.roll[0]
    << ".." << o.ranges.roll[1] << ", pitch " << o.ranges.pitch[0] << ".." << o.ranges.pitch[1] << ", yaw "
    << o.ranges.yaw[0] << ".." << o.ranges.yaw[1] << " rad\n";
  r << "solved " << solved << " (" << Percent(solved, ds.rows()) << ")";
  if (o.hold_s > 0)
    r << "; held " << o.hold_s << " s in MuJoCo under PD with the torque limits: " << held << " of " << checked
      << " solved (" << Percent(held, checked) << ")";
  r << "\n";
  if (solved_now) {
    std::snprintf(line, sizeof line,
                  "this run: %zu samples in %s on %d threads, %.2f ms of solve+hold per sample per thread\n",
                  solved_now, FormatDuration(wall_s).c_str(), ConfiguredThreads(), 1e3 * solve_s / solved_now);
    r << line;
  }
  // Residuals of the solved rows: median and worst.
  r << "residuals of solved samples (median / worst):";
  for (int k = 0; k < kAmoResiduals; ++k) {
    std::vector<double> v;
    for (size_t i = 0; i < ds.rows(); ++i)
      if (ds.solved[i]) v.push_back(ds.residuals[i * kAmoResiduals + k]);
    if (v.empty()) break;
    std::sort(v.begin(), v.end());
    const bool margin = k == kAmoResiduals - 1;  // the CoM margin: worst is the smallest
    std::snprintf(line, sizeof line, " %s %.4f / %.4f%s", kAmoResidualNames[k], v[v.size() / 2],
                  margin ? v.front() : v.back(), k + 1 < kAmoResiduals ? "," : "");
    r << line;
  }
  r << "\n";
  // The torso range reached: the extreme commands among samples that solved and held (AMO's Table III reports
  // yaw +-1.55, pitch -0.45..1.57, roll +-0.47 rad for its policy), and the share solved per tenth of each range.
  const char* axis[3] = {"yaw", "pitch", "roll"};
  r << "torso range of solved" << (o.hold_s > 0 ? " and held" : "")
    << " samples (AMO Table III: yaw -1.55..1.55, pitch -0.45..1.57, roll -0.47..0.47 rad):\n";
  for (int a = 0; a < 3; ++a) {
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    int bins_total[10] = {0}, bins_ok[10] = {0};
    const std::vector<double>& range = a == 0 ? o.ranges.yaw : a == 1 ? o.ranges.pitch : o.ranges.roll;
    for (size_t i = 0; i < ds.rows(); ++i) {
      const double v = ds.inputs[i * kAmoInputs + 1 + a];
      const bool ok = ds.solved[i] && (o.hold_s <= 0 || ds.held[i] == 1);
      const int bin =
          range[1] > range[0] ? std::clamp(static_cast<int>(10 * (v - range[0]) / (range[1] - range[0])), 0, 9) : 0;
      ++bins_total[bin];
      bins_ok[bin] += ok;
      if (ok) lo = std::min(lo, v), hi = std::max(hi, v);
    }
    std::snprintf(line, sizeof line, "  %-5s %6.2f .. %5.2f rad; solved per tenth of the range:", axis[a], lo, hi);
    r << line;
    for (int b = 0; b < 10; ++b) r << " " << (bins_total[b] ? std::to_string(100 * bins_ok[b] / bins_total[b]) : "-");
    r << " %\n";
  }
  // The same for one axis alone (the others 0, height 0.75 m, default arms): the largest command solved in
  // each direction, found by bisection; this is the figure to set beside Table III.
  if (!o.reach_scan) return r.str();
  r << "single-axis reach (others 0, height 0.75 m, default arms):";
  for (int a = 0; a < 3; ++a) {
    const auto [lo, hi] = sampler.SingleAxisReach(a);
    std::snprintf(line, sizeof line, " %s %.2f..%.2f%s", axis[a], lo, hi, a < 2 ? "," : " rad\n");
    r << line;
  }
  return r.str();
}

// Throws Error naming the option that is out of range.
void CheckOptions(const AmoDatasetOptions& o) {
  if (o.samples < 1) throw Error("amo dataset --samples: expected at least 1, got " + std::to_string(o.samples));
  if (!(o.hold_s >= 0)) throw Error("amo dataset --hold: expected seconds >= 0");
  if (o.out.empty()) throw Error("amo dataset --out: expected a file name");
  o.ranges.Check();
}

// The samples an interrupted run left in the journal; none when it starts a new journal (none there, or
// --restart).
std::vector<Record> OpenJournal(const std::string& journal, const std::string& key, int arms, bool restart) {
  std::vector<Record> done;
  if (!restart && std::filesystem::exists(journal)) {
    done = ReadJournal(journal, key, arms);
    std::fprintf(stderr, "amo dataset: resuming %s: %zu samples already solved\n", journal.c_str(), done.size());
  } else {
    std::ofstream j(journal, std::ios::binary | std::ios::trunc);
    j << kJournalMagic << "\n" << key << "\n";
    if (!j) throw Error(journal + ": cannot write the journal");
  }
  return done;
}

// The indices below `samples` that `done` lacks, in increasing order.
std::vector<uint64_t> MissingSamples(const std::vector<Record>& done, int samples) {
  std::vector<char> have(samples, 0);
  for (const Record& r : done)
    if (r.index < static_cast<uint64_t>(samples)) have[r.index] = 1;
  std::vector<uint64_t> todo;
  for (int i = 0; i < samples; ++i)
    if (!have[i]) todo.push_back(i);
  return todo;
}

// The dataset of the finished samples in index order; a journal's sample past --samples is left out.
AmoDataset CollectDataset(const AmoSampler& sampler, const AmoDatasetOptions& o, std::vector<Record> done) {
  std::sort(done.begin(), done.end(), [](const Record& a, const Record& b) { return a.index < b.index; });
  AmoDataset ds;
  ds.robot = sampler.robot().config().name;
  ds.joint_names = sampler.robot().config().joint_names;
  ds.seed = o.seed;
  ds.arm_sources = sampler.arm_sources();
  for (const Record& r : done) {
    if (r.index >= static_cast<uint64_t>(o.samples)) continue;
    const AmoSample& s = r.sample;
    ds.inputs.insert(ds.inputs.end(), s.inputs.begin(), s.inputs.end());
    ds.arm_q.insert(ds.arm_q.end(), s.arm_q.begin(), s.arm_q.end());
    ds.lower.insert(ds.lower.end(), s.lower.begin(), s.lower.end());
    ds.residuals.insert(ds.residuals.end(), s.residuals.begin(), s.residuals.end());
    ds.solved.push_back(s.solved);
    ds.held.push_back(s.held);
  }
  return ds;
}

}  // namespace

void AmoCommandRanges::Check() const {
  const auto check = [](const char* name, const std::vector<double>& r) {
    if (r.size() != 2) throw Error(std::string("amo dataset --") + name + ": expected MIN MAX");
    if (!std::isfinite(r[0]) || !std::isfinite(r[1]))
      throw Error(std::string("amo dataset --") + name + ": expected finite values");
    if (r[0] > r[1])
      throw Error(std::string("amo dataset --") + name + ": MIN " + std::to_string(r[0]) + " is above MAX " +
                  std::to_string(r[1]));
  };
  check("height", height);
  check("roll", roll);
  check("pitch", pitch);
  check("yaw", yaw);
  if (height[0] <= 0) throw Error("amo dataset --height: expected heights above 0 m");
}

int BuildAmoDataset(const AmoDatasetOptions& o) {
  CheckOptions(o);
  const AmoSampler sampler(o.robot_config, o.arm_motions, o.ranges, o.seed, o.hold_s);
  const int arms = sampler.arm_joints();
  const std::string journal = o.out + ".journal";
  const std::string key = sampler.Key();

  std::vector<Record> done = OpenJournal(journal, key, arms, o.restart);
  const std::vector<uint64_t> todo = MissingSamples(done, o.samples);

  std::FILE* jf = std::fopen(journal.c_str(), "ab");
  if (!jf) throw Error(journal + ": cannot append to the journal");
  std::mutex mu;
  Progress progress("amo dataset", static_cast<int64_t>(todo.size()), "samples");
  size_t finished = 0;
  double solve_s = 0;
  std::string write_error;
  std::atomic<bool> stopped_early{false};
  const auto t0 = std::chrono::steady_clock::now();
  {
    StopOnSignal stop;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, todo.size(), 8), [&](const tbb::blocked_range<size_t>& br) {
      for (size_t k = br.begin(); k != br.end(); ++k) {
        if (StopOnSignal::requested() || stopped_early) return;
        const auto s0 = std::chrono::steady_clock::now();
        Record r{todo[k], sampler.Solve(todo[k])};
        const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count();
        const std::vector<unsigned char> bytes = Encode(r, arms);
        std::lock_guard<std::mutex> lock(mu);
        if (std::fwrite(bytes.data(), 1, bytes.size(), jf) != bytes.size() || std::fflush(jf) != 0)
          write_error = journal + ": cannot write the journal (disk full?)";
        done.push_back(std::move(r));
        solve_s += dt;
        progress.Update(static_cast<int64_t>(++finished));
        if (o.stop_after > 0 && finished >= static_cast<size_t>(o.stop_after)) stopped_early = true;
      }
    });
    if (std::fclose(jf) != 0 && write_error.empty()) write_error = journal + ": cannot close the journal";
    if (!write_error.empty()) throw Error(write_error);
    if (StopOnSignal::requested() || stopped_early) {
      std::fprintf(stderr, "amo dataset: interrupted: %zu of %d samples are in %s; run the same command to resume\n",
                   done.size(), o.samples, journal.c_str());
      return 130;
    }
  }
  progress.Finish();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const AmoDataset ds = CollectDataset(sampler, o, std::move(done));
  WriteAmoDataset(o.out, ds);
  const std::string report = Report(ds, sampler, o, wall_s, solve_s, finished);
  std::filesystem::path rp(o.out);
  rp.replace_extension();
  const std::string report_path = rp.string() + "_report.txt";
  WriteTextAtomically(report_path, report);
  std::filesystem::remove(journal);
  std::printf("%swrote %s and %s\n", report.c_str(), o.out.c_str(), report_path.c_str());
  return 0;
}

}  // namespace mimicpool
