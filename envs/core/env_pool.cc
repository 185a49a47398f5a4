#include "envs/core/env_pool.h"

#include <cstring>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "envs/common/error.h"
#include "envs/common/threads.h"

// Debian's TBB is not built for ThreadSanitizer, so TSan cannot see that parallel_for's start and join order
// the caller's and the workers' memory accesses. Under TSan the pool says so itself (a release before the
// work and after each block, an acquire at each block's start and after the join); elsewhere these are no-ops.
#if defined(__SANITIZE_THREAD__)
#include <sanitizer/tsan_interface.h>
#define MIMICPOOL_TSAN_RELEASE(addr) __tsan_release(addr)
#define MIMICPOOL_TSAN_ACQUIRE(addr) __tsan_acquire(addr)
#else
#define MIMICPOOL_TSAN_RELEASE(addr) ((void)(addr))
#define MIMICPOOL_TSAN_ACQUIRE(addr) ((void)(addr))
#endif

namespace mimicpool {

EnvPool::EnvPool(const EnvSpec& spec, int num_envs, int num_threads, const EnvFactory& factory)
    : spec_(spec), num_envs_(num_envs), num_threads_(num_threads > 0 ? num_threads : ConfiguredThreads()) {
  if (num_envs <= 0) throw Error("env pool: num_envs must be >= 1, got " + std::to_string(num_envs));
  obs_.resize(spec.obs_groups.size());
  for (size_t g = 0; g < obs_.size(); ++g) obs_[g].assign(static_cast<size_t>(num_envs) * spec.obs_groups[g].dim, 0.f);
  reward_.assign(num_envs, 0.f);
  terminated_.assign(num_envs, 0);
  truncated_.assign(num_envs, 0);
  info_.assign(static_cast<size_t>(num_envs) * spec.info_names.size(), 0.f);
  const size_t info_dim = spec.info_names.size();
  slots_.resize(num_envs);
  for (int i = 0; i < num_envs; ++i) {
    StepSlot& s = slots_[i];
    for (size_t g = 0; g < obs_.size(); ++g) s.obs.push_back(obs_[g].data() + static_cast<size_t>(i) * spec.obs_groups[g].dim);
    s.reward = &reward_[i];
    s.terminated = &terminated_[i];
    s.truncated = &truncated_[i];
    s.info = info_.data() + i * info_dim;
  }
  arena_ = std::make_unique<tbb::task_arena>(num_threads_);
  envs_.resize(num_envs);
  // Envs are built in parallel too (each derives its own model copy and state).
  ParallelFor([&](int i) { envs_[i] = factory(i); });
}

EnvPool::~EnvPool() = default;

BatchView EnvPool::view() const {
  BatchView v;
  v.num_envs = num_envs_;
  for (size_t g = 0; g < obs_.size(); ++g) {
    v.obs.push_back(obs_[g].data());
    v.obs_dim.push_back(spec_.obs_groups[g].dim);
  }
  v.reward = reward_.data();
  v.terminated = terminated_.data();
  v.truncated = truncated_.data();
  v.info = info_.data();
  v.info_dim = static_cast<int>(spec_.info_names.size());
  return v;
}

void EnvPool::ParallelFor(const std::function<void(int)>& fn) {
  // Static partitioning in contiguous blocks: each env is independent and seeded by its index, so the
  // results do not depend on which thread runs it.
  MIMICPOOL_TSAN_RELEASE(this);
  arena_->execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<int>(0, num_envs_, 1),
        [&](const tbb::blocked_range<int>& r) {
          MIMICPOOL_TSAN_ACQUIRE(this);
          for (int i = r.begin(); i < r.end(); ++i) fn(i);
          MIMICPOOL_TSAN_RELEASE(this);
        },
        tbb::simple_partitioner());
  });
  MIMICPOOL_TSAN_ACQUIRE(this);
}

namespace {
template <typename T>
void PutBlock(std::string* out, const std::vector<T>& v) {
  const uint64_t n = v.size() * sizeof(T);
  out->append(reinterpret_cast<const char*>(&n), sizeof n);
  out->append(reinterpret_cast<const char*>(v.data()), n);
}
template <typename T>
void GetBlock(const std::string& in, size_t* pos, std::vector<T>* v) {
  uint64_t n = 0;
  if (*pos + sizeof n > in.size()) throw Error("env pool state: truncated");
  std::memcpy(&n, in.data() + *pos, sizeof n);
  *pos += sizeof n;
  if (n != v->size() * sizeof(T) || *pos + n > in.size())
    throw Error("env pool state: a buffer has another size (different number of envs or task config?)");
  std::memcpy(v->data(), in.data() + *pos, n);
  *pos += n;
}
}  // namespace

std::string EnvPool::SaveState() const {
  std::string out;
  const uint64_t n = envs_.size();
  out.append(reinterpret_cast<const char*>(&n), sizeof n);
  for (const auto& e : envs_) {
    const std::string s = e->SaveState();
    const uint64_t len = s.size();
    out.append(reinterpret_cast<const char*>(&len), sizeof len);
    out += s;
  }
  for (const auto& o : obs_) PutBlock(&out, o);
  PutBlock(&out, reward_);
  PutBlock(&out, terminated_);
  PutBlock(&out, truncated_);
  PutBlock(&out, info_);
  return out;
}

void EnvPool::LoadState(const std::string& state) {
  size_t pos = 0;
  uint64_t n = 0;
  if (state.size() < sizeof n) throw Error("env pool state: truncated");
  std::memcpy(&n, state.data(), sizeof n);
  pos += sizeof n;
  if (n != envs_.size())
    throw Error("env pool state holds " + std::to_string(n) + " envs, the pool has " + std::to_string(envs_.size()));
  for (auto& e : envs_) {
    uint64_t len = 0;
    if (pos + sizeof len > state.size()) throw Error("env pool state: truncated");
    std::memcpy(&len, state.data() + pos, sizeof len);
    pos += sizeof len;
    if (pos + len > state.size()) throw Error("env pool state: truncated");
    e->LoadState(state.substr(pos, len));
    pos += len;
  }
  for (auto& o : obs_) GetBlock(state, &pos, &o);
  GetBlock(state, &pos, &reward_);
  GetBlock(state, &pos, &terminated_);
  GetBlock(state, &pos, &truncated_);
  GetBlock(state, &pos, &info_);
}

void EnvPool::Reset() {
  ParallelFor([&](int i) { envs_[i]->Reset(slots_[i]); });
  for (auto& e : envs_) e->AfterStep();
}

void EnvPool::Step(const float* actions) {
  const int a = spec_.action_dim;
  ParallelFor([&](int i) { envs_[i]->Step(actions + static_cast<size_t>(i) * a, slots_[i]); });
  for (auto& e : envs_) e->AfterStep();
}

}  // namespace mimicpool
