// Runner checkpoints: what a run saves and restores for an exact resume, for one process or many (rank 0
// writes one file holding every rank's own state; on resume it sends the file to the other ranks).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "envs/common/error.h"
#include "motion_data/motion_library.h"
#include "trainer/torch/distributed.h"
#include "trainer/torch/runner.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

torch::Tensor BytesTensor(const std::string& s) {
  return torch::from_blob(const_cast<char*>(s.data()), {static_cast<int64_t>(s.size())}, torch::kUInt8).clone();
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

}  // namespace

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
