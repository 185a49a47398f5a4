#include "trainer/torch/episode_stats.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "envs/common/error.h"
#include "envs/common/files.h"

namespace fs = std::filesystem;

namespace mimicpool {

InfoSlots InfoSlots::Of(const EnvSpec& spec) {
  InfoSlots s;
  for (size_t i = 0; i < spec.info_names.size(); ++i) {
    const std::string& n = spec.info_names[i];
    const int k = static_cast<int>(i);
    if (n == "done")
      s.done = k;
    else if (n == "time_out")
      s.time_out = k;
    else if (n == "episode_length")
      s.length = k;
    else if (n == "episode_return")
      s.ret = k;
    else if (n == "physics_reset")
      s.physics = k;
    else if (n.rfind("step/", 0) == 0)
      s.step.push_back(k), s.step_names.push_back(n.substr(5));
    else if (n.rfind("rew/", 0) == 0)
      s.rew.push_back(k), s.rew_names.push_back(n.substr(4));
    else if (n.rfind("term/", 0) == 0)
      s.term.push_back(k), s.term_names.push_back(n.substr(5));
  }
  const std::pair<const char*, int> required[] = {{"done", s.done},
                                                  {"time_out", s.time_out},
                                                  {"episode_length", s.length},
                                                  {"episode_return", s.ret},
                                                  {"physics_reset", s.physics}};
  for (const auto& [name, index] : required)
    if (index < 0)
      throw Error(std::string("task: its info names lack \"") + name +
                  "\" (envs/tasks/task.h lists what every task writes)");
  return s;
}

EpisodeStats::EpisodeStats(const InfoSlots& s)
    : terms(s.rew.size(), 0.0), reasons(s.term.size(), 0.0), step_sums(s.step.size(), 0.0) {}

bool EpisodeStats::Add(const InfoSlots& s, const float* info) {
  physics_resets += info[s.physics] > 0;
  if (info[s.physics] == 0) {
    for (size_t k = 0; k < s.step.size(); ++k) step_sums[k] += info[s.step[k]];
    ++step_count;
  }
  if (info[s.done] == 0) return false;
  ++episodes;
  time_outs += info[s.time_out] > 0;
  length += info[s.length];
  ret += info[s.ret];
  for (size_t k = 0; k < s.rew.size(); ++k) terms[k] += info[s.rew[k]];
  for (size_t k = 0; k < s.term.size(); ++k) reasons[k] += info[s.term[k]];
  return true;
}

std::vector<double> EpisodeStats::Pack() const {
  std::vector<double> v = {static_cast<double>(episodes),
                           static_cast<double>(time_outs),
                           length,
                           ret,
                           reward_sum,
                           static_cast<double>(reward_count),
                           static_cast<double>(physics_resets),
                           static_cast<double>(step_count)};
  for (const auto* part : {&terms, &reasons, &step_sums}) v.insert(v.end(), part->begin(), part->end());
  return v;
}

void EpisodeStats::Unpack(const std::vector<double>& g) {
  episodes = static_cast<int>(g[0]);
  time_outs = static_cast<int>(g[1]);
  length = g[2];
  ret = g[3];
  reward_sum = g[4];
  reward_count = static_cast<long>(g[5]);
  physics_resets = static_cast<long>(g[6]);
  step_count = static_cast<long>(g[7]);
  size_t k = 8;
  for (auto* part : {&terms, &reasons, &step_sums})
    for (double& x : *part) x = g[k++];
}

std::string FormatMetric(double v) {
  if (!std::isfinite(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

MetricsLog::MetricsLog(std::string path, const InfoSlots& slots, const std::vector<std::string>& extra)
    : path_(std::move(path)) {
  header_ = {"iteration", "env_steps", "samples_per_s", "collect_s", "learn_s", "mean_reward"};
  for (const std::string& n : slots.step_names) header_.push_back("mean_" + n);
  for (const char* h : {"episodes", "mean_episode_length", "mean_episode_return"}) header_.push_back(h);
  for (const std::string& n : slots.rew_names) header_.push_back("rew/" + n);
  header_.push_back("term/time_out");
  for (const std::string& n : slots.term_names) header_.push_back("term/" + n);
  for (const char* h : {"surrogate_loss", "value_loss", "entropy", "teacher_kl", "imitation_mse", "kl_lambda",
                        "learning_rate", "kl", "action_std", "bad_updates", "physics_resets", "mining_failed_clips"})
    header_.push_back(h);
  header_.insert(header_.end(), extra.begin(), extra.end());
}

void MetricsLog::Open(bool resume, int iteration) {
  std::string head;
  for (size_t i = 0; i < header_.size(); ++i) head += (i ? "," : "") + header_[i];
  if (resume && fs::exists(path_)) {
    // Keep the rows up to the checkpoint: rows written after it are recomputed identically.
    std::istringstream in(ReadText(path_));
    std::string line, kept;
    std::getline(in, line);
    if (line != head)
      throw Error(path_ +
                  ": columns differ from this version's (or ppo.symmetry or network.estimator_targets was switched, "
                  "which adds or drops the symmetry_loss or estimator_loss column); cannot resume into it");
    kept = line + "\n";
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      char* end = nullptr;
      const long row_iteration = std::strtol(line.c_str(), &end, 10);
      if (end == line.c_str() || *end != ',') throw Error(path_ + ": damaged row '" + line.substr(0, 40) + "'");
      if (row_iteration <= iteration) kept += line + "\n";
    }
    WriteTextAtomically(path_, kept);
    out_.open(path_, std::ios::app);
  } else {
    out_.open(path_, std::ios::trunc);
    out_ << head << "\n";
  }
  if (!out_) throw Error(path_ + ": cannot open for writing");
}

std::vector<std::string> MetricsLog::StatsColumns(const EpisodeStats& st) const {
  const double eps = std::max(1, st.episodes);
  auto per_episode = [&](double v) { return FormatMetric(st.episodes ? v / eps : std::nan("")); };
  std::vector<std::string> row = {FormatMetric(st.reward_sum / std::max(1L, st.reward_count))};
  for (double v : st.step_sums) row.push_back(FormatMetric(st.step_count ? v / st.step_count : std::nan("")));
  row.push_back(std::to_string(st.episodes));
  row.push_back(FormatMetric(st.recent_length));
  row.push_back(FormatMetric(st.recent_return));
  for (double v : st.terms) row.push_back(per_episode(v));
  row.push_back(per_episode(st.time_outs));
  for (double v : st.reasons) row.push_back(per_episode(v));
  return row;
}

void MetricsLog::Write(const std::vector<std::string>& row) {
  for (size_t i = 0; i < row.size(); ++i) out_ << (i ? "," : "") << row[i];
  out_ << "\n";
  out_.flush();
  if (!out_) throw Error(path_ + ": write failed (disk full?)");
}

}  // namespace mimicpool
