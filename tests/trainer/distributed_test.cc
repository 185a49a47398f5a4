// Data-parallel training over processes (c10d + Gloo over loopback): the launcher variables, the
// collectives and the normaliser merge in-process (one thread per rank), then whole runs through the binary:
// exact reproduction and resume, learning, distillation, clean's shards, a killed, a hung and an
// interrupted rank, a killed launcher, and bad launches.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "envs/common/files.h"
#include "motion_data/motion_dataset.h"
#include "test_util.h"
#include "trainer/metrics_csv.h"
#include "trainer/torch/distributed.h"
#include "trainer/torch/policy.h"
#include "trainer/torch/ppo.h"

namespace fs = std::filesystem;

namespace mimicpool {
namespace {

using ::mimicpool::testing::DeterministicRows;
using ::mimicpool::testing::ErrorOf;
using ::mimicpool::testing::ExpectSmokeRunLearned;
using ::mimicpool::testing::RunCommand;
using Clock = std::chrono::steady_clock;

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

// ---- the launcher's variables ----

DistEnv FromMap(const std::map<std::string, std::string>& vars) {
  return ReadDistEnv([&](const char* k) -> const char* {
    auto it = vars.find(k);
    return it == vars.end() ? nullptr : it->second.c_str();
  });
}

TEST(DistEnvVars, NoneMeansOneProcess) {
  const DistEnv e = FromMap({});
  EXPECT_FALSE(e.distributed());
  EXPECT_EQ(e.world, 1);
  EXPECT_EQ(e.rank, 0);
  EXPECT_FALSE(FromMap({{"RANK", "0"}, {"WORLD_SIZE", "1"}}).distributed());
}

TEST(DistEnvVars, TorchrunAndSlurmVariables) {
  DistEnv e = FromMap({{"RANK", "3"}, {"WORLD_SIZE", "8"}, {"LOCAL_RANK", "1"}, {"MASTER_ADDR", "node7"}, {"MASTER_PORT", "29500"}});
  EXPECT_TRUE(e.distributed());
  EXPECT_EQ(e.rank, 3);
  EXPECT_EQ(e.world, 8);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.master_addr, "node7");
  EXPECT_EQ(e.master_port, 29500);
  EXPECT_FALSE(e.agent_store);
  // torchrun's agent hosts the store; its workers' keys carry the restart attempt.
  e = FromMap({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "a"}, {"MASTER_PORT", "1"},
               {"TORCHELASTIC_USE_AGENT_STORE", "True"}, {"TORCHELASTIC_RESTART_COUNT", "2"}});
  EXPECT_TRUE(e.agent_store);
  EXPECT_EQ(e.store_prefix, "/worker/attempt_2");
  // Slurm's variables stand in when torch's are absent.
  e = FromMap({{"SLURM_PROCID", "5"}, {"SLURM_NTASKS", "6"}, {"SLURM_LOCALID", "2"}, {"MASTER_ADDR", "n1"}, {"MASTER_PORT", "4000"}});
  EXPECT_EQ(e.rank, 5);
  EXPECT_EQ(e.world, 6);
  EXPECT_EQ(e.local_rank, 2);
  EXPECT_NE(e.source.find("SLURM"), std::string::npos);
}

TEST(DistEnvVars, BadValuesNameTheVariable) {
  const std::map<std::string, std::string> master = {{"MASTER_ADDR", "127.0.0.1"}, {"MASTER_PORT", "29500"}};
  auto with = [&](std::map<std::string, std::string> v) {
    v.insert(master.begin(), master.end());
    return ErrorOf([&] { FromMap(v); });
  };
  EXPECT_NE(with({{"RANK", "0"}, {"WORLD_SIZE", "0"}}).find("WORLD_SIZE='0'"), std::string::npos);
  EXPECT_NE(with({{"RANK", "2"}, {"WORLD_SIZE", "2"}}).find("RANK=2: a rank must be below WORLD_SIZE=2"), std::string::npos);
  EXPECT_NE(with({{"RANK", "-1"}, {"WORLD_SIZE", "2"}}).find("RANK='-1'"), std::string::npos);
  EXPECT_NE(with({{"RANK", "one"}, {"WORLD_SIZE", "2"}}).find("RANK='one'"), std::string::npos);
  EXPECT_NE(with({{"WORLD_SIZE", "2"}}).find("RANK is not"), std::string::npos);
  EXPECT_NE(with({{"RANK", "1"}}).find("WORLD_SIZE is not"), std::string::npos);
  EXPECT_NE(ErrorOf([] { FromMap({{"RANK", "1"}, {"WORLD_SIZE", "2"}}); }).find("needs MASTER_ADDR and MASTER_PORT"),
            std::string::npos);
  EXPECT_NE(with({{"RANK", "1"}, {"WORLD_SIZE", "2"}, {"MASTER_PORT", "70000"}}).find("MASTER_PORT='70000'"), std::string::npos);
}

// ---- collectives, one thread per rank in this process ----

// Runs fn(group) on `world` ranks of one group, each in its own thread.
void OnRanks(int world, const std::function<void(Distributed&)>& fn) {
  const int port = FreePort();
  std::vector<std::thread> threads;
  std::vector<std::string> errors(world);
  for (int r = 0; r < world; ++r)
    threads.emplace_back([&, r] {
      try {
        DistEnv e;
        e.rank = r;
        e.world = world;
        e.master_addr = "127.0.0.1";
        e.master_port = port;
        Distributed d(e, 30);
        fn(d);
        d.Barrier();
      } catch (const std::exception& ex) {
        errors[r] = ex.what();
      }
    });
  for (auto& t : threads) t.join();
  for (int r = 0; r < world; ++r) EXPECT_EQ(errors[r], "") << "rank " << r;
}

TEST(DistributedGroup, CollectivesAgreeAcrossRanks) {
  torch::set_num_threads(1);
  std::vector<std::vector<std::string>> gathered(3);
  std::vector<std::string> broadcast(3);
  std::vector<double> sums(3), maxes(3);
  OnRanks(3, [&](Distributed& d) {
    torch::Tensor s = torch::tensor({1.0 + d.rank()}, torch::kFloat64);
    d.AllReduceSum(s);
    sums[d.rank()] = s.item<double>();
    torch::Tensor m = torch::tensor({static_cast<double>(10 * d.rank())}, torch::kFloat64);
    d.AllReduceMax(m);
    maxes[d.rank()] = m.item<double>();
    broadcast[d.rank()] = d.BroadcastBytes(d.rank() == 1 ? std::string("from rank one\0!", 15) : "", 1);
    gathered[d.rank()] = d.GatherBytes(std::string(static_cast<size_t>(d.rank() * 3), static_cast<char>('a' + d.rank())));
  });
  for (int r = 0; r < 3; ++r) {
    EXPECT_EQ(sums[r], 6.0);
    EXPECT_EQ(maxes[r], 20.0);
    EXPECT_EQ(broadcast[r], std::string("from rank one\0!", 15));
  }
  ASSERT_EQ(gathered[0].size(), 3u);
  EXPECT_EQ(gathered[0][0], "");
  EXPECT_EQ(gathered[0][1], "bbb");
  EXPECT_EQ(gathered[0][2], "cccccc");
  EXPECT_TRUE(gathered[1].empty());
}

TEST(DistributedGroup, NormalizerMergeEqualsTheStatisticsOfTheConcatenatedData) {
  torch::set_num_threads(1);
  const int dim = 5;
  const std::vector<int> rows = {4, 9, 17};
  torch::manual_seed(7);
  std::vector<std::vector<torch::Tensor>> batches(3);  // [rank][update]
  for (int r = 0; r < 3; ++r)
    for (int u = 0; u < 2; ++u) batches[r].push_back(torch::randn({rows[r] + u, dim}) * (r + 1) + r);
  std::vector<Normalizer> per_rank;
  for (int r = 0; r < 3; ++r) per_rank.emplace_back(dim);
  OnRanks(3, [&](Distributed& d) {
    for (int u = 0; u < 2; ++u) per_rank[d.rank()]->Update(batches[d.rank()][u], &d);
  });
  Normalizer whole(dim);
  for (int u = 0; u < 2; ++u) whole->Update(torch::cat({batches[0][u], batches[1][u], batches[2][u]}));
  for (int r = 0; r < 3; ++r) {
    EXPECT_EQ(per_rank[r]->count(), whole->count());
    EXPECT_TRUE(torch::allclose(per_rank[r]->mean(), whole->mean(), 1e-12, 1e-12)) << "rank " << r;
    EXPECT_TRUE(torch::allclose(per_rank[r]->std(), whole->std(), 1e-12, 1e-12)) << "rank " << r;
    // Every rank holds the same statistics, bit for bit.
    EXPECT_TRUE(torch::equal(per_rank[r]->mean(), per_rank[0]->mean()));
    EXPECT_TRUE(torch::equal(per_rank[r]->std(), per_rank[0]->std()));
  }
  // Several batches accumulated, then one fold (one all-reduce), with a rank that has nothing to add.
  OnRanks(3, [&](Distributed& d) {
    if (d.rank() != 1)
      for (int u = 0; u < 2; ++u) per_rank[d.rank()]->Accumulate(batches[d.rank()][u] * 0.5 - 1);
    per_rank[d.rank()]->Fold(&d);
  });
  whole->Update(torch::cat({batches[0][0], batches[0][1], batches[2][0], batches[2][1]}) * 0.5 - 1);
  for (int r = 0; r < 3; ++r) {
    EXPECT_EQ(per_rank[r]->count(), whole->count());
    EXPECT_TRUE(torch::allclose(per_rank[r]->mean(), whole->mean(), 1e-12, 1e-12)) << "rank " << r;
    EXPECT_TRUE(torch::allclose(per_rank[r]->std(), whole->std(), 1e-12, 1e-12)) << "rank " << r;
    EXPECT_TRUE(torch::equal(per_rank[r]->mean(), per_rank[0]->mean()));
  }
}

TEST(DistributedGroup, PpoUpdatesKeepEveryRanksParametersBitwiseIdentical) {
  torch::set_num_threads(1);
  NetworkConfig nc;
  nc.actor_hidden = {32, 16};
  nc.critic_hidden = {32, 16};
  PpoConfig pc;
  pc.epochs = 3;
  pc.minibatches = 2;
  const int world = 2, T = 8, N = 6, obs = 10, act = 4;
  std::vector<ActorCritic> models;
  std::vector<RolloutStorage> storages;
  for (int r = 0; r < world; ++r) {
    torch::manual_seed(11);  // the same initial weights, as the runner's broadcast ensures
    models.emplace_back(obs, obs, act, nc);
    // Different data on each rank.
    torch::manual_seed(100 + r);
    RolloutStorage s(T, N, obs, obs, act, true);
    s.actor_obs = torch::randn({T, N, obs});
    s.mu = torch::randn({T, N, act}) * 0.1;
    s.sigma = torch::ones({T, N, act});
    s.actions = s.mu + torch::randn({T, N, act});
    s.log_probs = models.back()->LogProb(s.mu.reshape({T * N, act}), s.actions.reshape({T * N, act})).reshape({T, N}).detach();
    s.values = torch::randn({T, N});
    s.returns = torch::randn({T, N});
    s.advantages = torch::randn({T, N}) * (r + 1);
    storages.push_back(s);
  }
  const torch::Tensor before = torch::cat({models[0]->parameters()[0].detach().reshape(-1).clone()});
  std::vector<double> rates(world);
  OnRanks(world, [&](Distributed& d) {
    Ppo ppo(models[d.rank()], pc, &d);
    for (int k = 0; k < 2; ++k) ppo.Update(storages[d.rank()]);
    rates[d.rank()] = ppo.learning_rate();
  });
  const auto p0 = models[0]->parameters(), p1 = models[1]->parameters();
  ASSERT_EQ(p0.size(), p1.size());
  for (size_t i = 0; i < p0.size(); ++i) EXPECT_TRUE(torch::equal(p0[i], p1[i])) << "parameter " << i;
  EXPECT_EQ(rates[0], rates[1]) << "the KL-adaptive rate follows the global KL";
  EXPECT_FALSE(torch::equal(before, p0[0].detach().reshape(-1))) << "the update moved the weights";
}

TEST(DistributedGroup, AnUnreachableRendezvousNamesAddressAndPort) {
  DistEnv e;
  e.rank = 1;
  e.world = 2;
  e.master_addr = "127.0.0.1";
  e.master_port = FreePort();
  // It gives up after its own 2 s timeout and says so (a hang would be ended by ctest's timeout).
  const std::string err = ErrorOf([&] { Distributed d(e, 2.0); });
  EXPECT_NE(err.find("cannot reach the rendezvous store at 127.0.0.1:" + std::to_string(e.master_port)), std::string::npos) << err;
  EXPECT_NE(err.find("within 2.0"), std::string::npos) << err;
}

// ---- whole runs through the binary ----

std::string Bin() { return MIMICPOOL_BINARY; }

int CountLines(const std::string& path) {
  std::ifstream in(path);
  int n = 0;
  for (std::string line; std::getline(in, line);) n += !line.empty();
  return n;
}

// A child process running `command` through the shell (exec'd via env, so its pid is the command's).
struct Child {
  pid_t pid = -1;
  int status = -1;
  explicit Child(const std::string& command) {
    pid = fork();
    if (pid == 0) {
      execl("/bin/sh", "sh", "-c", ("exec env " + command).c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  // True once it has ended (its exit status is then in `status`).
  bool Ended() {
    int st = 0;
    if (status < 0 && waitpid(pid, &st, WNOHANG) == pid) status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return status >= 0;
  }
  // Exit status, or -1 if it has not ended within `seconds`.
  int Wait(double seconds) {
    const auto t0 = Clock::now();
    while (!Ended() && std::chrono::duration<double>(Clock::now() - t0).count() < seconds)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    return status;
  }
  ~Child() {
    if (!Ended()) {
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
    }
  }
};

// Waits until `path` has at least `lines` lines (a metrics header plus rows); false after `seconds` or
// when `child` ends first.
bool WaitForLines(const std::string& path, int lines, double seconds, Child& child) {
  const auto t0 = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - t0).count() < seconds && !child.Ended()) {
    if (fs::exists(path) && CountLines(path) >= lines) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

class DistributedRuns : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = ::mimicpool::testing::FreshSuiteDir("dist");
    data_ = root_ + "/motions.h5";
    std::string out;
    ASSERT_EQ(RunCommand(Bin() + " motion synth --kinds stand --kinds arm_raise_one --clips-per-kind 2 --infeasible-per-kind 1 --out " +
                             data_,
                         &out),
              0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string Config() { return ResolveDataPath("tests/testdata/teacher_smoke.toml"); }
  static std::string Common() { return "'motion.datasets=[\"" + data_ + "\"]' ppo.num_envs=8 ppo.steps_per_env=8"; }
  // `train` of a new run, with `extra` before the subcommand's options (e.g. "-j2").
  static std::string Train(const std::string& run, const std::string& args) {
    return Bin() + " -j2 train --config " + Config() + " --runs-root " + root_ + " --run " + run + " " + Common() + " " + args;
  }
  // The launcher's variables for rank r of 2 on `port`.
  static std::string Rank(int r, int port) {
    return "RANK=" + std::to_string(r) + " WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " ";
  }
  // A stopped run resumes on 2 ranks at the iteration it stopped after, and trains 2 more.
  static void ExpectResumesOnTwoRanksAt(const std::string& run, int rows) {
    std::string out;
    ASSERT_EQ(
        RunCommand(Bin() + " -j2 train --processes 2 --resume " + run + " run.iterations=" + std::to_string(rows + 2),
                   &out),
        0)
        << out;
    EXPECT_NE(out.find("resumed " + run + " at iteration " + std::to_string(rows)), std::string::npos) << out;
  }
  static std::string root_, data_;
};
std::string DistributedRuns::root_, DistributedRuns::data_;

TEST_F(DistributedRuns, TwoRanksReproduceThemselvesResumeExactlyAndStayIdentical) {
  std::string out;
  ASSERT_EQ(RunCommand(Train("a", "--processes 2 run.iterations=6 run.checkpoint_every=2"), &out), 0) << out;
  ASSERT_EQ(RunCommand(Train("b", "--processes 2 run.iterations=6 run.checkpoint_every=2"), &out), 0) << out;
  ASSERT_EQ(RunCommand(Train("c", "--processes 2 run.iterations=3 run.checkpoint_every=2"), &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --processes 2 --resume " + root_ + "/c run.iterations=6", &out), 0) << out;
  const auto a = DeterministicRows(root_ + "/a/metrics.csv");
  ASSERT_EQ(a.size(), 7u);
  EXPECT_EQ(a, DeterministicRows(root_ + "/b/metrics.csv")) << "same seed, same processes: same numbers";
  EXPECT_EQ(a, DeterministicRows(root_ + "/c/metrics.csv")) << "3 + resume + 3 equals 6 in one go";
  // env_steps counts both ranks: 2 x 8 envs x 8 steps per iteration.
  EXPECT_EQ(a[1].substr(0, a[1].find(',', 2) + 1), "1,128,");
  const std::string log = ReadText(root_ + "/a/train.log");
  EXPECT_NE(log.find("2 processes x 8 envs x 8 steps = 128 samples per iteration"), std::string::npos) << log;
  for (int it : {2, 4, 6})
    EXPECT_NE(log.find("iteration " + std::to_string(it) + ": parameters identical on all 2 ranks"), std::string::npos) << log;
  // A single process gets different envs and streams: the 2-rank run is not a relabelled 1-rank run.
  ASSERT_EQ(RunCommand(Train("single", "run.iterations=2 ppo.num_envs=16"), &out), 0) << out;
  EXPECT_NE(DeterministicRows(root_ + "/single/metrics.csv")[1], a[1]);
}

TEST_F(DistributedRuns, TorchrunStartsTheSameRunAsProcesses) {
  // torchrun's agent hosts the store (TORCHELASTIC_USE_AGENT_STORE); the run is the same as --processes'.
  // `--redirects 1 --tee 1`: Debian 12's torchrun (torch 1.13 on Python 3.11) cannot parse the default "0".
  std::string out;
  const std::string run_args = " --runs-root " + root_ + " " + Common() + " run.iterations=3";
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --processes 2 --config " + Config() + " --run own" + run_args, &out), 0) << out;
  ASSERT_EQ(RunCommand("torchrun --no_python --nnodes 1 --nproc_per_node 2 --master_port " + std::to_string(FreePort()) +
                           " --redirects 1 --tee 1 " + Bin() + " -j1 train --config " + Config() + " --run torchrun" + run_args,
                       &out),
            0)
      << out;
  EXPECT_EQ(DeterministicRows(root_ + "/own/metrics.csv"), DeterministicRows(root_ + "/torchrun/metrics.csv"));
}

TEST_F(DistributedRuns, ResumingWithAnotherNumberOfProcessesIsRefused) {
  std::string out;
  ASSERT_EQ(RunCommand(Train("ws", "--processes 2 run.iterations=2"), &out), 0) << out;
  EXPECT_EQ(RunCommand(Bin() + " -j2 train --resume " + root_ + "/ws run.iterations=4", &out), 1);
  EXPECT_NE(out.find("written by a run of 2 process(es), this run has 1"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Bin() + " -j3 train --processes 3 --resume " + root_ + "/ws run.iterations=4", &out), 1);
  EXPECT_NE(out.find("written by a run of 2 process(es), this run has 3"), std::string::npos) << out;
}

TEST_F(DistributedRuns, AWorldOfOneIsTheSingleProcessRun) {
  std::string out;
  ASSERT_EQ(RunCommand(Train("plain", "run.iterations=3"), &out), 0) << out;
  ASSERT_EQ(RunCommand("RANK=0 WORLD_SIZE=1 " + Train("world1", "run.iterations=3"), &out), 0) << out;
  EXPECT_EQ(DeterministicRows(root_ + "/plain/metrics.csv"), DeterministicRows(root_ + "/world1/metrics.csv"));
  EXPECT_EQ(ReadText(root_ + "/world1/train.log").find("parameters identical"), std::string::npos);
}

TEST_F(DistributedRuns, BadLaunchesAreClearErrors) {
  std::string out;
  EXPECT_EQ(RunCommand("RANK=0 WORLD_SIZE=0 " + Train("bad1", "run.iterations=1"), &out), 1);
  EXPECT_NE(out.find("WORLD_SIZE='0'"), std::string::npos) << out;
  EXPECT_EQ(RunCommand("RANK=2 WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT=1234 " + Train("bad2", "run.iterations=1"), &out), 1);
  EXPECT_NE(out.find("RANK=2: a rank must be below WORLD_SIZE=2"), std::string::npos) << out;
  const int port = FreePort();
  EXPECT_EQ(RunCommand(Rank(1, port) + Train("bad3", "--dist-timeout 2 run.iterations=1"), &out), 1);
  EXPECT_NE(out.find("cannot reach the rendezvous store at 127.0.0.1:" + std::to_string(port)), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Train("bad4", "--processes 0 run.iterations=1"), &out), 1);
  EXPECT_NE(out.find("--processes: expected at least 1"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Rank(0, port) + Train("bad5", "--processes 2 run.iterations=1"), &out), 1);
  EXPECT_NE(out.find("already one rank of a launched run"), std::string::npos) << out;
  // Rank 0's errors reach every rank: both say why.
  ASSERT_EQ(RunCommand(Train("taken", "run.iterations=1"), &out), 0) << out;
  EXPECT_NE(RunCommand(Train("taken", "--processes 2 run.iterations=1"), &out), 0);
  EXPECT_NE(out.find("already holds a run"), std::string::npos) << out;
}

TEST_F(DistributedRuns, AKilledRankEndsTheOthersWithItsNameAndTheRunResumes) {
  const int port = FreePort();
  const std::string run = root_ + "/killed";
  const std::string args = "--dist-timeout 20 run.iterations=400 run.checkpoint_every=2";
  Child r1(Rank(1, port) + Train("killed", args) + " > " + root_ + "/killed1.txt 2>&1");
  Child r0(Rank(0, port) + Train("killed", args) + " > " + root_ + "/killed0.txt 2>&1");
  ASSERT_TRUE(WaitForLines(run + "/metrics.csv", 4, 120, r0)) << ReadText(root_ + "/killed0.txt");
  kill(r1.pid, SIGKILL);
  const int status = r0.Wait(120);  // -1: still running after 2 min (a hang), not a timing bound
  const std::string log0 = ReadText(root_ + "/killed0.txt");
  EXPECT_EQ(status, 1) << log0;
  EXPECT_NE(log0.find("rank 1 stopped responding"), std::string::npos) << log0;
  // The checkpoint is whole and the run goes on from it with two fresh ranks.
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --processes 2 --resume " + run + " run.iterations=" +
                           std::to_string(CountLines(run + "/metrics.csv") + 3),
                       &out),
            0)
      << out;
  EXPECT_NE(out.find("resumed"), std::string::npos) << out;
}

TEST_F(DistributedRuns, AHungRankEndsTheOthersAfterTheTimeout) {
  const int port = FreePort();
  const std::string args = "--dist-timeout 4 run.iterations=400";
  Child r1(Rank(1, port) + Train("hung", args) + " > " + root_ + "/hung1.txt 2>&1");
  Child r0(Rank(0, port) + Train("hung", args) + " > " + root_ + "/hung0.txt 2>&1");
  ASSERT_TRUE(WaitForLines(root_ + "/hung/metrics.csv", 3, 120, r0)) << ReadText(root_ + "/hung0.txt");
  kill(r1.pid, SIGSTOP);
  const int status = r0.Wait(120);  // -1: still running after 2 min (a hang), not a timing bound
  const std::string log0 = ReadText(root_ + "/hung0.txt");
  EXPECT_EQ(status, 1) << log0;
  EXPECT_NE(log0.find("rank 1 stopped responding"), std::string::npos) << log0;
  // It ended on --dist-timeout (Gloo's message says "Timed out waiting 4000ms"), not on another error.
  const bool timed_out = log0.find("4000ms") != std::string::npos || log0.find("imed out") != std::string::npos ||
                         log0.find("imeout") != std::string::npos;
  EXPECT_TRUE(timed_out) << log0;
  kill(r1.pid, SIGKILL);
}

TEST_F(DistributedRuns, SigintToOneRankStopsEveryRankWithOneCheckpoint) {
  const int port = FreePort();
  const std::string run = root_ + "/stopped";
  const std::string args = "run.iterations=400 run.checkpoint_every=1000";
  Child r1(Rank(1, port) + Train("stopped", args) + " > " + root_ + "/stopped1.txt 2>&1");
  Child r0(Rank(0, port) + Train("stopped", args) + " > " + root_ + "/stopped0.txt 2>&1");
  ASSERT_TRUE(WaitForLines(run + "/metrics.csv", 3, 120, r0));
  kill(r1.pid, SIGINT);
  EXPECT_EQ(r1.Wait(60), 0) << ReadText(root_ + "/stopped1.txt");
  EXPECT_EQ(r0.Wait(60), 0) << ReadText(root_ + "/stopped0.txt");
  const int rows = CountLines(run + "/metrics.csv") - 1;
  const std::string log = ReadText(run + "/train.log");
  EXPECT_NE(log.find("interrupted at iteration " + std::to_string(rows)), std::string::npos) << log;
  EXPECT_NE(log.find("iteration " + std::to_string(rows) + ": parameters identical"), std::string::npos) << log;
  ExpectResumesOnTwoRanksAt(run, rows);
}

TEST_F(DistributedRuns, SigintToTheLocalLauncherStopsItsRanksWithOneCheckpoint) {
  const std::string run = root_ + "/launched";
  Child launcher(Train("launched", "--processes 2 run.iterations=400 run.checkpoint_every=1000") + " > " + root_ +
                 "/launched.txt 2>&1");
  ASSERT_TRUE(WaitForLines(run + "/metrics.csv", 3, 120, launcher));
  kill(launcher.pid, SIGINT);
  EXPECT_EQ(launcher.Wait(60), 0) << ReadText(root_ + "/launched.txt");
  const int rows = CountLines(run + "/metrics.csv") - 1;
  EXPECT_LT(rows, 400);
  EXPECT_NE(ReadText(run + "/train.log").find("interrupted at iteration " + std::to_string(rows)), std::string::npos);
}

TEST_F(DistributedRuns, AKilledLauncherStopsItsRanksWithOneCheckpoint) {
  const std::string run = root_ + "/orphaned";
  Child launcher(Train("orphaned", "--processes 2 run.iterations=400 run.checkpoint_every=1000") + " > " + root_ +
                 "/orphaned.txt 2>&1");
  ASSERT_TRUE(WaitForLines(run + "/metrics.csv", 3, 120, launcher));
  kill(launcher.pid, SIGKILL);  // nothing to forward a signal: the ranks must notice on their own
  EXPECT_EQ(launcher.Wait(10), 128 + SIGKILL);
  const auto t0 = Clock::now();
  std::string log;
  while (std::chrono::duration<double>(Clock::now() - t0).count() < 60) {
    log = ReadText(run + "/train.log");
    if (log.find("interrupted at iteration") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::this_thread::sleep_for(std::chrono::seconds(3));
  const int rows = CountLines(run + "/metrics.csv") - 1;
  EXPECT_LT(rows, 400);
  log = ReadText(run + "/train.log");
  EXPECT_NE(log.find("interrupted at iteration " + std::to_string(rows)), std::string::npos) << log;
  std::this_thread::sleep_for(std::chrono::seconds(2));
  EXPECT_EQ(CountLines(run + "/metrics.csv") - 1, rows) << "a rank trained on after its launcher died";
  ExpectResumesOnTwoRanksAt(run, rows);
}

TEST_F(DistributedRuns, ATimeBudgetStopsEveryRankAtOneIterationWithOneCheckpoint) {
  const std::string run = root_ + "/budget";
  std::string out;
  // 0.6 s: spent within the first few iterations of each rank; both stop after the same one.
  ASSERT_EQ(
      RunCommand(Train("budget", "--processes 2 run.iterations=100000 run.checkpoint_every=1000 run.max_minutes=0.01"),
                 &out),
      0)
      << out;
  const int rows = CountLines(run + "/metrics.csv") - 1;
  ASSERT_GT(rows, 0);
  EXPECT_LT(rows, 100000);
  const std::string log = ReadText(run + "/train.log");
  EXPECT_NE(log.find("time budget reached (run.max_minutes=0.01) at iteration " + std::to_string(rows) + ","),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("iteration " + std::to_string(rows) + ": parameters identical"), std::string::npos) << log;
  EXPECT_TRUE(fs::exists(run + "/checkpoint.pt"));
}

TEST_F(DistributedRuns, DistillationAndCleanRunOverRanks) {
  std::string out;
  ASSERT_EQ(RunCommand(Train("teacher", "run.iterations=3"), &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 distill --processes 2 --teacher " + root_ + "/teacher --method rlkl --config " +
                           ResolveDataPath("tests/testdata/student_smoke.toml") + " --runs-root " + root_ + " --run student " +
                           Common() + " run.iterations=2",
                       &out),
            0)
      << out;
  const auto rows = DeterministicRows(root_ + "/student/metrics.csv");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_NE(ReadText(root_ + "/student/train.log").find("parameters identical on all 2 ranks"), std::string::npos);

  // clean launched as two ranks: each plays half of the clips, rank 0 writes what one process writes.
  ASSERT_EQ(RunCommand(Bin() + " export " + root_ + "/teacher", &out), 0) << out;
  const std::string policy = root_ + "/teacher/policy.pt";
  ASSERT_EQ(RunCommand(Bin() + " -j2 clean --motions " + data_ + " --policy " + policy + " --out " + root_ + "/one.h5", &out), 0) << out;
  const int port = FreePort();
  const std::string clean = " -j1 clean --motions " + data_ + " --policy " + policy + " --out " + root_ + "/two.h5";
  Child r1(Rank(1, port) + Bin() + clean + " > " + root_ + "/clean1.txt 2>&1");
  Child r0(Rank(0, port) + Bin() + clean + " > " + root_ + "/clean0.txt 2>&1");
  ASSERT_EQ(r0.Wait(300), 0) << ReadText(root_ + "/clean0.txt");
  ASSERT_EQ(r1.Wait(60), 0) << ReadText(root_ + "/clean1.txt");
  EXPECT_EQ(ReadText(root_ + "/one_report/report.csv"), ReadText(root_ + "/two_report/report.csv"));
  const MotionDataset one = ReadDataset(root_ + "/one.h5"), two = ReadDataset(root_ + "/two.h5");
  ASSERT_EQ(one.clips.size(), two.clips.size());
  for (size_t c = 0; c < one.clips.size(); ++c) {
    EXPECT_EQ(one.clips[c].name, two.clips[c].name);
    EXPECT_EQ(one.clips[c].joint_pos, two.clips[c].joint_pos);
  }
  EXPECT_NE(ReadText(root_ + "/clean0.txt").find("x 2 process(es)"), std::string::npos);
  EXPECT_TRUE(fs::exists(root_ + "/two_report/rank-1/report.csv"));
}

// The learning smoke test's run and criteria, on two ranks of 16 envs (the same global batch as its 32).
TEST(DistributedLearning, TwoRanksLearnAsOneProcessDoes) {
  const std::string root = ::mimicpool::testing::FreshSuiteDir("dist_smoke");
  const std::string data = root + "/stand.h5";
  std::string out;
  ASSERT_EQ(RunCommand(Bin() + " motion synth --kinds stand --kinds weight_shift --no-infeasible --out " + data, &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + " -j2 train --processes 2 --config " + ResolveDataPath("tests/testdata/teacher_smoke.toml") +
                           " --runs-root " + root + " --run smoke 'motion.datasets=[\"" + data +
                           "\"]' ppo.num_envs=16 run.iterations=500",
                       &out),
            0)
      << out;
  ExpectSmokeRunLearned(root + "/smoke/metrics.csv", "2 ranks");
  fs::remove_all(root);
}

}  // namespace
}  // namespace mimicpool
