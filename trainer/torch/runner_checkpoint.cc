// Runner checkpoints: what a run saves and restores for an exact resume, for one process or many (rank 0
// writes one file holding every rank's own state; on resume it sends the file to the other ranks).
#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include "envs/common/checksum.h"
#include "envs/common/error.h"
#include "envs/common/files.h"
#include "motion_data/motion_library.h"
#include "trainer/torch/distributed.h"
#include "trainer/torch/runner.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

torch::Tensor BytesTensor(const std::string& s) {
  return torch::from_blob(const_cast<char*>(s.data()), {static_cast<int64_t>(s.size())}, torch::kUInt8).clone();
}
std::string TensorBytes(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return std::string(reinterpret_cast<const char*>(c.data_ptr<uint8_t>()), static_cast<size_t>(c.numel()));
}
torch::Tensor DoubleTensor(const std::vector<double>& v) {
  return torch::tensor(v.empty() ? std::vector<double>{} : v, torch::kFloat64);
}
std::vector<double> TensorDoubles(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat64).contiguous();
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

// A hash of every parameter's bits (FNV-1a over the float words, 62 bits so that it can be negated).
int64_t ParameterChecksum(ActorCritic& model) {
  uint64_t h = 1469598103934665603ULL;
  for (const torch::Tensor& p : model->parameters()) {
    const torch::Tensor c = p.detach().contiguous();
    const uint32_t* w = reinterpret_cast<const uint32_t*>(c.data_ptr<float>());
    for (int64_t i = 0; i < c.numel(); ++i) h = (h ^ w[i]) * 1099511628211ULL;
  }
  return static_cast<int64_t>(h >> 2);
}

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

void Runner::SaveCheckpoint(int iteration) {
  const std::string path = run_dir_ + "/checkpoint.pt";
  // What each process owns alone: its envs, its clip sampler, its random stream, its recent episodes.
  auto write_local = [&](torch::serialize::OutputArchive& ar) {
    ar.write("pool_state", BytesTensor(pool_.pool->SaveState()));
    ar.write("difficulty", DoubleTensor(task_->motions() ? task_->motions()->difficulty() : std::vector<double>{}));
    ar.write("segment_failures",
             DoubleTensor(task_->motions() ? task_->motions()->segments().state() : std::vector<double>{}));
    ar.write("generator", at::detail::getDefaultCPUGenerator().get_state());
    ar.write("recent_lengths", DoubleTensor(std::vector<double>(recent_lengths_.begin(), recent_lengths_.end())));
    ar.write("recent_returns", DoubleTensor(std::vector<double>(recent_returns_.begin(), recent_returns_.end())));
  };
  std::vector<std::string> rank_states;
  if (dist_) {
    // Data parallelism keeps one set of weights on every rank, bit for bit; prove it at every checkpoint.
    const int64_t h = ParameterChecksum(model_);
    torch::Tensor hs = torch::tensor({h, -h}, torch::kInt64);
    dist_->AllReduceMax(hs);
    if (hs[0].item<int64_t>() != h || hs[1].item<int64_t>() != -h)
      throw Error("iteration " + std::to_string(iteration) + ": the ranks' parameters differ (checksums " +
                  std::to_string(h) + " here, up to " + std::to_string(hs[0].item<int64_t>()) +
                  " elsewhere); the data-parallel update lost sync");
    char line[160];
    std::snprintf(line, sizeof line, "iteration %d: parameters identical on all %d ranks (checksum %016llx)", iteration,
                  world(), static_cast<unsigned long long>(h));
    Log(line);
    torch::serialize::OutputArchive local;
    write_local(local);
    std::ostringstream os;
    local.save_to(os);
    rank_states = dist_->GatherBytes(os.str());
    if (!dist_->is_root()) return;
  }
  torch::serialize::OutputArchive ar;
  torch::serialize::OutputArchive m, opt;
  model_->save(m);
  ar.write("model", m);
  ppo_->optimizer().Save(opt);
  ar.write("optimizer", opt);
  ar.write("iteration", torch::tensor(static_cast<int64_t>(iteration)));
  ar.write("env_steps", torch::tensor(static_cast<int64_t>(env_steps_)));
  ar.write("learning_rate", torch::tensor(ppo_->learning_rate(), torch::kFloat64));
  const double train_s = earlier_train_s_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start_).count();
  ar.write("train_seconds", torch::tensor(train_s, torch::kFloat64));
  if (dist_) {
    ar.write("world_size", torch::tensor(static_cast<int64_t>(world())));
    for (int r = 0; r < world(); ++r) ar.write("rank_state_" + std::to_string(r), BytesTensor(rank_states[r]));
  } else {
    write_local(ar);
  }
  ar.write("config", BytesTensor(setup_.config.Dump()));
  ar.write("mining_failures", DoubleTensor(mining_failures_));
  std::ostringstream os;
  ar.save_to(os);
  WriteCheckpointFile(path, os.str());
  const int every = setup_.train.run.snapshot_every;
  if (every > 0 && iteration % every == 0) {
    fs::create_directories(run_dir_ + "/snapshots");
    WriteCheckpointFile(run_dir_ + "/snapshots/iteration_" + std::to_string(iteration) + ".pt", os.str());
  }
}

std::string Runner::ReadCheckpointOnRanks(const std::string& path, const std::string& missing) {
  // Rank 0 reads the file and sends it to the others: they need no shared file system.
  std::string bytes, problem;
  if (is_root()) {
    if (!fs::exists(path))
      problem = missing;
    else
      bytes = ReadCheckpointFile(path);
  }
  if (dist_) {
    problem = dist_->BroadcastBytes(problem);
    if (problem.empty()) bytes = dist_->BroadcastBytes(bytes);
  }
  if (!problem.empty()) throw Error(problem);
  return bytes;
}

void Runner::InitFrom(const std::string& from) {
  const std::string path = fs::is_directory(from) ? from + "/checkpoint.pt" : from;
  const std::string bytes = ReadCheckpointOnRanks(path, "run.init_from: " + path + ": no such checkpoint");
  try {
    torch::serialize::InputArchive ar, opt;
    ar.load_from(bytes.data(), bytes.size());
    LoadModuleChecked(ar, *model_, setup_.config.Dump(), "its networks do not fit this run's");
    ar.read("optimizer", opt);
    ppo_->optimizer().Load(opt);
    torch::Tensor t;
    ar.read("learning_rate", t);
    ppo_->set_learning_rate(t.item<double>());
    torch::Tensor it, seconds;
    ar.read("iteration", it);
    const double minutes = ar.try_read("train_seconds", seconds) ? seconds.item<double>() / 60 : std::nan("");
    Log("initialised from " + path + ": its networks, normaliser and optimiser after " +
        std::to_string(it.item<int64_t>()) + " iterations" +
        (std::isnan(minutes) ? std::string() : " (" + FormatMetric(minutes) + " minutes of training)"));
  } catch (const c10::Error& e) {
    throw Error("run.init_from: " + path + ": cannot read the checkpoint (" +
                std::string(e.what_without_backtrace()).substr(0, 300) + ")");
  } catch (const Error& e) {
    throw Error("run.init_from: " + path + ": " + e.what());
  }
}

int Runner::LoadCheckpoint() {
  const std::string path = run_dir_ + "/checkpoint.pt";
  const std::string bytes = ReadCheckpointOnRanks(path, run_dir_ + ": no checkpoint.pt to resume from");
  try {
    torch::serialize::InputArchive ar;
    ar.load_from(bytes.data(), bytes.size());
    torch::serialize::InputArchive opt;
    LoadModuleChecked(ar, *model_, setup_.config.Dump(), "its networks do not fit this run's");
    ar.read("optimizer", opt);
    ppo_->optimizer().Load(opt);
    // A fresh tensor per entry: read() into a defined tensor would try to resize its storage.
    auto get = [](torch::serialize::InputArchive& a, const std::string& key) {
      torch::Tensor t;
      a.read(key, t);
      return t;
    };
    const int iteration = static_cast<int>(get(ar, "iteration").item<int64_t>());
    env_steps_ = get(ar, "env_steps").item<int64_t>();
    ppo_->set_learning_rate(get(ar, "learning_rate").item<double>());
    torch::Tensor train_s;  // absent in checkpoints from before the budget counted over resumes
    earlier_train_s_ = ar.try_read("train_seconds", train_s) ? train_s.item<double>() : 0.0;
    torch::Tensor saved_world;
    const int64_t processes = ar.try_read("world_size", saved_world) ? saved_world.item<int64_t>() : 1;
    if (processes != world())
      throw Error("written by a run of " + std::to_string(processes) + " process(es), this run has " +
                  std::to_string(world()) + "; resume it with " + std::to_string(processes) +
                  " (--processes, or the launcher's WORLD_SIZE): each process's envs and random stream are part of "
                  "the exact resume");
    torch::serialize::InputArchive rank_ar;
    if (dist_) {
      const std::string mine = TensorBytes(get(ar, "rank_state_" + std::to_string(dist_->rank())));
      rank_ar.load_from(mine.data(), mine.size());
    }
    torch::serialize::InputArchive& local = dist_ ? rank_ar : ar;
    pool_.pool->LoadState(TensorBytes(get(local, "pool_state")));
    if (task_->motions()) {
      task_->motions()->set_difficulty(TensorDoubles(get(local, "difficulty")));
      // Checkpoints from before segment sampling have no such state: uniform start times were all they had.
      torch::Tensor segments;
      if (local.try_read("segment_failures", segments)) task_->motions()->segments().set_state(TensorDoubles(segments));
    }
    at::Generator gen = at::detail::getDefaultCPUGenerator();
    gen.set_state(get(local, "generator"));
    const auto lengths = TensorDoubles(get(local, "recent_lengths"));
    const auto returns = TensorDoubles(get(local, "recent_returns"));
    recent_lengths_.assign(lengths.begin(), lengths.end());
    recent_returns_.assign(returns.begin(), returns.end());
    torch::Tensor failures;
    if (ar.try_read("mining_failures", failures)) mining_failures_ = TensorDoubles(failures);
    if (!mining_failures_.empty()) {
      if (static_cast<int>(mining_failures_.size()) != task_->motions()->num_clips())
        throw Error("mining failure counts are for " + std::to_string(mining_failures_.size()) +
                    " clips, the run has " + std::to_string(task_->motions()->num_clips()));
      ApplyMiningBoost();
    }
    return iteration;
  } catch (const c10::Error& e) {
    throw Error(path + ": cannot restore the checkpoint (" + std::string(e.what_without_backtrace()).substr(0, 300) +
                ")");
  } catch (const Error& e) {
    throw Error(path + ": cannot restore the checkpoint: " + e.what());
  }
}

}  // namespace mimicpool
