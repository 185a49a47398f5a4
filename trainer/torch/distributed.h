// Data-parallel training over processes and machines through LibTorch's c10d with the Gloo backend (the
// engine torch.distributed and rsl_rl's multi-GPU training use): rendezvous from the standard launcher
// variables, the few collectives the trainer needs, and failure handling that never blocks for ever.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <torch/torch.h>

namespace c10d {
class Store;
class ProcessGroupGloo;
}  // namespace c10d

namespace mimicpool {

// Who this process is in a multi-process run, from the environment.
struct DistEnv {
  int rank = 0, world = 1, local_rank = 0;
  std::string master_addr;
  int master_port = 0;
  bool agent_store = false;  // torchrun's agent already hosts the store (TORCHELASTIC_USE_AGENT_STORE)
  std::string store_prefix;  // torchrun's per-attempt key prefix
  std::string source;        // which variables were read, for messages
  bool distributed() const { return world > 1; }
};

// Reads RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR, MASTER_PORT (torchrun, or set by hand); without them
// Slurm's SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID (MASTER_ADDR and MASTER_PORT still needed). None of
// them: a single process (world 1). Inconsistent values are an Error naming the variable.
DistEnv ReadDistEnv(const std::function<const char*(const char*)>& get_env);
DistEnv ReadDistEnv();  // from this process's environment

class Distributed {
 public:
  // Joins the group: rank 0 hosts the rendezvous store (unless torchrun's agent does), every rank connects
  // to MASTER_ADDR:MASTER_PORT. A rank that cannot reach it within `timeout_s` gets an Error naming the
  // address and port. Every later collective that waits longer than `timeout_s` for a peer (dead or hung)
  // ends this process with a message naming the failed rank.
  Distributed(const DistEnv& env, double timeout_s);
  ~Distributed();
  Distributed(const Distributed&) = delete;
  Distributed& operator=(const Distributed&) = delete;

  int rank() const { return env_.rank; }
  int world() const { return env_.world; }
  bool is_root() const { return env_.rank == 0; }
  const DistEnv& env() const { return env_; }

  // In place, over all ranks; the result is bitwise identical on every rank (Gloo's ring reduces each
  // chunk once and sends the result around).
  void AllReduceSum(torch::Tensor& t);
  void AllReduceMax(torch::Tensor& t);
  void Broadcast(torch::Tensor& t, int root = 0);
  // `root`'s bytes, on every rank.
  std::string BroadcastBytes(const std::string& bytes, int root = 0);
  // On rank 0: every rank's bytes in rank order; elsewhere: empty.
  std::vector<std::string> GatherBytes(const std::string& bytes);
  void Barrier();
  // Records this rank's error in the store, so that the others name it when they fail (best effort).
  void ReportFailure(const std::string& message);

 private:
  void Wait(const char* op, const std::function<void()>& run);
  [[noreturn]] void Fail(const char* op, const std::string& what);
  std::string Diagnose();
  void Beat();

  DistEnv env_;
  double timeout_s_;
  c10::intrusive_ptr<c10d::Store> store_;       // the rendezvous store (this rank's client)
  c10::intrusive_ptr<c10d::Store> beat_store_;  // a second client for the heartbeat thread
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg_;
  std::atomic<bool> stop_beat_{false};
  std::thread beat_;
};

// The process's group: null in a single-process run. Joined once, on the first call that finds the
// launcher's variables (train, distill, clean); later calls return the same group.
Distributed* JoinWorld(double timeout_s);
Distributed* World();

// `--processes K` on one machine: starts K ranks of this binary with `args` (after the binary's name),
// RANK/WORLD_SIZE/LOCAL_RANK and a free loopback MASTER_PORT, each with `threads_per_rank` threads;
// forwards SIGINT/SIGTERM to them and returns the worst exit status. A rank that outlives a failed one
// by more than `timeout_s` + 30 s is killed.
int LaunchLocalRanks(int processes, int threads_per_rank, const std::vector<std::string>& args, double timeout_s);

}  // namespace mimicpool
