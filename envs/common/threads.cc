#include "envs/common/threads.h"

#include <cstdlib>
#include <dlfcn.h>
#include <memory>
#include <string>
#include <thread>

#include <tbb/global_control.h>

namespace mimicpool {
namespace {
int g_threads = 1;
std::unique_ptr<tbb::global_control> g_tbb_limit;
}  // namespace

int ConfigureThreads(int threads) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  g_threads = threads;
  g_tbb_limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                      static_cast<size_t>(threads));
  // OpenBLAS reads OPENBLAS_NUM_THREADS when it is loaded, which can be before main: set the variable for
  // any child process and resize an already-loaded pool through its API (looked up, since envs/ does not
  // link OpenBLAS itself).
  setenv("OPENBLAS_NUM_THREADS", std::to_string(threads).c_str(), 1);
  SetBlasThreads(threads);
  return threads;
}

void SetBlasThreads(int threads) {
  using SetThreads = void (*)(int);
  if (auto fn = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) fn(threads);
}

int ConfiguredThreads() { return g_threads; }

}  // namespace mimicpool
