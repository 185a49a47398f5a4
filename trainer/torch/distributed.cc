#include "trainer/torch/distributed.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include "envs/common/error.h"

namespace mimicpool {
namespace {

constexpr auto kBeatPeriod = std::chrono::milliseconds(250);
// A peer whose heartbeat counter does not move for this long is reported as dead or hung.
constexpr auto kStaleAfter = std::chrono::milliseconds(1500);

std::string Short(const std::string& s) {
  const size_t nl = s.find('\n');
  std::string first = nl == std::string::npos ? s : s.substr(0, nl);
  return first.size() > 240 ? first.substr(0, 240) + "..." : first;
}

bool IsLoopback(const std::string& addr) { return addr == "localhost" || addr.rfind("127.", 0) == 0 || addr == "::1"; }

std::string BeatKey(int r) { return "mimicpool/heartbeat/" + std::to_string(r); }
std::string FailKey(int r) { return "mimicpool/failed/" + std::to_string(r); }

std::string StoreValue(c10d::Store& s, const std::string& key) {
  const std::vector<uint8_t> v = s.get(key);
  return std::string(v.begin(), v.end());
}

std::unique_ptr<Distributed>& Group() {
  static std::unique_ptr<Distributed> group;
  return group;
}

}  // namespace

DistEnv ReadDistEnv(const std::function<const char*(const char*)>& get_env) {
  auto has = [&](const char* k) {
    const char* v = get_env(k);
    return v != nullptr && *v != '\0';
  };
  auto integer = [&](const char* k, long lo, long hi) {
    const std::string v = get_env(k);
    char* end = nullptr;
    const long x = std::strtol(v.c_str(), &end, 10);
    if (end == v.c_str() || *end != '\0' || x < lo || x > hi)
      throw Error(std::string(k) + "='" + v + "': expected an integer from " + std::to_string(lo) + " to " + std::to_string(hi));
    return static_cast<int>(x);
  };
  DistEnv e;
  const char *rank_var = "RANK", *world_var = "WORLD_SIZE", *local_var = "LOCAL_RANK";
  if (has("RANK") || has("WORLD_SIZE")) {
    if (!has("RANK")) throw Error("WORLD_SIZE is set but RANK is not: a multi-process run needs RANK, WORLD_SIZE, MASTER_ADDR and MASTER_PORT");
    if (!has("WORLD_SIZE")) throw Error("RANK is set but WORLD_SIZE is not: a multi-process run needs RANK, WORLD_SIZE, MASTER_ADDR and MASTER_PORT");
    e.source = "RANK/WORLD_SIZE";
  } else if (has("SLURM_PROCID") && has("SLURM_NTASKS")) {
    rank_var = "SLURM_PROCID";
    world_var = "SLURM_NTASKS";
    local_var = "SLURM_LOCALID";
    e.source = "SLURM_PROCID/SLURM_NTASKS";
  } else {
    return e;
  }
  e.world = integer(world_var, 1, 1 << 20);
  e.rank = integer(rank_var, 0, 1 << 20);
  if (e.rank >= e.world)
    throw Error(std::string(rank_var) + "=" + std::to_string(e.rank) + ": a rank must be below " + world_var + "=" +
                std::to_string(e.world) + " (ranks are 0 .. world size - 1)");
  e.local_rank = has(local_var) ? integer(local_var, 0, 1 << 20) : 0;
  if (e.world == 1) return e;
  if (!has("MASTER_ADDR") || !has("MASTER_PORT"))
    throw Error(std::string("a run of ") + std::to_string(e.world) + " processes (" + world_var +
                ") needs MASTER_ADDR and MASTER_PORT: the address and port where rank 0 hosts the rendezvous");
  e.master_addr = get_env("MASTER_ADDR");
  e.master_port = integer("MASTER_PORT", 1, 65535);
  // torchrun's agent hosts the store itself and tells its workers so; their keys carry the attempt.
  e.agent_store = has("TORCHELASTIC_USE_AGENT_STORE") && std::string(get_env("TORCHELASTIC_USE_AGENT_STORE")) == "True";
  if (e.agent_store)
    e.store_prefix = std::string("/worker/attempt_") + (has("TORCHELASTIC_RESTART_COUNT") ? get_env("TORCHELASTIC_RESTART_COUNT") : "0");
  return e;
}

DistEnv ReadDistEnv() {
  return ReadDistEnv([](const char* k) { return std::getenv(k); });
}

Distributed::Distributed(const DistEnv& env, double timeout_s) : env_(env), timeout_s_(timeout_s) {
  if (!(timeout_s > 0)) throw Error("--dist-timeout: expected a positive number of seconds, got " + std::to_string(timeout_s));
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
  const std::string where = env_.master_addr + ":" + std::to_string(env_.master_port);
  const std::string who = "rank " + std::to_string(env_.rank) + " of " + std::to_string(env_.world);
  auto connect = [&](bool server) -> c10::intrusive_ptr<c10d::Store> {
    c10d::TCPStoreOptions o;
    o.port = static_cast<uint16_t>(env_.master_port);
    o.isServer = server;
    o.numWorkers = env_.world;
    o.waitWorkers = false;
    o.timeout = timeout;
    c10::intrusive_ptr<c10d::Store> s = c10::make_intrusive<c10d::TCPStore>(env_.master_addr, o);
    if (!env_.store_prefix.empty()) s = c10::make_intrusive<c10d::PrefixStore>(env_.store_prefix, s);
    return s;
  };
  const bool host = env_.rank == 0 && !env_.agent_store;
  try {
    store_ = connect(host);
    beat_store_ = connect(false);
  } catch (const std::exception& e) {
    throw Error(who + ": " +
                (host ? "cannot host the rendezvous store on port " + std::to_string(env_.master_port) + " (in use?)"
                      : "cannot reach the rendezvous store at " + where + " (MASTER_ADDR:MASTER_PORT) within " +
                            std::to_string(timeout_s) + " s") +
                ": " + Short(e.what()));
  }
  try {
    auto options = c10d::ProcessGroupGloo::Options::create(timeout);
    // GLOO_SOCKET_IFNAME picks the network interface as in torch.distributed; a loopback master means one
    // machine; otherwise Gloo binds to the address this machine's hostname resolves to.
    if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"); ifname && *ifname)
      options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    else if (IsLoopback(env_.master_addr))
      options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      options->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    options->threads = 1;
    pg_ = c10::make_intrusive<c10d::ProcessGroupGloo>(store_, env_.rank, env_.world, options);
  } catch (const std::exception& e) {
    throw Error(who + ": the group of " + std::to_string(env_.world) + " processes did not form within " +
                std::to_string(timeout_s) + " s at " + where + " (did every rank start?): " + Short(e.what()));
  }
  beat_ = std::thread([this] { Beat(); });
}

Distributed::~Distributed() {
  stop_beat_ = true;
  if (beat_.joinable()) beat_.join();
}

void Distributed::Beat() {
  const std::string key = BeatKey(env_.rank);
  while (!stop_beat_) {
    try {
      beat_store_->add(key, 1);
    } catch (const std::exception&) {
      return;  // the store is gone (rank 0 ended): nothing left to tell
    }
    std::this_thread::sleep_for(kBeatPeriod);
  }
}

std::string Distributed::Diagnose() {
  try {
    auto reported = [&]() -> std::string {
      for (int r = 0; r < env_.world; ++r)
        if (r != env_.rank && store_->check({FailKey(r)})) return "rank " + std::to_string(r) + " failed: " + StoreValue(*store_, FailKey(r));
      return "";
    };
    if (std::string m = reported(); !m.empty()) return m;
    std::vector<int64_t> before(env_.world), after(env_.world);
    for (int r = 0; r < env_.world; ++r) before[r] = store_->add(BeatKey(r), 0);
    std::this_thread::sleep_for(kStaleAfter);
    if (std::string m = reported(); !m.empty()) return m;
    for (int r = 0; r < env_.world; ++r) after[r] = store_->add(BeatKey(r), 0);
    std::string stale;
    for (int r = 0; r < env_.world; ++r)
      if (r != env_.rank && after[r] == before[r]) stale += (stale.empty() ? "" : ", ") + std::to_string(r);
    if (stale.empty()) return "every other rank still answers (a slow peer? raise --dist-timeout)";
    return "rank " + stale + " stopped responding (no heartbeat for " +
           std::to_string(std::chrono::duration<double>(kStaleAfter).count()).substr(0, 3) + " s: killed or hung)";
  } catch (const std::exception&) {
    const std::string where = env_.master_addr + ":" + std::to_string(env_.master_port);
    return env_.agent_store ? "the rendezvous store at " + where + " (torchrun's agent) is unreachable"
                            : "rank 0, which hosts the rendezvous store at " + where + ", is gone";
  }
}

void Distributed::Fail(const char* op, const std::string& what) {
  const std::string cause = Diagnose();
  std::fprintf(stderr,
               "mimicpool: error: rank %d of %d: %s failed: %s [%s]; the last checkpoint is intact, continue with "
               "--resume RUN_DIR\n",
               env_.rank, env_.world, op, cause.c_str(), Short(what).c_str());
  std::fflush(stderr);
  // Rank 0 hosts the store: stay long enough for the other survivors to read the heartbeats.
  if (env_.rank == 0 && !env_.agent_store) std::this_thread::sleep_for(2 * kStaleAfter);
  // Not a normal return: the group's threads may be blocked on the dead peer for ever.
  std::_Exit(1);
}

void Distributed::ReportFailure(const std::string& message) {
  try {
    const std::string m = Short(message);
    store_->set(FailKey(env_.rank), std::vector<uint8_t>(m.begin(), m.end()));
  } catch (const std::exception&) {
  }
}

void Distributed::Wait(const char* op, const std::function<void()>& run) {
  try {
    run();
  } catch (const std::exception& e) {
    Fail(op, e.what());
  }
}

void Distributed::AllReduceSum(torch::Tensor& t) {
  TORCH_CHECK(t.is_contiguous(), "all-reduce needs a contiguous tensor");
  Wait("all-reduce", [&] {
    std::vector<at::Tensor> v{t};
    pg_->allreduce(v)->wait();
  });
}

void Distributed::AllReduceMax(torch::Tensor& t) {
  TORCH_CHECK(t.is_contiguous(), "all-reduce needs a contiguous tensor");
  Wait("all-reduce", [&] {
    std::vector<at::Tensor> v{t};
    c10d::AllreduceOptions o;
    o.reduceOp = c10d::ReduceOp::MAX;
    pg_->allreduce(v, o)->wait();
  });
}

void Distributed::Broadcast(torch::Tensor& t, int root) {
  TORCH_CHECK(t.is_contiguous(), "broadcast needs a contiguous tensor");
  Wait("broadcast", [&] {
    std::vector<at::Tensor> v{t};
    c10d::BroadcastOptions o;
    o.rootRank = root;
    pg_->broadcast(v, o)->wait();
  });
}

std::string Distributed::BroadcastBytes(const std::string& bytes, int root) {
  torch::Tensor n = torch::tensor({static_cast<int64_t>(bytes.size())}, torch::kInt64);
  Broadcast(n, root);
  const int64_t size = n.item<int64_t>();
  if (size == 0) return "";
  torch::Tensor buf = torch::empty({size}, torch::kUInt8);
  if (env_.rank == root) std::memcpy(buf.data_ptr<uint8_t>(), bytes.data(), bytes.size());
  Broadcast(buf, root);
  return std::string(reinterpret_cast<const char*>(buf.data_ptr<uint8_t>()), static_cast<size_t>(size));
}

std::vector<std::string> Distributed::GatherBytes(const std::string& bytes) {
  torch::Tensor sizes = torch::zeros({env_.world}, torch::kInt64);
  sizes[env_.rank] = static_cast<int64_t>(bytes.size());
  AllReduceSum(sizes);
  const int64_t max = sizes.max().item<int64_t>();
  std::vector<std::string> out;
  if (max == 0) {
    if (is_root()) out.assign(env_.world, "");
    return out;
  }
  torch::Tensor mine = torch::zeros({max}, torch::kUInt8);
  std::memcpy(mine.data_ptr<uint8_t>(), bytes.data(), bytes.size());
  std::vector<std::vector<at::Tensor>> outputs;
  if (is_root()) {
    outputs.emplace_back();
    for (int r = 0; r < env_.world; ++r) outputs[0].push_back(torch::empty({max}, torch::kUInt8));
  }
  Wait("gather", [&] {
    std::vector<at::Tensor> inputs{mine};
    c10d::GatherOptions o;
    o.rootRank = 0;
    pg_->gather(outputs, inputs, o)->wait();
  });
  if (is_root())
    for (int r = 0; r < env_.world; ++r)
      out.emplace_back(reinterpret_cast<const char*>(outputs[0][r].data_ptr<uint8_t>()), static_cast<size_t>(sizes[r].item<int64_t>()));
  return out;
}

void Distributed::Barrier() {
  Wait("barrier", [&] { pg_->barrier()->wait(); });
}

Distributed* JoinWorld(double timeout_s) {
  static bool tried = false;
  if (!tried) {
    tried = true;
    const DistEnv env = ReadDistEnv();
    if (env.distributed()) Group() = std::make_unique<Distributed>(env, timeout_s);
  }
  return Group().get();
}

Distributed* World() { return Group().get(); }

// ---- local launcher ----
namespace {

volatile sig_atomic_t g_forward_signal = 0;
pid_t g_children[1024];
int g_num_children = 0;

void ForwardSignal(int sig) {
  g_forward_signal = sig;
  for (int i = 0; i < g_num_children; ++i)
    if (g_children[i] > 0) kill(g_children[i], sig);
}

int FreeLoopbackPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw Error(std::string("--processes: cannot open a socket: ") + std::strerror(errno));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    close(fd);
    throw Error(std::string("--processes: cannot find a free loopback port: ") + std::strerror(errno));
  }
  close(fd);
  return ntohs(a.sin_port);
}

// The child side of a fork: rank `r` of `processes` runs this program again with `argv` and the world in its
// environment; it never returns.
[[noreturn]] void ExecRank(int r, int processes, int port, pid_t launcher, char* const* argv) {
  signal(SIGINT, SIG_DFL);
  signal(SIGTERM, SIG_DFL);
  // A launcher killed outright (SIGKILL) forwards nothing; the kernel then sends its ranks SIGTERM, which
  // they take as Ctrl-C (checkpoint, stop) instead of training on into the run directory unwatched.
  prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (getppid() != launcher) _exit(1);  // it died before the line above
  setenv("RANK", std::to_string(r).c_str(), 1);
  setenv("LOCAL_RANK", std::to_string(r).c_str(), 1);
  setenv("WORLD_SIZE", std::to_string(processes).c_str(), 1);
  setenv("LOCAL_WORLD_SIZE", std::to_string(processes).c_str(), 1);
  setenv("MASTER_ADDR", "127.0.0.1", 1);
  setenv("MASTER_PORT", std::to_string(port).c_str(), 1);
  execv("/proc/self/exe", argv);
  std::fprintf(stderr, "mimicpool: rank %d: cannot start: %s\n", r, std::strerror(errno));
  _exit(127);
}

// Forks the ranks 0 .. processes-1 and records them in g_children (index = rank).
void ForkRanks(int processes, int port, char* const* argv) {
  g_num_children = 0;
  const pid_t launcher = getpid();
  for (int r = 0; r < processes; ++r) {
    const pid_t pid = fork();
    if (pid < 0) throw Error(std::string("--processes: fork failed: ") + std::strerror(errno));
    if (pid == 0) ExecRank(r, processes, port, launcher, argv);
    g_children[g_num_children++] = pid;
  }
}

// The rank of child `pid`, now marked as ended in g_children; -1 when it is none of them.
int ForgetChild(pid_t pid) {
  int rank = -1;
  for (int i = 0; i < g_num_children; ++i)
    if (g_children[i] == pid) {
      rank = i;
      g_children[i] = -1;
    }
  return rank;
}

// Sends SIGKILL to every rank still running.
void KillRemainingRanks(double timeout_s) {
  for (int i = 0; i < g_num_children; ++i)
    if (g_children[i] > 0) kill(g_children[i], SIGKILL);
  std::fprintf(stderr, "mimicpool: killed the ranks still running %.0f s after the first one failed\n", timeout_s + 30);
}

// Waits for the `processes` ranks to end, reporting each that fails; once one has failed, polls and kills the
// rest timeout_s + 30 s later. Returns the worst exit status (128 + signal for a rank a signal ended).
int WaitForRanks(int processes, double timeout_s) {
  int worst = 0, running = processes;
  std::chrono::steady_clock::time_point first_failure{};
  bool failed = false, killed = false;
  while (running > 0) {
    int status = 0;
    const pid_t pid = waitpid(-1, &status, failed ? WNOHANG : 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (pid == 0) {
      // Survivors of a failed rank end by themselves within the collective timeout; this is the backstop.
      if (!killed && std::chrono::steady_clock::now() - first_failure > std::chrono::duration<double>(timeout_s + 30)) {
        KillRemainingRanks(timeout_s);
        killed = true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    const int rank = ForgetChild(pid);
    if (rank < 0) continue;
    --running;
    const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (code != 0) {
      std::fprintf(stderr, "mimicpool: rank %d exited with status %d%s\n", rank, code,
                   WIFSIGNALED(status) ? (" (signal " + std::to_string(WTERMSIG(status)) + ")").c_str() : "");
      if (!failed) first_failure = std::chrono::steady_clock::now();
      failed = true;
    }
    worst = std::max(worst, code);
  }
  return worst;
}

}  // namespace

int LaunchLocalRanks(int processes, int threads_per_rank, const std::vector<std::string>& args, double timeout_s) {
  if (processes < 1 || processes > 1024) throw Error("--processes: expected 1 to 1024, got " + std::to_string(processes));
  if (!(timeout_s > 0)) throw Error("--dist-timeout: expected a positive number of seconds, got " + std::to_string(timeout_s));
  const int port = FreeLoopbackPort();
  std::vector<std::string> argv_s = {"mimicpool", "-j", std::to_string(threads_per_rank)};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::fflush(stdout);
  std::fflush(stderr);
  struct sigaction sa {}, old_int {}, old_term {};
  sa.sa_handler = ForwardSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  ForkRanks(processes, port, argv.data());
  const int worst = WaitForRanks(processes, timeout_s);
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  g_num_children = 0;
  return worst;
}

}  // namespace mimicpool
