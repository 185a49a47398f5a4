#include "trainer/torch/run_dir.h"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/files.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {
RunSetup SetupFrom(Config config, const std::vector<std::string>& overrides) {
  RunSetup s{std::move(config), {}, {}};
  s.config.ApplyOverrides(overrides);
  ParseTaskSections(s.config);
  s.train = ParseTrainConfig(s.config);
  s.config.CheckAllUsed();
  return s;
}
}  // namespace

RunSetup LoadRunSetup(const std::string& path, const std::vector<std::string>& overrides) {
  return SetupFrom(Config::Load(ResolveDataPath(path)), overrides);
}

RunSetup RunSetupFromText(const std::string& text, const std::string& name) {
  return SetupFrom(Config::FromString(text, name), {});
}

namespace {

// The critic row's columns of network.estimator_targets, term after term.
std::vector<int64_t> EstimatorColumns(const Task& task, const TrainConfig& train) {
  std::vector<int64_t> cols;
  if (train.network.estimator_targets.empty()) return cols;
  const ObsGroup& critic = task.layout().group(train.run.critic_group);
  if (train.run.critic_group == train.run.actor_group)
    throw Error("network.estimator_targets: the actor reads the critic's group \"" + critic.name +
                "\" already, so there is nothing to estimate (an estimator serves a student whose critic reads "
                "privileged terms)");
  for (const std::string& name : train.network.estimator_targets) {
    int offset = 0;
    const ObsTerm* term = nullptr;
    for (const ObsTerm& t : critic.terms) {
      if (t.name == name) {
        term = &t;
        break;
      }
      offset += t.dim;
    }
    if (!term) {
      std::string terms;
      for (const ObsTerm& t : critic.terms) terms += (terms.empty() ? "" : ", ") + t.name;
      throw Error("network.estimator_targets: the critic's group \"" + critic.name + "\" has no term \"" + name +
                  "\" (" + terms + ")");
    }
    for (int k = 0; k < term->dim; ++k) cols.push_back(offset + k);
  }
  return cols;
}

}  // namespace

ActorCritic MakeActorCritic(const Task& task, const TrainConfig& train) {
  const EnvSpec& spec = task.spec();
  std::string groups;
  for (const ObsGroupSpec& g : spec.obs_groups) groups += (groups.empty() ? "" : ", ") + g.name;
  const int a = spec.GroupIndex(train.run.actor_group), c = spec.GroupIndex(train.run.critic_group);
  if (a < 0)
    throw Error("run.actor_group: the " + task.name() + " task has no observation group \"" + train.run.actor_group +
                "\" (" + groups + ")");
  if (c < 0)
    throw Error("run.critic_group: the " + task.name() + " task has no observation group \"" + train.run.critic_group +
                "\" (" + groups + ")");
  ActorCritic m(spec.obs_groups[a].dim, spec.obs_groups[c].dim, spec.action_dim, train.network,
                EstimatorColumns(task, train));
  m->shared_normalizer = a == c;
  return m;
}

LoadedPolicy LoadRunPolicy(const std::string& run_dir, const std::string& checkpoint) {
  const std::string cfg = run_dir + "/config.toml";
  const std::string ckpt = checkpoint.empty() ? run_dir + "/checkpoint.pt" : checkpoint;
  if (!fs::exists(cfg)) throw Error(run_dir + ": not a run directory (no config.toml)");
  if (!fs::exists(ckpt))
    throw Error(checkpoint.empty() ? run_dir + ": no checkpoint.pt (the run saved none yet)" : ckpt + ": no such file");
  LoadedPolicy p{LoadRunSetup(cfg, {}), nullptr, nullptr, 0};
  TaskOptions no_data;
  no_data.load_motions = false;
  p.task = MakeTask(p.setup.config, no_data);
  p.model = MakeActorCritic(*p.task, p.setup.train);
  torch::serialize::InputArchive ar;
  const std::string bytes = ReadCheckpointFile(ckpt);
  try {
    ar.load_from(bytes.data(), bytes.size());
    LoadModuleChecked(ar, *p.model, p.setup.config.Dump(), ckpt + ": its networks do not fit " + cfg);
    torch::Tensor it;
    ar.read("iteration", it);
    p.iteration = static_cast<int>(it.item<int64_t>());
  } catch (const c10::Error& e) {
    throw Error(ckpt + ": cannot read the checkpoint (" + std::string(e.what_without_backtrace()).substr(0, 200) + ")");
  }
  p.model->eval();
  return p;
}

std::string TensorBytes(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return std::string(reinterpret_cast<const char*>(c.data_ptr<uint8_t>()), static_cast<size_t>(c.numel()));
}

namespace {

constexpr const char* kCheckpointTag = "mimicpool-checkpoint fnv1a64";

// "section.key" -> value text of a config dump (toml++'s: "[a.b]" headers, "key = value" lines).
std::map<std::string, std::string> DumpEntries(const std::string& dump) {
  std::map<std::string, std::string> out;
  std::istringstream in(dump);
  std::string line, section, last;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line[0] == '[') {
      section = line.substr(1, line.find(']') - 1) + ".";
      continue;
    }
    const size_t eq = line.find(" = ");
    if (line[0] == ' ' && !last.empty()) {
      out[last] += " " + line.substr(line.find_first_not_of(' '));  // a multi-line value goes on
    } else if (eq != std::string::npos) {
      last = section + line.substr(0, eq);
      out[last] = line.substr(eq + 3);
    }
  }
  return out;
}

// What says most about a mismatch comes first: the task, the robot, the networks, the observations.
int Rank(const std::string& key) {
  if (key == "task.name") return -1;
  for (const char* s : {"task.", "robot.", "network.", "observations."})
    if (key.rfind(s, 0) == 0) return 0;
  return 1;
}

// The settings that differ between two configs' dumps ("network.actor_hidden = [64] there, [512] here; ..."),
// at most `max` of them; "" when they are the same.
std::string ConfigDifferences(const std::string& there, const std::string& here, int max = 6) {
  const auto a = DumpEntries(there), b = DumpEntries(here);
  std::vector<std::pair<int, std::string>> lines;
  for (const auto& [k, v] : a) {
    const auto it = b.find(k);
    if (it == b.end() || it->second != v)
      lines.push_back({Rank(k), k + " = " + v + " there, " + (it == b.end() ? "(unset)" : it->second) + " here"});
  }
  for (const auto& [k, v] : b)
    if (!a.count(k)) lines.push_back({Rank(k), k + " = (unset) there, " + v + " here"});
  std::stable_sort(lines.begin(), lines.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  std::string out;
  for (size_t i = 0; i < lines.size() && static_cast<int>(i) < max; ++i) out += (i ? "; " : "") + lines[i].second;
  if (static_cast<int>(lines.size()) > max) out += "; and " + std::to_string(lines.size() - max) + " more";
  return out;
}

// The first parameter or buffer of `model` that `archive` (a saved module) lacks or holds with another shape,
// "" if every one fits.
std::string ModuleArchiveMismatch(torch::serialize::InputArchive& archive, torch::nn::Module& model,
                                  const std::string& prefix = "") {
  auto shape = [](const torch::Tensor& t) {
    std::string s = "[";
    for (int64_t i = 0; i < t.dim(); ++i) s += (i ? ", " : "") + std::to_string(t.size(i));
    return s + "]";
  };
  auto check = [&](const std::string& name, const torch::Tensor& mine, bool buffer) -> std::string {
    torch::Tensor saved;
    if (!archive.try_read(name, saved, buffer)) return prefix + name + ": not in the checkpoint";
    if (saved.sizes() != mine.sizes())
      return prefix + name + ": " + shape(saved) + " in the checkpoint, " + shape(mine) + " here";
    return "";
  };
  for (const auto& p : model.named_parameters(/*recurse=*/false))
    if (std::string m = check(p.key(), p.value(), false); !m.empty()) return m;
  for (const auto& b : model.named_buffers(/*recurse=*/false))
    if (std::string m = check(b.key(), b.value(), true); !m.empty()) return m;
  for (const auto& c : model.named_children()) {
    torch::serialize::InputArchive sub;
    if (!archive.try_read(c.key(), sub)) return prefix + c.key() + ": not in the checkpoint";
    if (std::string m = ModuleArchiveMismatch(sub, *c.value(), prefix + c.key() + "."); !m.empty()) return m;
  }
  return "";
}

}  // namespace

void LoadModuleChecked(torch::serialize::InputArchive& checkpoint, torch::nn::Module& model,
                       const std::string& here_config, const std::string& what) {
  torch::serialize::InputArchive m;
  checkpoint.read("model", m);
  if (const std::string mismatch = ModuleArchiveMismatch(m, model); !mismatch.empty()) {
    torch::Tensor saved;
    const std::string diff =
        checkpoint.try_read("config", saved) ? ConfigDifferences(TensorBytes(saved), here_config) : "";
    throw Error(what + " (" + mismatch + ")" + (diff.empty() ? "" : "; it was written for another config: " + diff));
  }
  model.load(m);
}

void WriteCheckpointFile(const std::string& path, const std::string& archive_bytes) {
  char header[96];
  std::snprintf(header, sizeof header, "%s %016" PRIx64 " %zu\n", kCheckpointTag,
                ChecksumBytes(archive_bytes.data(), archive_bytes.size()), archive_bytes.size());
  WriteTextAtomically(path, header + archive_bytes);
}

std::string ReadCheckpointFile(const std::string& path) {
  std::string bytes = ReadText(path);
  const size_t tag = std::strlen(kCheckpointTag);
  if (bytes.compare(0, tag, kCheckpointTag) != 0) return bytes;  // a run from before the header
  const size_t eol = bytes.find('\n');
  uint64_t want_sum = 0, want_size = 0;
  if (eol == std::string::npos || eol > 80 ||
      std::sscanf(bytes.c_str() + tag, " %16" SCNx64 " %" SCNu64, &want_sum, &want_size) != 2)
    throw Error(path + ": damaged: its header line is unreadable");
  bytes.erase(0, eol + 1);
  if (bytes.size() != want_size)
    throw Error(path + ": truncated or damaged: " + std::to_string(bytes.size()) + " bytes, expected " +
                std::to_string(want_size) + " (a copy cut short?)");
  if (ChecksumBytes(bytes.data(), bytes.size()) != want_sum)
    throw Error(path + ": damaged: its checksum does not match (some bytes changed since it was written)");
  return bytes;
}

}  // namespace mimicpool
